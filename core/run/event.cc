#include "core/run/event.h"

namespace aro {

const char* EventTypeName(EventType type) {
  switch (type) {
    case EventType::kRunStarted: return "run_started";
    case EventType::kStageStarted: return "stage_started";
    case EventType::kStageFinished: return "stage_finished";
    case EventType::kLlmDelta: return "llm_delta";
    case EventType::kLlmExchange: return "llm_exchange";
    case EventType::kCodeChecked: return "code_checked";
    case EventType::kTrainingRecord: return "training_record";
    case EventType::kTrainingProgress: return "training_progress";
    case EventType::kCandidateStatus: return "candidate_status";
    case EventType::kMetrics: return "metrics";
    case EventType::kVerdict: return "verdict";
    case EventType::kPaused: return "paused";
    case EventType::kResumed: return "resumed";
    case EventType::kError: return "error";
    case EventType::kWorkerJob: return "worker_job";
    case EventType::kRunFinished: return "run_finished";
    case EventType::kCommandTaken: return "command_taken";
    case EventType::kCommandRefused: return "command_refused";
    case EventType::kSuggestionsPending:
      return "suggestions_pending";
  }
  return "?";
}

nlohmann::json Event::ToJson() const {
  nlohmann::json j{{"seq", seq}, {"type", EventTypeName(type)}, {"time", time}};
  if (iteration >= 0) j["iteration"] = iteration;
  if (candidate >= 0) j["candidate"] = candidate;
  if (!stage.empty()) j["stage"] = stage;
  if (!text.empty()) j["text"] = text;
  if (!data.is_null()) j["data"] = data;
  return j;
}

std::optional<Event> Event::FromJson(const nlohmann::json& j) {
  if (!j.is_object() || !j.contains("type") || !j["type"].is_string()) return std::nullopt;
  const std::string type = j["type"];
  Event e;
  bool found = false;
  for (int t = 0; t <= static_cast<int>(EventType::kSuggestionsPending) && !found; ++t) {
    if (type == EventTypeName(static_cast<EventType>(t))) {
      e.type = static_cast<EventType>(t);
      found = true;
    }
  }
  if (!found) return std::nullopt;
  e.seq = j.value("seq", 0ull);
  e.iteration = j.value("iteration", -1);
  e.candidate = j.value("candidate", -1);
  e.stage = j.value("stage", "");
  e.text = j.value("text", "");
  e.data = j.contains("data") ? j["data"] : nlohmann::json();
  e.time = j.value("time", 0.0);
  return e;
}

}  // namespace aro
