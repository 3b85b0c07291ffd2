// SacAgent: the networks, optimizers and one SAC gradient step, exactly in
// Stable-Baselines3's order (see docs/sac.md and docs/spec-facts.md, section 5):
//   1. actor on s (and, batched in the same products, on s')
//   2. entropy loss -mean(log_alpha * (log_pi + target).detach()), Adam step
//   3. critic target from the current actor on s', target critics, alpha
//      taken before its update
//   4. critic loss 0.5 * sum_i MSE(Q_i(s, a), y), Adam step
//   5. actor loss mean(alpha * log_pi - min_i Q_i(s, a_pi)) with the updated
//      critics, Adam step
//   6. Polyak update of the target critics
// The gradients are written out by hand (and checked against autograd in
// tests/rl): this is what lets the step skip the critics' weight gradients
// during the actor step, run both critics as one batched product, fuse the
// optimizer into one pass over a flat buffer, and allocate nothing per step.
//
// LibTorch stays inside sac_agent.cc; this header is torch-free.
//
// Threading: an agent belongs to one thread. The intra-op thread count is
// process-wide (at::set_num_threads), set from config.threads on creation.
#ifndef ARO_CORE_RL_SAC_AGENT_H_
#define ARO_CORE_RL_SAC_AGENT_H_

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <random>
#include <vector>

#include "core/common/result.h"
#include "core/rl/sac_config.h"

namespace aro {

// Flat parameter layouts, row-major, torch.nn.Linear convention y = x W^T + b.
// Actor: W1 [H,O] b1 [H] W2 [H,H] b2 [H] Wh [2A,H] bh [2A]; the head's first
// A rows are the mean, the last A the log std (SB3's two heads, stacked).
struct ActorLayout {
  ActorLayout(int obs_dim, int act_dim, int hidden);
  int obs_dim, act_dim, hidden;
  size_t w1, b1, w2, b2, wh, bh, size;
};
// Both critics, stacked on a leading axis of 2: W1 [2,H,O+A] b1 [2,H]
// W2 [2,H,H] b2 [2,H] W3 [2,1,H] b3 [2]. Q_i's input is concat(obs, action).
struct CriticLayout {
  CriticLayout(int obs_dim, int act_dim, int hidden);
  int in, hidden;
  size_t w1, b1, w2, b2, w3, b3, size;
};

struct SacUpdateStats {
  double critic_loss = 0, actor_loss = 0;
  double ent_coef = 0;       // alpha used by this step (before its update)
  double ent_coef_loss = 0;
  double entropy = 0;        // -mean(log_pi) over the batch
};

// One action dimension of SB3's squashed Gaussian: u = mu + std * eps,
// a = tanh(u); returns log N(u; mu, std) - log(1 - a^2 + 1e-6), the log-prob
// in the normalized action space. `log_std` is already clamped.
inline float SquashedGaussianSample(float mu, float log_std, float eps, float* action,
                                    float* std_out) {
  const float half_log_2pi = 0.9189385332046727f;  // log(sqrt(2 pi))
  float sd = std::exp(log_std);
  float u = mu + sd * eps;
  float a = std::tanh(u);
  float d = u - mu;
  *action = a;
  *std_out = sd;
  return -(d * d) / (2 * sd * sd) - log_std - half_log_2pi - std::log(1.0f - a * a + 1e-6f);
}

// Runs an actor on one observation without allocating (used by SacAgent and
// Policy). `params` must outlive the runner and follow ActorLayout.
class ActorRunner {
 public:
  ActorRunner(int obs_dim, int act_dim, int hidden, const float* params, double log_std_min,
              double log_std_max);
  ~ActorRunner();
  ActorRunner(const ActorRunner&) = delete;
  ActorRunner& operator=(const ActorRunner&) = delete;
  // normalized action in [-1, 1]: tanh(mean), or tanh(mean + std * eps)
  // with eps drawn from `rng` (required when !deterministic)
  void Act(const double* obs, bool deterministic, std::mt19937_64* rng, float* action);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class SacAgent {
 public:
  // Initializes as PyTorch's Linear does (uniform +-1/sqrt(fan_in)) from
  // config.seed; targets start as copies of the critics.
  SacAgent(const SacConfig& config, int obs_dim, int act_dim);
  ~SacAgent();
  SacAgent(const SacAgent&) = delete;
  SacAgent& operator=(const SacAgent&) = delete;
  SacAgent(SacAgent&&) noexcept;
  SacAgent& operator=(SacAgent&&) noexcept;

  int obs_dim() const;
  int act_dim() const;
  int batch_size() const;

  // The batch the next Update() trains on; fill it before each call
  // (ReplayBuffer::Sample writes straight into these).
  float* batch_obs();       // batch x obs_dim
  float* batch_next_obs();  // batch x obs_dim
  float* batch_action();    // batch x act_dim, normalized
  float* batch_reward();    // batch
  float* batch_done();      // batch, 1 for termination only

  SacUpdateStats Update();
  // A gradient step of the critics alone (and their targets): the actor and
  // the entropy coefficient stay. After a warm start relabels the buffer
  // under a new reward, this lets the critics learn what the new reward pays
  // before the actor follows them (else the actor climbs the old reward's Q).
  SacUpdateStats UpdateCritics();
  // Action for one observation, normalized to [-1, 1].
  void Act(const double* obs, bool deterministic, float* action);

  double log_ent_coef() const;
  int64_t num_updates() const;
  const SacConfig& config() const;
  // Adam's step size for the actor, critics and log alpha from the next
  // update on (a warm start's refinement uses a smaller one); the moments
  // are kept. Not part of Save/Load: the trainer's checkpoint carries it.
  void set_learning_rate(double learning_rate);

  // parameters and the last step's gradients and noise (tests, checkpoints)
  float* actor_params();
  float* critic_params();
  float* target_params();
  const float* actor_grad() const;
  const float* critic_grad() const;
  double log_ent_coef_grad() const;
  const float* last_noise() const;  // 2*batch x act_dim: rows for s, then s'
  const ActorLayout& actor_layout() const;
  const CriticLayout& critic_layout() const;

  // Everything needed to resume: parameters, Adam moments and step counts,
  // log alpha, the update counter and the noise generator.
  void Save(std::ostream& out) const;
  Status Load(std::istream& in);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The same matrix products as one Update() (batch, widths from config),
// timed alone on dummy data: the arithmetic bound in updates per second.
double GemmBoundUpdatesPerSecond(const SacConfig& config, int obs_dim, int act_dim,
                                 double seconds);

// Multiply-add FLOPs of those products for one update.
double FlopsPerUpdate(const SacConfig& config, int obs_dim, int act_dim);
// GFLOP/s of one plain n x n x n float matrix product (at::mm), timed alone.
double MatmulGflops(int n, double seconds);

// Sets LibTorch's intra-op thread count (process-wide).
void SetTorchThreads(int threads);

}  // namespace aro

#endif  // ARO_CORE_RL_SAC_AGENT_H_
