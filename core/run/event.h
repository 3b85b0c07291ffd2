// The loop's events as data: what each one says, and its line in
// RUN/events.jsonl. The in-process bus that carries them is
// core/loop/events.h.
#ifndef ARO_CORE_RUN_EVENT_H_
#define ARO_CORE_RUN_EVENT_H_

#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace aro {

enum class EventType {
  kRunStarted,
  kStageStarted,      // stage: ee, rfg, train, efg, evaluate, render, pe
  kStageFinished,     // data: {"ok": bool, ...}
  kLlmDelta,          // text: streamed piece of a reply
  kLlmExchange,       // data: {"module", "attempt", "ok"}
  kCodeChecked,       // data: {"kind": "reward"|"eval", "ok", "stage", "message"}
  kTrainingRecord,    // data: one training record (episode, log or eval)
  kTrainingProgress,  // data: {"step", "total", "steps_per_s"}
  kCandidateStatus,   // data: CandidateState::ToJson ({"status", "reason", "task_score"?, "time"})
  kMetrics,           // data: aggregated metrics of a candidate
  kVerdict,           // data: {"satisfied", "analysis", "suggestions"}
  kPaused,
  kResumed,
  kError,               // text: message
  kWorkerJob,           // data: {"backend", "job_id", "state", "reason", "submission", "work"}
  kRunFinished,         // data: {"status", "best"}
  kCommandTaken,        // data: CommandAck::ToJson (a command of commands.jsonl applied); text: its
                        // origin
  kCommandRefused,      // data: CommandAck::ToJson, with its reason; text: reason and origin
  kSuggestionsPending,  // data: PendingSuggestions::ToJson, after the pending ones changed
};

const char* EventTypeName(EventType type);

struct Event {
  uint64_t seq = 0;
  EventType type = EventType::kError;
  int iteration = -1;
  int candidate = -1;
  std::string stage;
  std::string text;
  nlohmann::json data;
  double time = 0;  // seconds since the run started
  nlohmann::json ToJson() const;
  // the inverse of ToJson (events.jsonl); nullopt if not an event
  static std::optional<Event> FromJson(const nlohmann::json& j);
};

}  // namespace aro

#endif  // ARO_CORE_RUN_EVENT_H_
