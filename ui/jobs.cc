#include "ui/jobs.h"

#include <filesystem>
#include <utility>

#include "core/codegen/smoke.h"
#include "core/codegen/worker.h"
#include "core/common/fs.h"
#include "core/common/paths.h"

namespace aro {

const char* JobStateName(JobState state) {
  switch (state) {
    case JobState::kIdle:
      return "idle";
    case JobState::kRunning:
      return "running";
    case JobState::kDone:
      return "done";
    case JobState::kFailed:
      return "failed";
  }
  return "?";
}

BackgroundJob::~BackgroundJob() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

bool BackgroundJob::Start(std::string name,
                          std::function<nlohmann::json(const std::atomic<bool>& stop)> work) {
  if (running()) return false;
  if (thread_.joinable()) thread_.join();
  name_ = std::move(name);
  stop_.store(false);
  started_at_ = MonotonicSeconds();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    result_ = nullptr;
  }
  state_.store(JobState::kRunning);
  thread_ = std::thread([this, work = std::move(work)] {
    nlohmann::json result;
    try {
      result = work(stop_);
    } catch (const std::exception& e) {
      result = {{"ok", false}, {"message", std::string("the job threw: ") + e.what()}};
    }
    bool ok = result.is_object() && result.value("ok", false);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      result_ = std::move(result);
    }
    state_.store(ok ? JobState::kDone : JobState::kFailed);
  });
  return true;
}

nlohmann::json BackgroundJob::result() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return result_;
}

nlohmann::json CheckRewardWork(const std::string& source, const std::string& robot,
                               const std::string& scratch_dir, const std::string& worker_program) {
  if (Status s = MakeDirs(scratch_dir); !s.ok()) return {{"ok", false}, {"message", s.error()}};
  CheckOptions options;
  options.smoke.worker_program = worker_program;
  CheckResult result = CheckCandidate(source, CodeKind::kReward, robot, scratch_dir, options);
  nlohmann::json j = result.ToJson();
  j["summary"] = result.Summary();
  return j;
}

nlohmann::json ExportVideoWork(const std::string& program, const std::string& candidate_dir,
                               const std::string& out_path, const std::atomic<bool>& stop) {
  double start = MonotonicSeconds();
  std::error_code ec;
  std::filesystem::path parent = std::filesystem::path(out_path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  WorkerSpec spec;
  spec.program = program.empty() ? SelfExecutable() : program;
  spec.args = {"render", candidate_dir, "--out", out_path};
  spec.timeout_s = 900;
  auto worker = Worker::Start(spec);
  if (!worker.ok()) return {{"ok", false}, {"message", worker.error()}, {"path", out_path}};
  while ((*worker)->Poll(100)) {
    if (stop.load()) (*worker)->Kill();
  }
  const WorkerExit& exit = (*worker)->Wait();
  std::string tail;
  for (const auto& line : exit.stderr_tail) tail += line + "\n";
  bool ok = exit.ok() && FileExists(out_path);
  return {{"ok", ok},
          {"message", ok ? "wrote " + out_path : exit.Describe() + "\n" + tail},
          {"path", out_path},
          {"seconds", MonotonicSeconds() - start}};
}

}  // namespace aro
