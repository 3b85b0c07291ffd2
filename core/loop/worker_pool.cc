#include "core/loop/worker_pool.h"

#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>

#include "core/common/paths.h"

namespace aro {

namespace fs = std::filesystem;

std::string WorkerProgram() {
  if (const char* env = std::getenv("ARO_WORKER"); env && *env) return env;
  return (fs::path(SelfExecutable()).parent_path() / "aro_worker").string();
}

Result<std::unique_ptr<Worker>> LocalLauncher::Launch(WorkerSpec spec,
                                                      Worker::MessageCallback on_message) {
  if (spec.program.empty() && !spec.entry) {
    spec.program = WorkerProgram();
    std::error_code ec;
    if (!fs::exists(spec.program, ec))
      return MakeError("the worker executable " + spec.program +
                       " is missing (build the aro_worker target, or set ARO_WORKER)");
  }
  return Worker::Start(std::move(spec), std::move(on_message));
}

Result<std::unique_ptr<RunningWorker>> WorkerLauncher::Start(WorkerSpec spec,
                                                             Worker::MessageCallback on_message) {
  auto worker = Launch(std::move(spec), std::move(on_message));
  if (!worker) return MakeError(worker.error());
  return std::unique_ptr<RunningWorker>(new LocalRunningWorker(std::move(worker).value()));
}

void LocalRunningWorker::Pause() {
  if (worker_->running()) ::kill(-worker_->pid(), SIGSTOP);
}

void LocalRunningWorker::Resume() {
  if (worker_->running()) ::kill(-worker_->pid(), SIGCONT);
}

Status RenderInWorker(WorkerLauncher& launcher, const std::string& episode_file,
                      const std::string& video, const std::string& keyframes,
                      const std::string& quality) {
  WorkerSpec spec;
  spec.args = {"render", episode_file, "--out", video, "--quality", quality};
  if (!keyframes.empty()) spec.args.insert(spec.args.end(), {"--keyframes", keyframes});
  spec.timeout_s = 600;
  auto worker = launcher.Start(std::move(spec), {});
  if (!worker) return Status(MakeError(worker.error()));
  const WorkerExit& exit = (*worker)->Wait();
  if (exit.ok()) return Status::Ok();
  std::string tail = exit.stderr_tail.empty() ? "" : ": " + exit.stderr_tail.back();
  return Status(MakeError("render " + exit.Describe() + tail));
}

WorkerSpec SandboxedWorkerSpec(std::vector<std::string> args, const std::string& dir,
                               const WorkerLimits& limits) {
  WorkerSpec spec;
  spec.args = std::move(args);
  spec.sandbox = true;
  spec.sandbox_options.writable_dir = fs::absolute(dir).string();
  if (limits.cpu_seconds > 0) spec.sandbox_options.cpu_seconds = limits.cpu_seconds;
  if (limits.memory_mb > 0) spec.sandbox_options.memory_mb = limits.memory_mb;
  if (limits.file_size_mb > 0) spec.sandbox_options.file_size_mb = limits.file_size_mb;
  spec.timeout_s = limits.timeout_s;
  // one intra-op thread: CPU time stays below wall time and J workers share
  // J cores without oversubscription
  spec.env = {{"OMP_NUM_THREADS", "1"}, {"OPENBLAS_NUM_THREADS", "1"}, {"OMP_WAIT_POLICY", "PASSIVE"}};
  return spec;
}

WorkerPool::~WorkerPool() {
  for (auto& r : running_) r->worker->Kill();
}

void WorkerPool::StartQueued() {
  while (next_ < queue_.size() && static_cast<int>(running_.size()) < max_running_) {
    Job job = std::move(queue_[next_++]);
    auto worker = launcher_->Start(job.spec, job.on_message);
    if (!worker) {
      if (job.on_start) job.on_start(false, worker.error());
      continue;
    }
    if (job.on_state) (*worker)->SetStateCallback(job.on_state);
    if (job.on_start) job.on_start(true, "");
    auto r = std::make_unique<Running>();
    r->job = std::move(job);
    r->worker = std::move(worker).value();
    running_.push_back(std::move(r));
  }
}

void WorkerPool::ReapFinished(bool stopped) {
  for (auto it = running_.begin(); it != running_.end();) {
    Running& r = **it;
    if (r.worker->running()) {
      ++it;
      continue;
    }
    if (r.job.on_exit) r.job.on_exit(r.worker->exit(), stopped);
    it = running_.erase(it);
  }
}

void WorkerPool::StopAll(double grace_s) {
  // ask first: a worker that gets SIGTERM checkpoints before it exits, so a
  // resumed run repeats no steps; a stopped (paused) child must continue to
  // see the signal
  for (auto& r : running_) {
    if (paused_) r->worker->Resume();
    r->worker->Terminate();
  }
  paused_ = false;
  auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(grace_s);
  for (bool any = true; any && std::chrono::steady_clock::now() < deadline;) {
    any = false;
    for (auto& r : running_)
      if (r->worker->running()) {
        r->worker->Poll(20);
        any = true;
      }
  }
  for (auto& r : running_) r->worker->Kill();
  for (auto& r : running_) r->worker->Wait();
  ReapFinished(/*stopped=*/true);
  next_ = queue_.size();
}

bool WorkerPool::RunAll(const std::function<void()>& safe_point,
                        const std::function<bool()>& stopping, double grace_s) {
  while (next_ < queue_.size() || !running_.empty()) {
    safe_point();
    if (stopping()) {
      StopAll(grace_s);
      queue_.clear();
      next_ = 0;
      return false;
    }
    StartQueued();
    for (auto& r : running_) r->worker->Poll(running_.size() > 1 ? 20 : 50);
    ReapFinished(/*stopped=*/stopping());
  }
  queue_.clear();
  next_ = 0;
  return true;
}

Result<std::unique_ptr<RunningWorker>> WorkerPool::RunOne(WorkerSpec spec,
                                                          const std::function<void()>& safe_point,
                                                          const std::function<bool()>& stopping) {
  auto worker = launcher_->Start(std::move(spec), {});
  if (!worker) return MakeError(worker.error());
  if (!safe_point) {
    (*worker)->Wait();
    return worker;
  }
  one_ = worker->get();
  if (paused_) one_->Pause();
  while ((*worker)->Poll(50)) {
    safe_point();
    if (stopping && stopping()) {
      if (paused_) one_->Resume();
      one_->Kill();
      one_->Wait();
    }
  }
  one_ = nullptr;
  return worker;
}

void WorkerPool::Pause() {
  if (paused_) return;
  paused_ = true;
  for (auto& r : running_) r->worker->Pause();
  if (one_ != nullptr) one_->Pause();
}

void WorkerPool::Resume() {
  if (!paused_) return;
  paused_ = false;
  for (auto& r : running_) r->worker->Resume();
  if (one_ != nullptr) one_->Resume();
}

}  // namespace aro
