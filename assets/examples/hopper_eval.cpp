// Hopper evaluation: how far and how fast it moved forward while staying up.
#include "aro_api.h"

#include <cmath>

extern "C" void aro_evaluate(const aro::Episode& ep, aro::Metrics& m) {
  int n = ep.length();
  if (n <= 0) {
    m.set("task_score", 0.0);
    return;
  }
  double x0 = ep.step(0).qpos_before(0);
  double x1 = ep.last().qpos(0);
  double distance = x1 - x0;
  double mean_velocity = distance / ep.duration();
  // healthy: torso above 0.7 m and nearly upright (Hopper-v4's own rule)
  int healthy = 0;
  for (int i = 0; i < n; ++i) {
    aro::StepView s = ep.step(i);
    double z = s.qpos(1), angle = s.qpos(2);
    if (z > 0.7 && std::fabs(angle) < 0.2) ++healthy;
  }
  double healthy_fraction = static_cast<double>(healthy) / n;
  m.set("distance", distance);
  m.set("mean_velocity", mean_velocity);
  m.set("healthy_fraction", healthy_fraction);
  // 1 at a sustained 2 m/s forward over a full 1000-step episode
  double speed_score = aro::clamp01(mean_velocity / 2.0);
  double survival = aro::clamp01(n / 1000.0);
  m.set("task_score", aro::clamp01(speed_score * survival * healthy_fraction));
}
