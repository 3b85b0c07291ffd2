// SacConfig: every hyperparameter of SAC and of the training run, with
// Stable-Baselines3's defaults (learning_starts from rl-baselines3-zoo's
// MuJoCo block). Settable from "key=value" strings (`--config k=v`) and
// saved with every run as JSON.
#ifndef ARO_CORE_RL_SAC_CONFIG_H_
#define ARO_CORE_RL_SAC_CONFIG_H_

#include <algorithm>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/common/result.h"

namespace aro {

struct SacConfig {
  // algorithm (SB3 SAC defaults)
  double learning_rate = 3e-4;  // Adam, actor, critics and log alpha
  double adam_beta1 = 0.9;
  double adam_beta2 = 0.999;
  double adam_eps = 1e-8;
  int64_t buffer_size = 1000000;
  int64_t learning_starts = 10000;  // uniform random actions before it
  int batch_size = 256;
  double tau = 0.005;
  double gamma = 0.99;
  int train_freq = 1;        // env steps between training calls
  int gradient_steps = 1;    // gradient steps per training call
  int target_update_interval = 1;
  double init_ent_coef = 1.0;       // "auto_1.0"
  bool auto_ent_coef = true;        // false: alpha fixed at init_ent_coef
  double target_entropy = 0;        // 0 means "auto" = -act_dim
  int hidden_size = 256;            // net_arch [h, h] for actor and critics
  double log_std_min = -20, log_std_max = 2;

  // run
  int64_t total_steps = 1000000;
  uint64_t seed = 0;
  int threads = 1;                  // intra-op threads (at::set_num_threads)
  int64_t eval_interval = 10000;    // env steps; 0 disables evaluation
  int eval_episodes = 5;
  // more episodes for an evaluation that would become the kept policy; its
  // score is then the mean over all of them, so the kept score is not the
  // luckiest of many small samples; 0: none (the default until paired runs
  // show it picks better policies: docs/sac.md)
  int confirm_episodes = 0;
  int64_t log_interval = 1000;      // env steps between log records
  int64_t checkpoint_interval = 10000;  // 0: only at the end
  // the most of the training's wall time periodic checkpoints may take: one
  // holds the whole replay buffer (2.6 GB at 600k Humanoid steps, about 11 s
  // to write), so the next waits until the time since the last is at least
  // its writing time over this share; 0: every checkpoint_interval
  double checkpoint_share = 0.05;
  // critic-only gradient steps after a warm start relabels its buffer, before
  // the first env step (SacAgent::UpdateCritics)
  int64_t warm_critic_updates = 2000;
  // Adam's step size for an agent that continues after a warm start (its
  // critic-only steps included); 0: learning_rate. A smaller step keeps a
  // policy that already balances from being shaken apart by the first
  // updates under its new reward (docs/sac.md, "Warm starts")
  double warm_learning_rate = 1e-4;
  // precision of the update's large matrix products: "fp32"; "bf16" (bf16
  // inputs, fp32 sums and outputs, through oneDNN; see docs/sac.md); "auto"
  // (not an SB3 setting; the learning benchmark is docs/bench/bf16.md) is
  // bf16 where oneDNN has a native bf16 kernel (AMX or AVX-512 BF16) and
  // fp32 elsewhere
  std::string matmul = "auto";

  // Sets one field from "key=value"; unknown keys and bad values fail.
  Status Set(const std::string& key_value);
  Status SetAll(const std::vector<std::string>& key_values);
  nlohmann::json ToJson() const;
  // Missing keys keep their defaults; unknown keys fail.
  static Result<SacConfig> FromJson(const nlohmann::json& json);
  // Checks ranges (batch > 0, 0 < tau <= 1, ...).
  Status Validate() const;
  // what "matmul" means on this CPU, as a flag and as "bf16" or "fp32"
  bool UsesBf16Matmul() const;
  const char* MatmulInUse() const { return UsesBf16Matmul() ? "bf16" : "fp32"; }
  double EffectiveWarmLearningRate() const {
    return warm_learning_rate > 0 ? warm_learning_rate : learning_rate;
  }
  double EffectiveTargetEntropy(int act_dim) const {
    return target_entropy != 0 ? target_entropy : -static_cast<double>(act_dim);
  }
};

// The warm-up of random steps for a run of `steps`: rl-zoo's 10000, but a
// tenth of a short run (1000 at least), as `aro run`'s candidates and a
// short `aro train` use it.
inline int64_t ShortRunLearningStarts(int64_t steps) {
  return std::clamp<int64_t>(steps / 10, 1000, 10000);
}

}  // namespace aro

#endif  // ARO_CORE_RL_SAC_CONFIG_H_
