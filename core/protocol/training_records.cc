#include "core/protocol/training_records.h"

#include <cmath>

namespace aro {
namespace {

nlohmann::json TermsJson(const NamedValues& terms) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [name, value] : terms) j[name] = value;
  return j;
}

NamedValues TermsFrom(const nlohmann::json& j) {
  NamedValues out;
  if (j.is_object())
    for (const auto& [k, v] : j.items()) {
      if (v.is_number()) out.emplace_back(k, v.get<double>());
      // older logs kept each term's statistics
      if (v.is_object() && v.contains("mean") && v["mean"].is_number())
        out.emplace_back(k, v["mean"].get<double>());
    }
  return out;
}

// JSON has no NaN: write null, read it back as NaN
nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }
double NumFrom(const nlohmann::json& j, const char* key) {
  auto it = j.find(key);
  return (it == j.end() || !it->is_number()) ? std::nan("") : it->get<double>();
}

}  // namespace

nlohmann::json RecordToJson(const TrainingRecord& record) {
  nlohmann::json j;
  if (const auto* e = std::get_if<EpisodeRecord>(&record)) {
    j = {{"type", "episode"}, {"step", e->step},     {"episode", e->episode},
         {"return", Num(e->ret)}, {"length", e->length}, {"terminated", e->terminated},
         {"terms", TermsJson(e->terms)}, {"wall_s", e->wall_s}};
  } else if (const auto* l = std::get_if<LogRecord>(&record)) {
    j = {{"type", "log"},
         {"step", l->step},
         {"updates", l->updates},
         {"critic_loss", Num(l->critic_loss)},
         {"actor_loss", Num(l->actor_loss)},
         {"ent_coef", Num(l->ent_coef)},
         {"ent_coef_loss", Num(l->ent_coef_loss)},
         {"entropy", Num(l->entropy)},
         {"env_steps_per_s", Num(l->env_steps_per_s)},
         {"updates_per_s", Num(l->updates_per_s)},
         {"update_ms", Num(l->update_ms)},
         {"recent_return", Num(l->recent_return)},
         {"wall_s", l->wall_s}};
  } else if (const auto* v = std::get_if<EvalRecord>(&record)) {
    j = {{"type", "eval"},
         {"step", v->step},
         {"returns", v->returns},
         {"lengths", v->lengths},
         {"mean_return", Num(v->mean_return)},
         {"std_return", Num(v->std_return)},
         {"mean_length", Num(v->mean_length)},
         {"terms", TermsJson(v->terms)},
         {"wall_s", v->wall_s}};
    if (std::isfinite(v->task_score)) j["task_score"] = v->task_score;
    if (v->successes >= 0) j["successes"] = v->successes;
    if (v->confirmed) j["confirmed"] = true;
  }
  return j;
}

Result<TrainingRecord> RecordFromJson(const nlohmann::json& j) {
  if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
    return MakeError("record without a type");
  std::string type = j["type"];
  int64_t step = j.value("step", int64_t{0});
  double wall = j.value("wall_s", 0.0);
  if (type == "episode") {
    EpisodeRecord e;
    e.step = step;
    e.episode = j.value("episode", int64_t{0});
    e.ret = NumFrom(j, "return");
    e.length = j.value("length", 0);
    e.terminated = j.value("terminated", false);
    e.terms = TermsFrom(j.value("terms", nlohmann::json::object()));
    e.wall_s = wall;
    return TrainingRecord(e);
  }
  if (type == "log") {
    LogRecord l;
    l.step = step;
    l.updates = j.value("updates", int64_t{0});
    l.critic_loss = NumFrom(j, "critic_loss");
    l.actor_loss = NumFrom(j, "actor_loss");
    l.ent_coef = NumFrom(j, "ent_coef");
    l.ent_coef_loss = NumFrom(j, "ent_coef_loss");
    l.entropy = NumFrom(j, "entropy");
    l.env_steps_per_s = NumFrom(j, "env_steps_per_s");
    l.updates_per_s = NumFrom(j, "updates_per_s");
    l.update_ms = NumFrom(j, "update_ms");
    l.recent_return = NumFrom(j, "recent_return");
    l.wall_s = wall;
    return TrainingRecord(l);
  }
  if (type == "eval") {
    EvalRecord v;
    v.step = step;
    if (j.contains("returns") && j["returns"].is_array())
      for (const auto& r : j["returns"]) v.returns.push_back(r.is_number() ? r.get<double>() : std::nan(""));
    if (j.contains("lengths") && j["lengths"].is_array())
      for (const auto& r : j["lengths"]) v.lengths.push_back(r.is_number() ? r.get<int>() : 0);
    v.mean_return = NumFrom(j, "mean_return");
    v.std_return = NumFrom(j, "std_return");
    v.mean_length = NumFrom(j, "mean_length");
    v.terms = TermsFrom(j.value("terms", nlohmann::json::object()));
    v.task_score = NumFrom(j, "task_score");
    v.successes = j.value("successes", -1);
    v.confirmed = j.value("confirmed", false);
    v.wall_s = wall;
    return TrainingRecord(v);
  }
  return MakeError("unknown record type '" + type + "'");
}

int64_t RecordStep(const TrainingRecord& record) {
  return std::visit([](const auto& r) { return r.step; }, record);
}

}  // namespace aro
