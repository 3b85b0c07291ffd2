// How the loop starts and tends its worker processes.
//
// WorkerLauncher turns a WorkerSpec into a running child; the local one
// starts `aro_worker` (core/worker) on this machine, and tests replace it to
// see or change what the loop launches. WorkerPool runs a queue of jobs with
// at most `max_running` children at once, pauses and continues them
// (SIGSTOP/SIGCONT to each child's process group), and stops them on
// request: SIGTERM first, so a training worker checkpoints before it exits,
// then SIGKILL after a grace period.
//
// Threading: a pool, its launcher and its workers belong to the thread that
// runs the loop; Pause/Resume are called from that thread's safe points.
#ifndef ARO_CORE_LOOP_WORKER_POOL_H_
#define ARO_CORE_LOOP_WORKER_POOL_H_

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/codegen/worker.h"
#include "core/common/result.h"

namespace aro {

// The aro_worker executable: $ARO_WORKER, else next to the running program.
std::string WorkerProgram();

class WorkerLauncher {
 public:
  virtual ~WorkerLauncher() = default;
  virtual Result<std::unique_ptr<Worker>> Launch(WorkerSpec spec,
                                                 Worker::MessageCallback on_message) = 0;
};

// Starts workers as local child processes of this one (spec.program, or
// aro_worker when it is empty).
class LocalLauncher : public WorkerLauncher {
 public:
  Result<std::unique_ptr<Worker>> Launch(WorkerSpec spec,
                                         Worker::MessageCallback on_message) override;
};

// Limits of one worker: the sandbox's rlimits and the wall-clock timeout.
struct WorkerLimits {
  double cpu_seconds = 0;
  double timeout_s = 0;
  int64_t memory_mb = 0;     // RLIMIT_AS; 0: the sandbox default
  int64_t file_size_mb = 0;  // RLIMIT_FSIZE; 0: the sandbox default
};

// Renders a recorded episode to `video` (and a keyframe strip when
// `keyframes` is set) in an aro_worker child, so GL contexts and MuJoCo's GL
// bindings stay out of the caller's process (which may be the GUI).
Status RenderInWorker(WorkerLauncher& launcher, const std::string& episode_file,
                      const std::string& video, const std::string& keyframes = "",
                      const std::string& quality = "fast");

// A sandboxed aro_worker spec: `args` after the program, writable `dir`
// (also its working directory), the limits, single-threaded math.
WorkerSpec SandboxedWorkerSpec(std::vector<std::string> args, const std::string& dir,
                               const WorkerLimits& limits);

class WorkerPool {
 public:
  struct Job {
    WorkerSpec spec;
    Worker::MessageCallback on_message;
    // after the child started (false: it could not start; `error` says why)
    std::function<void(bool started, const std::string& error)> on_start;
    // after it ended; `stopped` when the pool stopped it on request
    std::function<void(const WorkerExit& exit, bool stopped)> on_exit;
  };

  WorkerPool(WorkerLauncher* launcher, int max_running)
      : launcher_(launcher), max_running_(max_running < 1 ? 1 : max_running) {}
  ~WorkerPool();

  void Submit(Job job) { queue_.push_back(std::move(job)); }
  // Runs every submitted job. Calls `safe_point` between polls (commands,
  // pause); when `stopping` turns true, stops the children (grace_s to
  // checkpoint, then SIGKILL) and returns false. True when all ended.
  bool RunAll(const std::function<void()>& safe_point, const std::function<bool()>& stopping,
              double grace_s);
  // Runs one child to its end (evaluation, rendering).
  Result<std::unique_ptr<Worker>> RunOne(WorkerSpec spec);

  void Pause();   // SIGSTOP to the running children
  void Resume();  // SIGCONT
  bool paused() const { return paused_; }
  int running() const { return static_cast<int>(running_.size()); }

 private:
  struct Running {
    Job job;
    std::unique_ptr<Worker> worker;
  };
  void StartQueued();
  void ReapFinished(bool stopped);
  void StopAll(double grace_s);

  WorkerLauncher* launcher_;
  int max_running_;
  bool paused_ = false;
  std::vector<Job> queue_;
  size_t next_ = 0;
  std::vector<std::unique_ptr<Running>> running_;
};

}  // namespace aro

#endif  // ARO_CORE_LOOP_WORKER_POOL_H_
