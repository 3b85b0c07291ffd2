// LoopController: the GUI's owner of a running AroLoop. It creates (or
// reopens) the run on the GUI thread, runs AroLoop::Run on its own job
// thread, copies every event into an EventLog the GUI reads from a cursor,
// and turns buttons into Commands the loop drains at its next safe point.
//
// Threading: every method is for the GUI thread; the loop runs on the job
// thread; the EventLog is safe to read from any thread.
#ifndef ARO_UI_LOOP_CONTROLLER_H_
#define ARO_UI_LOOP_CONTROLLER_H_

#include <atomic>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "core/common/result.h"
#include "core/llm/settings.h"
#include "core/loop/events.h"
#include "core/loop/loop.h"

namespace aro {

class LoopController {
 public:
  LoopController() = default;
  // asks a running loop to stop (leaving it resumable) and waits for it
  ~LoopController();
  LoopController(const LoopController&) = delete;
  LoopController& operator=(const LoopController&) = delete;

  // Creates RUN with `config` and starts it on the job thread.
  Status Start(const std::string& run_dir, const RunConfig& config, const LlmSettings& llm);
  // Continues a resumable run (LLM settings from its run.json).
  Status Continue(const std::string& run_dir);

  // true from Start until Run returns
  bool running() const { return running_.load(); }
  // true when a loop exists (running or finished)
  bool has_loop() const { return loop_ != nullptr; }
  const std::string& run_dir() const { return run_dir_; }
  // events of the current loop (null before Start)
  const EventLog* log() const { return log_.get(); }
  bool paused() const { return loop_ != nullptr && loop_->paused(); }

  // a command (pause, resume, cancel, an edit), applied by the loop at its
  // next safe point
  void Send(Command command);
  // stops at the next safe point, killing workers, leaving the run resumable
  void RequestStop();
  // waits for the job thread (after RequestStop or a cancel command)
  void Join();

  // the summary once Run returned
  std::optional<RunSummary> summary() const;

 private:
  Status Launch(Result<std::unique_ptr<AroLoop>> loop, const std::string& run_dir);

  std::unique_ptr<AroLoop> loop_;
  std::unique_ptr<EventLog> log_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::string run_dir_;
  mutable std::mutex mutex_;
  std::optional<RunSummary> summary_;
};

}  // namespace aro

#endif  // ARO_UI_LOOP_CONTROLLER_H_
