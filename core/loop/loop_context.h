// What every stage of the loop shares, in three parts that change at
// different rates:
//   LoopServices     what the loop was given when it opened the run (store,
//                    config, robot, LLM, event bus, flags); fixed for the
//                    session, stages only read it
//   IterationHandoff what finished iterations hand the next one (the task,
//                    the last verdict's suggestions and reward reflection,
//                    the finished iterations); written by the driver and PE
//   PendingEdits     a person's edits waiting for the point of the loop that
//                    uses them; taken once, through Take...()
// plus the session's own state (command offsets, the pool of the current
// iteration, the first failed write).
//
// Threading: a LoopContext belongs to the thread that runs the loop.
#ifndef ARO_CORE_LOOP_LOOP_CONTEXT_H_
#define ARO_CORE_LOOP_LOOP_CONTEXT_H_

#include <atomic>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/llm/modules.h"
#include "core/llm/prompts.h"
#include "core/llm/provider.h"
#include "core/loop/events.h"
#include "core/loop/worker_pool.h"
#include "core/run/run_store.h"
#include "core/sim/robot.h"

namespace aro {

struct LoopServices {
  RunStore store;
  const RunConfig* config = nullptr;  // the loop's; ExtendSteps may raise it between runs
  RobotSpec robot;
  std::string programmatic_description;  // DescribeEnvironment of the model
  std::string environment_code;          // the MJCF text
  int64_t transition_bytes = 0;          // of the robot's replay buffer (TransitionBytes)
  LlmProvider* llm = nullptr;            // records transcript and usage
  const PromptLibrary* prompts = nullptr;
  EventBus* events = nullptr;
  CommandQueue* commands = nullptr;
  std::atomic<bool>* stop_requested = nullptr;
  std::atomic<bool>* cancel_requested = nullptr;
  std::atomic<bool>* paused = nullptr;
};

struct IterationHandoff {
  std::string task;                            // a person may edit it between iterations
  std::vector<std::string> judge_suggestions;  // the last verdict's
  std::string reward_reflection;               // of the reward the last PE judged
  std::string previous_reward;                 // that reward's code
  std::vector<IterationSummary> done;          // finished iterations, in order
};

class PendingEdits {
 public:
  // Suggestions accumulate until an iteration takes them: each command adds
  // its lines; `clear` empties the list first (a command without lines only
  // clears); `replace` makes the list go in place of the judge's (it stays
  // so until cleared).
  void AddSuggestions(const std::vector<std::string>& lines, bool clear, bool replace);
  // Those an earlier session left pending (RUN/pending_suggestions.json).
  void RestoreSuggestions(PendingSuggestions pending) { suggestions_ = std::move(pending); }
  const PendingSuggestions& suggestions() const { return suggestions_; }
  PendingSuggestions TakeSuggestions();
  // The next training's candidate 0 (a later edit replaces an earlier one).
  void SetReward(std::string code) { reward_ = std::move(code); }
  bool has_reward() const { return reward_.has_value(); }
  const std::optional<std::string>& reward() const { return reward_; }
  std::optional<std::string> TakeReward();
  // Applies to the next verdict.
  void SetVerdictOverride(bool accept) { verdict_override_ = accept; }
  std::optional<bool> TakeVerdictOverride();

 private:
  PendingSuggestions suggestions_;
  std::optional<std::string> reward_;
  std::optional<bool> verdict_override_;
};

class LoopContext {
 public:
  explicit LoopContext(LoopServices s) : services(std::move(s)) {}

  const LoopServices services;
  IterationHandoff carried;
  PendingEdits edits;

  // The session's: set by the driver for the iteration it runs.
  CancelToken cancel;
  WorkerLauncher* launcher = nullptr;
  WorkerPool* pool = nullptr;
  // commands.jsonl is drained up to command_offset; a line that ends at or
  // before session_offset was sent before this loop took the run
  uint64_t command_offset = 0;
  uint64_t session_offset = 0;

  void Emit(EventType type, int iteration, int candidate, const std::string& stage,
            const std::string& text = "", nlohmann::json data = nullptr) const;
  // True once a stop or cancel was asked for, or a write failed.
  bool Stopping() const { return services.stop_requested->load() || !write_failure_.empty(); }
  // Every write to the run directory goes through here. The first one that
  // fails (its message names the file and the OS error) is kept and stops
  // the run: Stopping() turns true, so the stages unwind as if stopped (the
  // pool stops the workers, which checkpoint) and the run ends failed,
  // resumable. A caller marks nothing done whose output failed to write.
  // Returns `written`.
  Status Written(Status written) const;
  // The first failed write of this session ("" when none).
  const std::string& write_failure() const { return write_failure_; }
  // Drains commands (the in-process queue, then commands.jsonl, each line
  // acknowledged in the event stream); while paused, waits here (the pool's
  // workers are stopped).
  void SafePoint();
  // The suggestions iteration `it` is given as it starts: a resumed
  // iteration keeps what it was given; otherwise the judge's and a person's
  // pending ones (taken), recorded in suggestions.json.
  std::vector<std::string> StartSuggestions(int it);
  // The finished iterations as the RFG and PE prompts list them (FormatHistory)
  std::string History() const;
  // As the run ends: refuses what is left in commands.jsonl with `reason`,
  // so no sender waits for a loop that is gone.
  void RefuseCommandsLeft(const std::string& reason) { DrainCommandFile(&reason); }
  // A module call through the recording provider, streaming deltas as events.
  ModuleCall Call(LlmModule module, int it, int cand, int attempt);
  // Publishes the exchange's outcome and passes the result on.
  template <typename T>
  Result<T> Exchanged(Result<T> r, LlmModule module, int it, int cand, int attempt) const {
    Emit(EventType::kLlmExchange, it, cand, LlmModuleName(module), "",
         {{"module", LlmModuleName(module)},
          {"attempt", attempt},
          {"ok", r.ok()},
          {"error", r.ok() ? "" : r.error()}});
    return r;
  }
  // status.json and its event (a failed write stops the run: Written)
  // A final status keeps how the candidate's training ended (stopped_early)
  // unless `stopped_early` says it now.
  void SetStatus(int it, int cand, CandidateStatus status, const std::string& reason = "",
                 double task_score = -1, std::optional<EarlyStop> stopped_early = std::nullopt) const;
  CandidateStatus StatusOf(int it, int cand) const {
    return services.store.ReadCandidate(it, cand).status;
  }
  // examples/<robot>_<kind>.cpp; else the hopper's when `or_hopper`
  std::string ExampleCode(CodeKind kind, bool or_hopper = true) const;

 private:
  mutable std::string write_failure_;
  void Apply(const Command& command);
  // the pending suggestions as an event, after they change
  void PublishPendingSuggestions() const;
  void DrainCommandFile(const std::string* refuse_all = nullptr);
  // why a command of commands.jsonl is not applied ("" when it is)
  std::string Refusal(const Command& command, bool before_this_session) const;
};

}  // namespace aro

#endif  // ARO_CORE_LOOP_LOOP_CONTEXT_H_
