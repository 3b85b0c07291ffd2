// What every stage of the loop shares: the run store, the settings, the
// robot, the LLM, the worker pool, the state one iteration hands to the next
// (task, suggestions, reward reflection), events out and commands in.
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

struct LoopContext {
  LoopContext(RunStore s, const RunConfig* c) : store(std::move(s)), config(c) {}

  RunStore store;
  const RunConfig* config;  // the loop's; ExtendSteps may raise it between runs
  RobotSpec robot;
  std::string programmatic_description;  // DescribeEnvironment of the model
  std::string environment_code;          // the MJCF text
  int64_t transition_bytes = 0;          // of the robot's replay buffer (TransitionBytes)

  LlmProvider* llm = nullptr;  // records transcript and usage
  const PromptLibrary* prompts = nullptr;
  CancelToken cancel;
  WorkerLauncher* launcher = nullptr;
  WorkerPool* pool = nullptr;

  // carried from one iteration to the next
  std::string task;
  std::vector<std::string> suggestions;        // what this iteration's EE/RFG/EFG see
  std::vector<std::string> judge_suggestions;  // the last verdict's
  // a person's, waiting for the next iteration to start (merged after the
  // judge's, or replacing them)
  std::optional<std::vector<std::string>> user_suggestions;
  bool user_suggestions_replace = false;
  std::string reward_reflection;
  std::string previous_reward;           // the reward the last PE judged
  std::string user_reward;               // replaces the next training's reward
  std::optional<bool> verdict_override;  // applies to the next verdict
  std::vector<IterationSummary> done;    // finished iterations

  EventBus* events = nullptr;
  CommandQueue* commands = nullptr;
  std::atomic<bool>* stop_requested = nullptr;
  std::atomic<bool>* cancel_requested = nullptr;
  std::atomic<bool>* paused = nullptr;
  // commands.jsonl is drained up to command_offset; a line that ends at or
  // before session_offset was sent before this loop took the run
  uint64_t command_offset = 0;
  uint64_t session_offset = 0;

  void Emit(EventType type, int iteration, int candidate, const std::string& stage,
            const std::string& text = "", nlohmann::json data = nullptr) const;
  // True once a stop or cancel was asked for, or a write failed.
  bool Stopping() const { return stop_requested->load() || !write_failure_.empty(); }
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
  // Settles `suggestions` for iteration `it` as it starts: a resumed
  // iteration keeps what it was given; otherwise the judge's and a person's
  // waiting ones, recorded in suggestions.json.
  void StartSuggestions(int it);
  // The finished iterations as the RFG and PE prompts list them (FormatHistory)
  std::string History() const;
  // As the run ends: refuses what is left in commands.jsonl with `reason`,
  // so no sender waits for a loop that is gone.
  void RefuseCommandsLeft(const std::string& reason) { DrainCommandFile(&reason); }
  // A module call through the recording provider, streaming deltas as events.
  ModuleCall Call(const std::string& module, int it, int cand, int attempt);
  // Publishes the exchange's outcome and passes the result on.
  template <typename T>
  Result<T> Exchanged(Result<T> r, const std::string& module, int it, int cand, int attempt) const {
    Emit(EventType::kLlmExchange, it, cand, module, "",
         {{"module", module}, {"attempt", attempt}, {"ok", r.ok()}, {"error", r.ok() ? "" : r.error()}});
    return r;
  }
  // status.json and its event (a failed write stops the run: Written)
  // A final status keeps how the candidate's training ended (stopped_early)
  // unless `stopped_early` says it now.
  void SetStatus(int it, int cand, CandidateStatus status, const std::string& reason = "",
                 double task_score = -1, std::optional<EarlyStop> stopped_early = std::nullopt) const;
  CandidateStatus StatusOf(int it, int cand) const { return store.ReadCandidate(it, cand).status; }
  // examples/<robot>_<kind>.cpp; else the hopper's when `or_hopper`
  std::string ExampleCode(CodeKind kind, bool or_hopper = true) const;

 private:
  mutable std::string write_failure_;
  void Apply(const Command& command);
  void DrainCommandFile(const std::string* refuse_all = nullptr);
  // why a command of commands.jsonl is not applied ("" when it is)
  std::string Refusal(const Command& command, bool before_this_session) const;
};

}  // namespace aro

#endif  // ARO_CORE_LOOP_LOOP_CONTEXT_H_
