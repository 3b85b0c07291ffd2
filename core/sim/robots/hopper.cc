// Gymnasium Hopper-v4 (docs/spec-facts.md, section 2).
//
//   obs 11: qpos[1:6], qvel clipped to [-10, 10]      act 3   dt 0.002 x 4
//   reward: forward (qpos[0] velocity), healthy 1, ctrl -1e-3 |a|^2
//   terminates when unhealthy
#include <algorithm>

#include "core/sim/robots/robot_util.h"

namespace aro {

RobotSpec HopperRobot() {
  RobotSpec s;
  s.name = "hopper";
  s.gym_id = "Hopper-v4";
  s.summary = "Gymnasium Hopper-v4: one-legged planar hopper, 3 actuators";
  s.mjcf_path = RobotPath("hopper.xml");
  s.frame_skip = 4;
  s.obs_dim = 11;
  s.observe = [](const mjModel*, const mjData* d, double* obs) {
    for (int i = 0; i < 5; ++i) obs[i] = d->qpos[1 + i];
    for (int i = 0; i < 6; ++i) obs[5 + i] = std::clamp(d->qvel[i], -10.0, 10.0);
  };
  s.label_observation = [](const mjModel* m, std::vector<std::string>* labels) {
    AddQposLabels(m, 1, labels);
    AddQvelLabels(m, " (clipped to [-10, 10])", labels);
  };
  s.standard_reward = [](const StepView& v, RewardTerms& r) {
    r.add("forward", 1.0 * (v.qpos(0) - v.qpos_before(0)) / v.dt());
    // v4 quirk: paid whenever terminate_when_unhealthy is true, so always
    r.add("healthy", 1.0);
    r.add("ctrl", -1e-3 * v.action_squared_norm());
  };
  s.reward_text =
      "forward = 1.0 * (x_after - x_before) / dt with x = qpos[0]; healthy = 1.0 on every step "
      "(Gymnasium v4 pays it on the terminating step too); ctrl = -0.001 * sum(action^2). "
      "reward = forward + healthy + ctrl.";
  s.is_healthy = [](const mjModel* m, const mjData* d) {
    double z = d->qpos[1], angle = d->qpos[2];
    if (!AllFiniteWithin(d->qpos + 2, m->nq - 2, 100.0)) return false;
    if (!AllFiniteWithin(d->qvel, m->nv, 100.0)) return false;
    return z > 0.7 && angle > -0.2 && angle < 0.2;
  };
  s.termination_text =
      "terminates when unhealthy: healthy requires 0.7 < torso height qpos[1], "
      "-0.2 < torso angle qpos[2] < 0.2, and |qpos[2:]|, |qvel| all below 100 (unclipped); "
      "truncated after 1000 steps";
  s.reset_noise = [](const mjModel* m, mjData* d, Rng& rng) {
    UniformNoise(d->qpos, m->qpos0, m->nq, 5e-3, rng);
    UniformNoise(d->qvel, nullptr, m->nv, 5e-3, rng);
  };
  s.reset_text = "qpos = qpos0 + U(-0.005, 0.005), qvel = U(-0.005, 0.005), per entry";

  RulesDefaults& r = s.rules;
  r.x = "s.qpos(0)";
  r.x_before = "s.qpos_before(0)";
  // is_healthy's height and angle bounds, in the generated code's API
  r.healthy = "s.qpos(1) > 0.7 && std::fabs(s.qpos(2)) < 0.2";
  r.upright = "std::cos(s.qpos(2))";
  r.ctrl_weight = 1e-3;
  r.healthy_weight = 1.0;
  r.forward_weight = 1.0;
  r.stand_height = 1.25;
  r.forward_target = 0.5;
  r.backward_target = 0.3;
  r.fast_target = 1.5;
  r.jump_target = 0.25;
  // Gymnasium's best hoppers run at about 3-4 m/s
  r.max_speed = 4.0;
  // a rise of 0.1 m above the standing pose leaves the ground
  r.hop_height = 0.1;
  r.moves_by_hopping = true;

  // a gait that does not fall in any evaluation episode takes about 100k
  // steps; at 60k two of three hopper rows still fell (docs/benchmarks.md)
  s.bench_steps = 100000;
  return s;
}

}  // namespace aro
