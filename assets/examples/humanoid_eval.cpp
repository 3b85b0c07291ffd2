// Humanoid evaluation: forward progress of the centre of mass while standing.
#include "aro_api.h"

extern "C" void aro_evaluate(const aro::Episode& ep, aro::Metrics& m) {
  int n = ep.length();
  if (n <= 0) {
    m.set("task_score", 0.0);
    return;
  }
  double x0 = ep.step(0).com_before().x;
  double x1 = ep.last().com().x;
  double distance = x1 - x0;
  double mean_velocity = distance / ep.duration();
  // healthy: torso height between 1.0 and 2.0 m (Humanoid-v4's own rule)
  int healthy = 0;
  for (int i = 0; i < n; ++i) {
    double z = ep.step(i).qpos(2);
    if (z > 1.0 && z < 2.0) ++healthy;
  }
  double healthy_fraction = static_cast<double>(healthy) / n;
  m.set("distance", distance);
  m.set("mean_velocity", mean_velocity);
  m.set("healthy_fraction", healthy_fraction);
  // 1 at a sustained 1.5 m/s walk over a full 1000-step episode
  double speed_score = aro::clamp01(mean_velocity / 1.5);
  double survival = aro::clamp01(n / 1000.0);
  m.set("task_score", aro::clamp01(speed_score * survival * healthy_fraction));
}
