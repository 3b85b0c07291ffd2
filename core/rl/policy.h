// Policy: a trained actor for rollouts, loaded from a run's policy.bin.
// Torch-free header; one forward costs a few tens of microseconds.
//
// File format (little-endian): "APO1", uint32 header length, a JSON header
// {"obs_dim", "act_dim", "hidden", "log_std_min", "log_std_max",
//  "action_low": [...], "action_high": [...], "robot", "step"}, then the
// actor's parameters as float32 in ActorLayout order (core/rl/sac_agent.h).
//
// Threading: a Policy belongs to one thread (it owns scratch buffers).
#ifndef ARO_CORE_RL_POLICY_H_
#define ARO_CORE_RL_POLICY_H_

#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/common/result.h"

namespace aro {

struct PolicyInfo {
  int obs_dim = 0, act_dim = 0, hidden = 256;
  double log_std_min = -20, log_std_max = 2;
  std::vector<double> action_low, action_high;
  std::string robot;
  int64_t step = 0;
};

class Policy {
 public:
  static Result<Policy> Load(const std::string& path);
  // Writes a policy file atomically; `params` follow ActorLayout.
  static Status Save(const std::string& path, const PolicyInfo& info, const float* params);

  Policy(Policy&&) noexcept;
  Policy& operator=(Policy&&) noexcept;
  ~Policy();

  // action in env units: low + (a + 1) / 2 * (high - low), a = tanh(mean)
  // when deterministic, else sampled with this policy's generator
  void Act(const double* obs, bool deterministic, double* action);
  // the same action, normalized to [-1, 1]
  void ActNormalized(const double* obs, bool deterministic, float* action);
  void Seed(uint64_t seed);

  const PolicyInfo& info() const;
  // the actor's parameters, ActorLayout order
  const float* params() const;
  int obs_dim() const { return info().obs_dim; }
  int act_dim() const { return info().act_dim; }

 private:
  Policy();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Maps normalized actions to env units (SB3's unscale_action).
inline void UnscaleAction(const float* a, const double* low, const double* high, int n,
                          double* out) {
  for (int i = 0; i < n; ++i) out[i] = low[i] + 0.5 * (a[i] + 1.0) * (high[i] - low[i]);
}

}  // namespace aro

#endif  // ARO_CORE_RL_POLICY_H_
