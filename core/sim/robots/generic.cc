// A generic robot for any MJCF file: observation qpos then qvel, actions
// from actuator_ctrlrange, no reward, no termination, no reset noise.
#include <filesystem>

#include "core/sim/robots/robot_util.h"

namespace aro {

RulesDefaults GenericRulesDefaults() {
  RulesDefaults r;
  // the root body stands in for a torso whose name we do not know
  r.x = "s.root().com().x";
  r.x_before = "s.root().com_before().x";
  r.upright = "s.root().quat().up().z";
  r.ctrl_weight = 1e-2;
  r.healthy_weight = 0;
  r.forward_weight = 1.0;
  r.forward_target = 0.3;
  r.backward_target = 0.2;
  r.fast_target = 1.0;
  r.jump_target = 0.2;
  // a robot of unknown size: generous, but not 100 m/s
  r.max_speed = 5.0;
  // no standing height is known, so a hop cannot be told from standing:
  // hop_height stays 0
  return r;
}

Result<RobotSpec> GenericRobot(const std::string& mjcf_path) {
  std::string path = std::filesystem::absolute(mjcf_path).string();
  auto model = LoadModel(path);
  if (!model) return MakeError(model.error());
  const mjModel* m = model->get();
  RobotSpec s;
  s.name = std::filesystem::path(path).stem().string();
  s.generic = true;
  s.mjcf_path = path;
  s.summary = "generic robot from " + path;
  s.frame_skip = 1;
  s.obs_dim = m->nq + m->nv;
  s.observe = [nq = m->nq, nv = m->nv](const mjModel*, const mjData* d, double* obs) {
    for (int i = 0; i < nq; ++i) obs[i] = d->qpos[i];
    for (int i = 0; i < nv; ++i) obs[nq + i] = d->qvel[i];
  };
  s.label_observation = [](const mjModel* m, std::vector<std::string>* labels) {
    AddQposLabels(m, 0, labels);
    AddQvelLabels(m, "", labels);
  };
  s.reward_text = "none: a generic robot has no default reward";
  s.termination_text = "never terminates; truncated after 1000 steps";
  s.reset_text = "no noise: qpos = qpos0, qvel = 0";
  s.rules = GenericRulesDefaults();
  s.label_observation(m, &s.obs_labels);
  return s;
}

}  // namespace aro
