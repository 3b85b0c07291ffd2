// Humanoid-v4 standard reward, written against aro_api.h.
// reward = forward + healthy + ctrl (v4 has no contact cost)
#include "aro_api.h"

extern "C" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {
  // forward velocity of the whole-body centre of mass
  r.add("forward", 1.25 * (s.com().x - s.com_before().x) / s.dt());
  // Gymnasium v4 pays the healthy reward on every step, the last one included
  r.add("healthy", 5.0);
  // control cost on the applied action
  r.add("ctrl", -0.1 * s.action_squared_norm());
}
