// The child side of the loop's workers, as one entry point: `aro_worker`
// (core/loop/worker_main.cc) is only this function after the MuJoCo
// handlers. Protocol: JSON lines on the worker channel (core/codegen/worker.h);
// each entry documents its messages in core/loop/workers.h.
//
//   aro_worker train --dir CAND          train one reward candidate (CAND/job.json)
//   aro_worker evaluate REQUEST          {library, robot, episodes}: metrics
//   aro_worker render EPISODE --out MP4 [--keyframes PNG] [--quality fast|full]
//   aro_worker smoke REQUEST | ping      the smoke test of generated code
#ifndef ARO_CORE_LOOP_WORKER_ENTRY_H_
#define ARO_CORE_LOOP_WORKER_ENTRY_H_

namespace aro {

// argv[1] names the work; returns the process's exit code (2: usage).
int WorkerMain(int argc, char** argv);

}  // namespace aro

#endif  // ARO_CORE_LOOP_WORKER_ENTRY_H_
