#include "core/protocol/worker_messages.h"

#include "core/common/overloaded.h"
#include "core/protocol/json_fields.h"

namespace aro {
namespace {

using json = nlohmann::json;

}  // namespace

json EarlyStop::ToJson() const { return {{"reason", reason}, {"step", step}}; }

EarlyStop EarlyStop::FromJson(const json& j) {
  EarlyStop e;
  Get(j, "reason", &e.reason);
  Get(j, "step", &e.step);
  return e;
}

void WarmStartOutcome::AddTo(json* j) const {
  (*j)["transitions"] = transitions;
  (*j)["relabel_s"] = relabel_s;
  (*j)["mismatched_obs"] = mismatched_obs;
  (*j)["changed_done"] = changed_done;
  (*j)["critic_updates"] = critic_updates;
  (*j)["learning_rate"] = learning_rate;
  if (!error.empty()) (*j)["error"] = error;
}

WarmStartOutcome WarmStartOutcome::FromJson(const json& j) {
  WarmStartOutcome o;
  Get(j, "transitions", &o.transitions);
  Get(j, "relabel_s", &o.relabel_s);
  Get(j, "mismatched_obs", &o.mismatched_obs);
  Get(j, "changed_done", &o.changed_done);
  Get(j, "critic_updates", &o.critic_updates);
  Get(j, "learning_rate", &o.learning_rate);
  Get(j, "error", &o.error);
  return o;
}

json MessageToJson(const WorkerMessage& message) {
  return std::visit(
      Overloaded{
          [](const EpisodeRecord& r) { return RecordToJson(r); },
          [](const LogRecord& r) { return RecordToJson(r); },
          [](const EvalRecord& r) { return RecordToJson(r); },
          [](const ProgressMessage& m) -> json {
            return {{"type", "progress"}, {"step", m.step}, {"total", m.total},
                    {"steps_per_s", m.steps_per_s}};
          },
          [](const WarmStartMessage& m) {
            json j = {{"type", "warm_start"},  {"source_step", m.source_step},
                      {"best_agent", m.best_agent}, {"critic_s", m.critic_s},
                      {"steps", m.steps}};
            m.outcome.AddTo(&j);
            return j;
          },
          [](const StoppedMessage& m) -> json { return {{"type", "stopped"}, {"steps", m.steps}}; },
          [](const DoneMessage& m) {
            json j = {{"type", "done"},         {"steps", m.steps},
                      {"wall_s", m.wall_s},     {"threads", m.threads},
                      {"checkpoints", m.checkpoints}, {"checkpoint_s", m.checkpoint_s}};
            if (m.stopped_early) j["stopped_early"] = m.stopped_early->ToJson();
            if (!m.scoring_error.empty()) j["scoring_error"] = m.scoring_error;
            return j;
          },
          [](const ErrorMessage& m) -> json {
            return {{"type", "error"}, {"message", m.message}, {"nan", m.nan}};
          },
          [](const TextMessage& m) -> json { return {{"type", "text"}, {"text", m.text}}; },
          [](const EpisodeMetricsMessage& m) -> json {
            return {{"type", "result"}, {"episodes", m.episodes}};
          },
      },
      message);
}

Result<WorkerMessage> MessageFromJson(const json& j) {
  if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
    return MakeError("a worker message without a type: " + j.dump());
  const std::string type = j["type"];
  if (type == "episode" || type == "log" || type == "eval") {
    auto record = RecordFromJson(j);
    if (!record) return MakeError(record.error());
    return std::visit([](auto&& r) { return WorkerMessage(r); }, *record);
  }
  if (type == "progress") {
    ProgressMessage m;
    Get(j, "step", &m.step);
    Get(j, "total", &m.total);
    Get(j, "steps_per_s", &m.steps_per_s);
    return WorkerMessage(m);
  }
  if (type == "warm_start") {
    WarmStartMessage m;
    m.outcome = WarmStartOutcome::FromJson(j);
    Get(j, "source_step", &m.source_step);
    Get(j, "best_agent", &m.best_agent);
    Get(j, "critic_s", &m.critic_s);
    Get(j, "steps", &m.steps);
    return WorkerMessage(m);
  }
  if (type == "stopped") {
    StoppedMessage m;
    Get(j, "steps", &m.steps);
    return WorkerMessage(m);
  }
  if (type == "done") {
    DoneMessage m;
    Get(j, "steps", &m.steps);
    Get(j, "wall_s", &m.wall_s);
    Get(j, "threads", &m.threads);
    Get(j, "checkpoints", &m.checkpoints);
    Get(j, "checkpoint_s", &m.checkpoint_s);
    if (j.contains("stopped_early") && j["stopped_early"].is_object())
      m.stopped_early = EarlyStop::FromJson(j["stopped_early"]);
    Get(j, "scoring_error", &m.scoring_error);
    return WorkerMessage(m);
  }
  if (type == "error") {
    ErrorMessage m;
    Get(j, "message", &m.message);
    Get(j, "nan", &m.nan);
    return WorkerMessage(m);
  }
  if (type == "text") {
    TextMessage m;
    Get(j, "text", &m.text);
    return WorkerMessage(m);
  }
  if (type == "result") {
    EpisodeMetricsMessage m;
    Get(j, "episodes", &m.episodes);
    return WorkerMessage(m);
  }
  return MakeError("unknown worker message type '" + type + "'");
}

json EvaluateRequest::ToJson() const {
  return {{"robot", robot}, {"library", library}, {"episodes", episodes}};
}

EvaluateRequest EvaluateRequest::FromJson(const json& j) {
  EvaluateRequest r;
  Get(j, "robot", &r.robot);
  Get(j, "library", &r.library);
  Get(j, "episodes", &r.episodes);
  return r;
}

json TrainingEventToJson(const TrainingEventData& data) {
  if (const auto* cut = std::get_if<CutNotice>(&data))
    return {{"type", "cut"}, {"reason", cut->reason}, {"ahead", cut->ahead}};
  return MessageToJson(std::get<WorkerMessage>(data));
}

Result<TrainingEventData> TrainingEventFromJson(const json& j) {
  if (j.is_object() && j.contains("type") && j["type"] == "cut") {
    CutNotice cut;
    Get(j, "reason", &cut.reason);
    Get(j, "ahead", &cut.ahead);
    return TrainingEventData(cut);
  }
  auto message = MessageFromJson(j);
  if (!message) return MakeError(message.error());
  return TrainingEventData(*message);
}

std::optional<TrainingRecord> AsTrainingRecord(const WorkerMessage& message) {
  if (const auto* e = std::get_if<EpisodeRecord>(&message)) return TrainingRecord(*e);
  if (const auto* l = std::get_if<LogRecord>(&message)) return TrainingRecord(*l);
  if (const auto* v = std::get_if<EvalRecord>(&message)) return TrainingRecord(*v);
  return std::nullopt;
}

}  // namespace aro
