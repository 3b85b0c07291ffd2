#include "ui/loop_controller.h"

#include <spdlog/spdlog.h>

#include <utility>

namespace aro {

LoopController::~LoopController() {
  if (running()) RequestStop();
  Join();
}

Status LoopController::Start(const std::string& run_dir, const RunConfig& config,
                             const LlmSettings& llm) {
  if (running()) return Status(MakeError("a run is already in progress: " + run_dir_));
  return Launch(AroLoop::Create(run_dir, config, llm), run_dir);
}

Status LoopController::Continue(const std::string& run_dir) {
  if (running()) return Status(MakeError("a run is already in progress: " + run_dir_));
  return Launch(AroLoop::Open(run_dir), run_dir);
}

Status LoopController::Launch(Result<std::unique_ptr<AroLoop>> loop, const std::string& run_dir) {
  if (!loop.ok()) return Status(MakeError(loop.error()));
  Join();  // a previous, finished loop
  loop_ = std::move(loop).value();
  log_ = std::make_unique<EventLog>();
  run_dir_ = run_dir;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    summary_.reset();
  }
  EventLog* log = log_.get();
  // listeners run on the loop thread; Append only takes a short lock
  loop_->events().Subscribe([log](const Event& e) { log->Append(e); });
  running_.store(true);
  AroLoop* raw = loop_.get();
  thread_ = std::thread([this, raw] {
    RunSummary summary;
    try {
      summary = raw->Run();
    } catch (const std::exception& e) {
      // job boundary: a failure ends the job, never the GUI
      summary.status = RunStatus::kFailed;
      summary.message = std::string("the loop threw: ") + e.what();
      spdlog::error("{}", summary.message);
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      summary_ = summary;
    }
    running_.store(false);
  });
  return Status::Ok();
}

void LoopController::Send(Command command) {
  if (loop_ != nullptr) loop_->commands().Push(std::move(command));
}

void LoopController::RequestStop() {
  if (loop_ != nullptr) loop_->RequestStop();
}

void LoopController::Join() {
  if (thread_.joinable()) thread_.join();
}

std::optional<RunSummary> LoopController::summary() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return summary_;
}

}  // namespace aro
