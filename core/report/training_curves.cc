#include "core/report/training_curves.h"

#include <algorithm>
#include <cmath>

namespace aro {

void AddTrainingRecord(const nlohmann::json& r, TrainingCurves* curves) {
  if (!r.is_object()) {
    ++curves->bad_lines;
    return;
  }
  std::string type = r.value("type", "");
  double step = r.value("step", 0.0);
  auto finite = [&r](const char* key) {
    return r.contains(key) && r[key].is_number() && std::isfinite(r[key].get<double>());
  };
  if (type == "episode") {
    if (finite("return")) curves->episode_return.Add(step, r["return"].get<double>());
    if (finite("length")) curves->episode_length.Add(step, r["length"].get<double>());
    if (r.contains("terms") && r["terms"].is_object())
      for (auto& [name, v] : r["terms"].items())
        if (v.is_number() && std::isfinite(v.get<double>())) curves->terms[name].Add(step, v.get<double>());
  } else if (type == "log") {
    for (const char* key : {"critic_loss", "actor_loss", "ent_coef", "ent_coef_loss", "entropy",
                            "env_steps_per_s", "updates_per_s"})
      if (finite(key)) curves->scalars[key].Add(step, r[key].get<double>());
  } else if (type == "eval") {
    if (finite("mean_return")) curves->eval_return.Add(step, r["mean_return"].get<double>());
    if (finite("task_score")) curves->eval_task_score.Add(step, r["task_score"].get<double>());
  } else {
    ++curves->bad_lines;
    return;
  }
  curves->last_step = std::max(curves->last_step, static_cast<long long>(step));
  ++curves->records;
}

}  // namespace aro
