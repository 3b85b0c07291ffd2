// Gymnasium HalfCheetah-v4 (docs/spec-facts.md, section 3).
//
//   obs 17: qpos[1:9], qvel                           act 6   dt 0.01 x 5
//   reward: forward (qpos[0] velocity), ctrl -0.1 |a|^2
//   never terminates
#include "core/sim/robots/robot_util.h"

namespace aro {

RobotSpec HalfCheetahRobot() {
  RobotSpec s;
  s.name = "half_cheetah";
  s.aliases = {"halfcheetah"};
  s.gym_id = "HalfCheetah-v4";
  s.summary = "Gymnasium HalfCheetah-v4: planar two-legged runner, 6 actuators";
  s.mjcf_path = RobotPath("half_cheetah.xml");
  s.frame_skip = 5;
  s.obs_dim = 17;
  s.observe = [](const mjModel*, const mjData* d, double* obs) {
    for (int i = 0; i < 8; ++i) obs[i] = d->qpos[1 + i];
    for (int i = 0; i < 9; ++i) obs[8 + i] = d->qvel[i];
  };
  s.label_observation = [](const mjModel* m, std::vector<std::string>* labels) {
    AddQposLabels(m, 1, labels);
    AddQvelLabels(m, "", labels);
  };
  s.standard_reward = [](const StepView& v, RewardTerms& r) {
    r.add("forward", 1.0 * (v.qpos(0) - v.qpos_before(0)) / v.dt());
    r.add("ctrl", -0.1 * v.action_squared_norm());
  };
  s.reward_text =
      "forward = 1.0 * (x_after - x_before) / dt with x = qpos[0]; ctrl = -0.1 * sum(action^2). "
      "reward = forward + ctrl. No healthy term.";
  s.termination_text = "never terminates; truncated after 1000 steps";
  s.reset_noise = [](const mjModel* m, mjData* d, Rng& rng) {
    UniformNoise(d->qpos, m->qpos0, m->nq, 0.1, rng);
    std::normal_distribution<double> n(0.0, 1.0);
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = 0.1 * n(rng);
  };
  s.reset_text = "qpos = qpos0 + U(-0.1, 0.1), qvel = 0.1 * N(0, 1), per entry";

  RulesDefaults& r = s.rules;
  r.x = "s.qpos(0)";
  r.x_before = "s.qpos_before(0)";
  // no health rule: the episode never ends early
  r.upright = "std::cos(s.qpos(2))";
  // lying on its back counts as a fall for standing still...
  r.not_fallen = "std::cos(s.qpos(2)) > 0.0";
  // ... but running flipped over still moves the cheetah
  r.may_move_flipped = true;
  r.ctrl_weight = 0.1;
  r.healthy_weight = 0;
  r.forward_weight = 1.0;
  r.stand_height = 0.7;
  r.forward_target = 1.0;
  r.backward_target = 0.5;
  r.fast_target = 3.0;
  r.jump_target = 0.2;
  // Gymnasium's best cheetahs run at about 12-15 m/s
  r.max_speed = 15.0;
  // it can bound off both legs: 0.1 m above standing is in the air
  r.hop_height = 0.1;

  // the cheetah cannot fall, so it needs fewer steps than the hopper
  // (docs/benchmarks.md)
  s.bench_steps = 60000;
  return s;
}

}  // namespace aro
