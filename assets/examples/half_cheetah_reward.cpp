// HalfCheetah-v4 standard reward, written against aro_api.h.
// reward = forward + ctrl (no healthy term, never terminates)
#include "aro_api.h"

extern "C" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {
  // forward velocity of the root slide joint qpos[0]
  r.add("forward", 1.0 * (s.qpos(0) - s.qpos_before(0)) / s.dt());
  // control cost on the applied action
  r.add("ctrl", -0.1 * s.action_squared_norm());
}
