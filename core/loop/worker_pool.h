// How the loop starts and tends its workers.
//
// WorkerLauncher turns a WorkerSpec into a RunningWorker: the local one
// starts `aro_worker` (core/worker) as a child on this machine, the Slurm one
// (core/loop/slurm.h) submits it as a batch job; tests replace it to see or
// change what the loop launches. WorkerPool runs a queue of jobs with at
// most `max_running` workers at once, pauses and continues them (a local
// child's process group gets SIGSTOP/SIGCONT, a Slurm job is suspended), and
// stops them on request: SIGTERM first, so a training worker checkpoints
// before it exits, then SIGKILL after a grace period.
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

// A worker as the pool tends it, wherever it runs: a local child or a job.
class RunningWorker {
 public:
  // a change of a job's scheduling state: "PENDING", "RUNNING",
  // "SUSPENDED", ... with the scheduler's reason, and the job's id
  struct State {
    std::string backend, job_id, state, reason;
    int submission = 0;  // 1 for the first, 2 for its first resubmission...
  };
  using StateCallback = std::function<void(const State&)>;

  virtual ~RunningWorker() = default;
  // Follows the worker for up to timeout_ms; true while it runs.
  virtual bool Poll(int timeout_ms) = 0;
  // Blocks until it ends.
  virtual const WorkerExit& Wait() = 0;
  virtual void Terminate() = 0;  // asks it to stop (training checkpoints)
  virtual void Kill() = 0;       // ends it now
  virtual void Pause() = 0;
  virtual void Resume() = 0;
  virtual bool running() const = 0;
  virtual const WorkerExit& exit() const = 0;
  virtual const std::vector<nlohmann::json>& messages() const = 0;
  // scheduler states (jobs only; a local child starts running)
  virtual void SetStateCallback(StateCallback on_state) { (void)on_state; }
};

// A local child (core/codegen/worker.h) as a RunningWorker; pause and resume
// stop and continue its process group.
class LocalRunningWorker : public RunningWorker {
 public:
  explicit LocalRunningWorker(std::unique_ptr<Worker> worker) : worker_(std::move(worker)) {}
  bool Poll(int timeout_ms) override { return worker_->Poll(timeout_ms); }
  const WorkerExit& Wait() override { return worker_->Wait(); }
  void Terminate() override { worker_->Terminate(); }
  void Kill() override { worker_->Kill(); }
  void Pause() override;
  void Resume() override;
  bool running() const override { return worker_->running(); }
  const WorkerExit& exit() const override { return worker_->exit(); }
  const std::vector<nlohmann::json>& messages() const override { return worker_->messages(); }

 private:
  std::unique_ptr<Worker> worker_;
};

class WorkerLauncher {
 public:
  virtual ~WorkerLauncher() = default;
  // Starts a local child (spec.program, or aro_worker when it is empty).
  virtual Result<std::unique_ptr<Worker>> Launch(WorkerSpec spec,
                                                 Worker::MessageCallback on_message) = 0;
  // Starts the worker where this launcher runs workers: by default the
  // local child of Launch; the Slurm launcher submits a job instead.
  virtual Result<std::unique_ptr<RunningWorker>> Start(WorkerSpec spec,
                                                       Worker::MessageCallback on_message);
  // Checks, before a session's first worker, that workers can run (the
  // Slurm launcher: that a job sees the run directory).
  virtual Status Prepare() { return Status::Ok(); }
  virtual const char* backend() const { return "local"; }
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
    // scheduler states of a job (optional; never for a local child)
    RunningWorker::StateCallback on_state;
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
  // Runs one worker to its end (evaluation). With `safe_point`, it is
  // called while the worker runs, the worker pauses and resumes with the
  // pool, and it is killed when `stopping` turns true.
  Result<std::unique_ptr<RunningWorker>> RunOne(WorkerSpec spec,
                                                const std::function<void()>& safe_point = {},
                                                const std::function<bool()>& stopping = {});

  void Pause();   // stops the running workers (SIGSTOP, or a Slurm suspend)
  void Resume();  // continues them
  bool paused() const { return paused_; }
  int running() const { return static_cast<int>(running_.size()); }

 private:
  struct Running {
    Job job;
    std::unique_ptr<RunningWorker> worker;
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
  RunningWorker* one_ = nullptr;  // RunOne's worker while it runs
};

}  // namespace aro

#endif  // ARO_CORE_LOOP_WORKER_POOL_H_
