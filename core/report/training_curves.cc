#include "core/report/training_curves.h"

#include <algorithm>
#include <cmath>

namespace aro {

void AddTrainingRecord(const TrainingRecord& record, TrainingCurves* curves) {
  const double step = static_cast<double>(RecordStep(record));
  auto add = [](Series* series, double x, double y) {
    if (std::isfinite(y)) series->Add(x, y);
  };
  if (const auto* e = std::get_if<EpisodeRecord>(&record)) {
    add(&curves->episode_return, step, e->ret);
    add(&curves->episode_length, step, e->length);
    for (const auto& [name, value] : e->terms) add(&curves->terms[name], step, value);
  } else if (const auto* l = std::get_if<LogRecord>(&record)) {
    const std::pair<const char*, double> scalars[] = {
        {"critic_loss", l->critic_loss},         {"actor_loss", l->actor_loss},
        {"ent_coef", l->ent_coef},               {"ent_coef_loss", l->ent_coef_loss},
        {"entropy", l->entropy},                 {"env_steps_per_s", l->env_steps_per_s},
        {"updates_per_s", l->updates_per_s}};
    for (const auto& [key, value] : scalars) add(&curves->scalars[key], step, value);
  } else if (const auto* v = std::get_if<EvalRecord>(&record)) {
    add(&curves->eval_return, step, v->mean_return);
    add(&curves->eval_task_score, step, v->task_score);
  }
  curves->last_step = std::max(curves->last_step, static_cast<long long>(step));
  ++curves->records;
}

void AddTrainingLine(const nlohmann::json& line, TrainingCurves* curves) {
  auto record = RecordFromJson(line);
  if (record)
    AddTrainingRecord(*record, curves);
  else
    ++curves->bad_lines;
}

}  // namespace aro
