// Hopper-v4 standard reward, written against aro_api.h.
// reward = forward + healthy + ctrl
#include "aro_api.h"

extern "C" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {
  // forward velocity of the root slide joint qpos[0]
  r.add("forward", 1.0 * (s.qpos(0) - s.qpos_before(0)) / s.dt());
  // Gymnasium v4 pays the healthy reward on every step, the last one included
  r.add("healthy", 1.0);
  // control cost on the applied action
  r.add("ctrl", -1e-3 * s.action_squared_norm());
}
