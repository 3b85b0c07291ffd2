// The Slurm backend: every worker of the loop is a Slurm batch job
// (docs/cluster.md).
//
// SlurmLauncher::Start writes a job spec and a two-line script into the
// worker's folder (the candidate folder) and submits it with `sbatch
// --parsable`: cpus-per-task 1, memory from the sandbox's address-space
// limit, a time limit from the worker's timeout, output and error files
// beside the spec, the job named after run, iteration, candidate and work,
// then the run's partition, account, QOS and extra arguments. On the node
// the script runs `aro_worker job SPEC` (RunSlurmJob), which starts the
// real worker with the same sandbox as a local child gets (rlimits and
// Landlock before exec, seccomp in the worker), copies its JSON messages to
// the job's output file and its stderr to the error file, passes SIGTERM
// on, and last writes an exit record (WorkerExit::ToJson).
//
// The loop follows a job by tailing its output file, polling `squeue` for
// the state (PENDING, RUNNING, SUSPENDED...) and, when the job is gone
// without an exit record, `scontrol show job` for how it ended. A job lost
// to the cluster (node failure, preemption, time limit, a killed process)
// is resubmitted, at most SlurmSettings::retries times; training resumes
// from the candidate's checkpoint. Pause is `scontrol suspend` (hold while
// pending; a signal STOP where suspend is refused); stop is `scancel
// --batch --signal=TERM` (training checkpoints), then `scancel`. Every job
// carries the run directory as its comment, so a later session cancels
// jobs an earlier one (killed) left behind before it starts its own.
//
// Files in the worker's folder (docs/run-format.md):
//   slurm-WORK.json, slurm-WORK.sh        the job spec and script (WORK: train...)
//   slurm-ID.out, slurm-ID.err            the job's output (messages) and error files
//   slurm-ID.exit.json                    the exit record the job writes last
//
// Threading: as WorkerPool (the loop's thread).
#ifndef ARO_CORE_LOOP_SLURM_H_
#define ARO_CORE_LOOP_SLURM_H_

#include <memory>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/loop/worker_pool.h"
#include "core/run/records.h"

namespace aro {

// A command's exit code and its stdout and stderr together.
struct CommandOutput {
  int code = -1;
  std::string out;
};
// Runs argv[0] (looked up in PATH) with the rest as arguments, no shell.
CommandOutput RunCommand(const std::vector<std::string>& argv);

// What `scontrol show job -o ID` says of a job ("" when it is unknown).
struct SlurmJobInfo {
  std::string state, reason, node;
  int exit_code = 0, exit_signal = 0;  // ExitCode=CODE:SIGNAL
};
SlurmJobInfo ParseScontrolJob(const std::string& line);

// The sbatch command line of a worker (without the script), for tests and
// the documentation of what a job asks for.
struct SlurmJobRequest {
  std::string name, dir;
  int cpus = 1;
  int64_t memory_mb = 0;  // 0: the cluster's default
  int time_minutes = 0;   // 0: the partition's limit
  std::string comment;
};
std::vector<std::string> SbatchArguments(const SlurmJobRequest& request,
                                         const SlurmSettings& settings);

class SlurmLauncher : public WorkerLauncher {
 public:
  // `run_dir`: the run's absolute folder (job names, the visibility check)
  SlurmLauncher(SlurmSettings settings, std::string run_dir);
  // a Slurm launcher starts no local children
  Result<std::unique_ptr<Worker>> Launch(WorkerSpec spec,
                                         Worker::MessageCallback on_message) override;
  Result<std::unique_ptr<RunningWorker>> Start(WorkerSpec spec,
                                               Worker::MessageCallback on_message) override;
  // Checks that Slurm answers, cancels jobs of this run that an earlier
  // session left running, and runs one small job that must see the run
  // directory; says clearly what is wrong when it cannot.
  Status Prepare() override;
  const char* backend() const override { return "slurm"; }

 private:
  SlurmSettings settings_;
  std::string run_dir_;
};

// aro_worker's `job SPEC` mode, on the node: runs the worker the spec names
// and writes its exit record; returns the worker's exit code.
int RunSlurmJob(const std::string& spec_file);

}  // namespace aro

#endif  // ARO_CORE_LOOP_SLURM_H_
