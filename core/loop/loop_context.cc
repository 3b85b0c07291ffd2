#include "core/loop/loop_context.h"

#include <chrono>
#include <thread>

#include <spdlog/spdlog.h>

#include "core/common/fs.h"
#include "core/common/paths.h"

namespace aro {

void LoopContext::Emit(EventType type, int iteration, int candidate, const std::string& stage,
                       const std::string& text, nlohmann::json data) const {
  Event e;
  e.type = type;
  e.iteration = iteration;
  e.candidate = candidate;
  e.stage = stage;
  e.text = text;
  e.data = std::move(data);
  events->Publish(std::move(e));
}

void LoopContext::Apply(const Command& c) {
  switch (c.type) {
    case CommandType::kPause:
      if (!paused->exchange(true)) {
        if (pool != nullptr) pool->Pause();
        Emit(EventType::kPaused, -1, -1, "");
      }
      break;
    case CommandType::kResume:
      if (paused->exchange(false)) {
        if (pool != nullptr) pool->Resume();
        Emit(EventType::kResumed, -1, -1, "");
      }
      break;
    case CommandType::kCancel:
      cancel_requested->store(true);
      stop_requested->store(true);
      break;
    case CommandType::kReplaceReward:
      user_reward = c.text;
      spdlog::info("user-edited reward queued for the next training");
      break;
    case CommandType::kEditTask:
      task = c.text;
      spdlog::info("task changed to: {}", task);
      break;
    case CommandType::kEditSuggestions:
      user_suggestions = c.lines;
      user_suggestions_replace = c.flag;
      spdlog::info("{} suggestion(s) queued for the next iteration{}", c.lines.size(),
                   c.flag ? ", replacing the judge's" : "");
      break;
    case CommandType::kOverrideVerdict:
      verdict_override = c.flag;
      break;
  }
}

void LoopContext::StartSuggestions(int it) {
  if (auto recorded = store.ReadSuggestions(it)) {
    suggestions = recorded->used;
    return;
  }
  SuggestionsRecord record = SuggestionsRecord::Combine(
      judge_suggestions, user_suggestions.value_or(std::vector<std::string>{}), user_suggestions_replace);
  suggestions = record.used;
  if (!Written(store.WriteSuggestions(it, record))) return;
  user_suggestions.reset();
  if (!record.user.empty())
    spdlog::info("iteration {} uses {} suggestion(s) of yours{}", it, record.user.size(),
                 record.user_replaces ? " instead of the judge's" : " after the judge's");
}

std::string LoopContext::Refusal(const Command& c, bool before_this_session) const {
  // a pause meant for a loop that is gone must not stop the next one
  if (IsLoopControl(c.type) && before_this_session)
    return "sent before this loop took the run (no loop took it then)";
  auto blank = [](const std::string& t) {
    return t.find_first_not_of(" \t\n") == std::string::npos;
  };
  switch (c.type) {
    case CommandType::kPause:
      return paused->load() ? "already paused" : "";
    case CommandType::kResume:
      return paused->load() ? "" : "not paused";
    case CommandType::kCancel:
      return Stopping() ? "already stopping" : "";
    case CommandType::kReplaceReward:
      return blank(c.text) ? "the reward code is empty" : "";
    case CommandType::kEditTask:
      return blank(c.text) ? "the task is empty" : "";
    case CommandType::kEditSuggestions:
    case CommandType::kOverrideVerdict:
      return "";
  }
  return "unknown command";
}

void LoopContext::DrainCommandFile(const std::string* refuse_all) {
  const uint64_t size = store.CommandsSize();
  if (size < command_offset) {
    // the file was removed or replaced: what it holds now is all new
    spdlog::warn("{} shrank: reading it again from the start", store.paths().commands());
    command_offset = session_offset = 0;
  }
  if (size <= command_offset) return;
  for (const QueuedCommand& q : store.ReadCommands(command_offset)) {
    std::string refusal = !q.command   ? q.error
                          : refuse_all ? *refuse_all
                                       : Refusal(*q.command, q.end <= session_offset);
    if (refusal.empty()) Apply(*q.command);
    CommandAck ack;
    ack.id = q.id;
    ack.command = q.command ? CommandTypeName(q.command->type) : "?";
    ack.taken = refusal.empty();
    ack.reason = refusal;
    ack.offset = q.end;
    command_offset = q.end;
    spdlog::info("command {} {} from {}: {}", ack.command, ack.id,
                 q.command ? q.command->origin : "?", ack.taken ? "taken" : "refused: " + refusal);
    const std::string from = "from " + (q.command ? q.command->origin : std::string("?"));
    Emit(ack.taken ? EventType::kCommandTaken : EventType::kCommandRefused, -1, -1, "",
         ack.taken ? from : refusal + " (" + from + ")", ack.ToJson());
  }
}

std::string LoopContext::History() const {
  std::vector<HistoryRow> rows;
  for (const IterationSummary& s : done) {
    HistoryRow r;
    r.iteration = s.iteration;
    r.best_candidate = s.best_candidate;
    r.task_score = s.best_score;
    r.judged = s.judged;
    r.satisfied = s.satisfied;
    r.fresh_start = s.fresh_start;
    if (s.best_candidate >= 0)
      if (auto code = store.ReadAccepted(CodeKind::kReward, s.iteration, s.best_candidate)) r.reward_code = code->code;
    rows.push_back(std::move(r));
  }
  const int best = PickBestIteration(done);
  return FormatHistory(rows, best >= 0 ? done[best].iteration : -1);
}

void LoopContext::SafePoint() {
  while (true) {
    while (auto c = commands->TryPop()) Apply(*c);
    DrainCommandFile();
    if (!paused->load() || Stopping()) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

ModuleCall LoopContext::Call(const std::string& module, int it, int cand, int attempt) {
  ModuleCall call;
  call.provider = llm;
  call.prompts = prompts;
  call.tag = RequestTag{module, it, std::max(cand, 0), attempt, 0};
  call.cancel = &cancel;
  call.on_delta = [this, it, cand, module](const std::string& d) {
    Emit(EventType::kLlmDelta, it, cand, module, d);
  };
  return call;
}

void LoopContext::SetStatus(int it, int cand, CandidateStatus status, const std::string& reason,
                            double task_score, std::optional<EarlyStop> stopped_early) const {
  CandidateState state;
  state.status = status;
  state.reason = reason;
  state.task_score = task_score;
  state.time = NowIso();
  // how its training ended stays with the candidate through evaluation
  if (stopped_early)
    state.stopped_early = std::move(stopped_early);
  else if (status != CandidateStatus::kPending && status != CandidateStatus::kTraining)
    state.stopped_early = store.ReadCandidate(it, cand).stopped_early;
  if (!Written(store.WriteCandidate(it, cand, state))) return;
  Emit(EventType::kCandidateStatus, it, cand, "", reason, state.ToJson());
}

Status LoopContext::Written(Status written) const {
  if (!written && write_failure_.empty()) {
    write_failure_ = "a write to the run directory failed: " + written.error();
    spdlog::error("{}; the run stops (aro resume continues it once the cause is fixed)",
                  write_failure_);
  }
  return written;
}

std::string LoopContext::ExampleCode(CodeKind kind, bool or_hopper) const {
  return ShippedExampleCode(robot.name,
                            kind == CodeKind::kReward ? ExampleKind::kReward : ExampleKind::kEvaluation,
                            or_hopper);
}

}  // namespace aro
