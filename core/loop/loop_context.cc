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
  services.events->Publish(std::move(e));
}

void PendingEdits::AddSuggestions(const std::vector<std::string>& lines, bool clear, bool replace) {
  if (clear || lines.empty()) suggestions_ = PendingSuggestions();
  suggestions_.lines.insert(suggestions_.lines.end(), lines.begin(), lines.end());
  if (replace) suggestions_.replace = true;
}

PendingSuggestions PendingEdits::TakeSuggestions() {
  PendingSuggestions taken = std::move(suggestions_);
  suggestions_ = PendingSuggestions();
  return taken;
}

std::optional<std::string> PendingEdits::TakeReward() {
  std::optional<std::string> taken = std::move(reward_);
  reward_.reset();
  return taken;
}

std::optional<bool> PendingEdits::TakeVerdictOverride() {
  std::optional<bool> taken = verdict_override_;
  verdict_override_.reset();
  return taken;
}

void LoopContext::PublishPendingSuggestions() const {
  Emit(EventType::kSuggestionsPending, -1, -1, "", "", edits.suggestions().ToJson());
}

void LoopContext::Apply(const Command& c) {
  std::atomic<bool>* paused = services.paused;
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
      services.cancel_requested->store(true);
      services.stop_requested->store(true);
      break;
    case CommandType::kReplaceReward:
      edits.SetReward(c.text);
      spdlog::info("user-edited reward queued for the next training");
      break;
    case CommandType::kEditTask:
      carried.task = c.text;
      spdlog::info("task changed to: {}", carried.task);
      break;
    case CommandType::kEditSuggestions:
      edits.AddSuggestions(c.lines, c.clear, c.flag);
      (void)Written(services.store.WritePendingSuggestions(edits.suggestions()));
      spdlog::info("{} suggestion(s) pending for the next iteration{}",
                   edits.suggestions().lines.size(),
                   edits.suggestions().replace ? ", in place of the judge's" : "");
      PublishPendingSuggestions();
      break;
    case CommandType::kOverrideVerdict:
      edits.SetVerdictOverride(c.flag);
      break;
  }
}

std::vector<std::string> LoopContext::StartSuggestions(int it) {
  if (auto recorded = services.store.ReadSuggestions(it)) return recorded->used;
  const PendingSuggestions& pending = edits.suggestions();
  SuggestionsRecord record =
      SuggestionsRecord::Combine(carried.judge_suggestions, pending.lines, pending.replace);
  // a failed write keeps them pending (and in pending_suggestions.json): the
  // run stops, and the iteration a resume starts takes them
  if (!Written(services.store.WriteSuggestions(it, record))) return record.used;
  if (!pending.lines.empty() || pending.replace) {
    (void)edits.TakeSuggestions();
    (void)Written(services.store.WritePendingSuggestions(edits.suggestions()));
    PublishPendingSuggestions();
  }
  if (!record.user.empty())
    spdlog::info("iteration {} uses {} suggestion(s) of yours{}", it, record.user.size(),
                 record.user_replaces ? " instead of the judge's" : " after the judge's");
  return record.used;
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
      return services.paused->load() ? "already paused" : "";
    case CommandType::kResume:
      return services.paused->load() ? "" : "not paused";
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
  const RunStore& store = services.store;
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
    if (ack.taken && q.command->type == CommandType::kEditSuggestions)
      ack.pending = edits.suggestions();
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
  const std::vector<IterationSummary>& done = carried.done;
  for (const IterationSummary& s : done) {
    HistoryRow r;
    r.iteration = s.iteration;
    r.best_candidate = s.best_candidate;
    r.task_score = s.best_score;
    r.judged = s.judged;
    r.satisfied = s.satisfied;
    r.fresh_start = s.fresh_start;
    if (s.best_candidate >= 0)
      if (auto code = services.store.ReadAccepted(CodeKind::kReward, s.iteration, s.best_candidate))
        r.reward_code = code->code;
    rows.push_back(std::move(r));
  }
  const int best = PickBestIteration(done);
  return FormatHistory(rows, best >= 0 ? done[best].iteration : -1);
}

void LoopContext::SafePoint() {
  while (true) {
    while (auto c = services.commands->TryPop()) Apply(*c);
    DrainCommandFile();
    if (!services.paused->load() || Stopping()) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

ModuleCall LoopContext::Call(LlmModule module, int it, int cand, int attempt) {
  ModuleCall call;
  call.provider = services.llm;
  call.prompts = services.prompts;
  call.tag = RequestTag{module, it, std::max(cand, 0), attempt, 0};
  call.cancel = &cancel;
  call.on_delta = [this, it, cand, module](const std::string& d) {
    Emit(EventType::kLlmDelta, it, cand, LlmModuleName(module), d);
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
    state.stopped_early = services.store.ReadCandidate(it, cand).stopped_early;
  if (!Written(services.store.WriteCandidate(it, cand, state))) return;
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
  return ShippedExampleCode(
      services.robot.name,
      kind == CodeKind::kReward ? ExampleKind::kReward : ExampleKind::kEvaluation, or_hopper);
}

}  // namespace aro
