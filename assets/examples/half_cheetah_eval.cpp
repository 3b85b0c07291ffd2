// HalfCheetah evaluation: forward distance and speed; flipping over is noted.
#include "aro_api.h"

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
  // upright: the torso's up axis still points up (qpos[2] is the pitch angle)
  int upright = 0;
  for (int i = 0; i < n; ++i) {
    if (ep.step(i).body("torso").quat().up().z > 0.0) ++upright;
  }
  double upright_fraction = static_cast<double>(upright) / n;
  m.set("distance", distance);
  m.set("mean_velocity", mean_velocity);
  m.set("healthy_fraction", upright_fraction);
  // 1 at a sustained 8 m/s forward, the level of a well-trained cheetah
  m.set("task_score", aro::clamp01(mean_velocity / 8.0) * upright_fraction);
}
