// Gymnasium Humanoid-v4 (docs/spec-facts.md, section 4).
//
//   obs 376: qpos[2:], qvel, cinert, cvel, qfrc_actuator, cfrc_ext
//   act 17   dt 0.003 x 5
//   reward: forward 1.25 (centre-of-mass velocity), healthy 5, ctrl -0.1 |a|^2
//   terminates when unhealthy
#include "core/sim/robots/robot_util.h"

namespace aro {

RobotSpec HumanoidRobot() {
  RobotSpec s;
  s.name = "humanoid";
  s.gym_id = "Humanoid-v4";
  s.summary = "Gymnasium Humanoid-v4: 3D humanoid, 17 actuators";
  s.mjcf_path = RobotPath("humanoid.xml");
  s.frame_skip = 5;
  s.obs_dim = 376;
  s.observe = [](const mjModel* m, const mjData* d, double* obs) {
    int k = 0;
    for (int i = 2; i < m->nq; ++i) obs[k++] = d->qpos[i];
    for (int i = 0; i < m->nv; ++i) obs[k++] = d->qvel[i];
    for (int i = 0; i < 10 * m->nbody; ++i) obs[k++] = d->cinert[i];
    for (int i = 0; i < 6 * m->nbody; ++i) obs[k++] = d->cvel[i];
    for (int i = 0; i < m->nv; ++i) obs[k++] = d->qfrc_actuator[i];
    for (int i = 0; i < 6 * m->nbody; ++i) obs[k++] = d->cfrc_ext[i];
  };
  s.label_observation = [](const mjModel* m, std::vector<std::string>* l) {
    AddQposLabels(m, 2, l);
    AddQvelLabels(m, "", l);
    static const char* kInert[] = {"Ixx", "Iyy",  "Izz",  "Ixy",  "Ixz",
                                   "Iyz", "m*dx", "m*dy", "m*dz", "m"};
    static const char* kVel6[] = {"wx", "wy", "wz", "vx", "vy", "vz"};
    static const char* kFrc6[] = {"tx", "ty", "tz", "fx", "fy", "fz"};
    for (int b = 0; b < m->nbody; ++b)
      for (int i = 0; i < 10; ++i) l->push_back("cinert " + BodyName(m, b) + " " + kInert[i]);
    for (int b = 0; b < m->nbody; ++b)
      for (int i = 0; i < 6; ++i) l->push_back("cvel " + BodyName(m, b) + " " + kVel6[i]);
    for (int i = 0; i < m->nv; ++i)
      l->push_back("qfrc_actuator[" + std::to_string(i) + "] " + CoordinateName(m, i, true));
    for (int b = 0; b < m->nbody; ++b)
      for (int i = 0; i < 6; ++i) l->push_back("cfrc_ext " + BodyName(m, b) + " " + kFrc6[i]);
  };
  s.standard_reward = [](const StepView& v, RewardTerms& r) {
    r.add("forward", 1.25 * (v.com().x - v.com_before().x) / v.dt());
    r.add("healthy", 5.0);
    r.add("ctrl", -0.1 * v.action_squared_norm());
  };
  s.reward_text =
      "forward = 1.25 * (com_x_after - com_x_before) / dt with the mass-weighted centre of mass "
      "of all bodies (xipos); healthy = 5.0 on every step (v4 pays it on the terminating step "
      "too); ctrl = -0.1 * sum(ctrl^2). reward = forward + healthy + ctrl. No contact cost in v4.";
  s.is_healthy = [](const mjModel*, const mjData* d) {
    return d->qpos[2] > 1.0 && d->qpos[2] < 2.0;
  };
  s.termination_text =
      "terminates when unhealthy: healthy requires 1.0 < torso height qpos[2] < 2.0; "
      "truncated after 1000 steps";
  s.reset_noise = [](const mjModel* m, mjData* d, Rng& rng) {
    UniformNoise(d->qpos, m->qpos0, m->nq, 1e-2, rng);
    UniformNoise(d->qvel, nullptr, m->nv, 1e-2, rng);
  };
  s.reset_text =
      "qpos = qpos0 + U(-0.01, 0.01) (quaternion included, renormalized by mj_forward), "
      "qvel = U(-0.01, 0.01), per entry";

  RulesDefaults& r = s.rules;
  r.x = "s.com().x";
  r.x_before = "s.com_before().x";
  r.healthy = "s.qpos(2) > 1.0 && s.qpos(2) < 2.0";
  r.upright = "s.body(\"torso\").quat().up().z";
  r.ctrl_weight = 0.1;
  r.healthy_weight = 5.0;
  r.forward_weight = 1.25;
  r.stand_height = 1.4;
  r.forward_target = 0.3;
  r.backward_target = 0.2;
  r.fast_target = 1.0;
  r.jump_target = 0.15;
  // trained humanoids walk at about 1-2 m/s; 3 m/s is a sprint
  r.max_speed = 3.0;
  // a two-footed hop lifts the torso about 0.05 m above standing
  r.hop_height = 0.05;

  // Judged on ten episodes, a humanoid must not fall in any: from scratch,
  // walk forward and stand still were satisfied in their first iteration at
  // 800k steps, where 300k left falls in 2-6 of 10 after three iterations
  // (docs/bench/humanoid-budget.md)
  s.bench_steps = 800000;
  return s;
}

}  // namespace aro
