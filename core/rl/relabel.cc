#include "core/rl/relabel.h"

#include <chrono>
#include <string>
#include <vector>

#include "core/rl/policy.h"

namespace aro {

Result<RelabelStats> RelabelBuffer(Env& env, ReplayBuffer* buffer) {
  if (buffer->state_dim() == 0)
    return MakeError("the replay buffer holds no physics states (it was saved by an older aro), "
                     "so it cannot be relabeled");
  if (buffer->state_dim() != env.replay_state_size() || buffer->obs_dim() != env.obs_dim() ||
      buffer->act_dim() != env.act_dim())
    return MakeError("the replay buffer does not fit this robot (state " +
                     std::to_string(buffer->state_dim()) + " vs " +
                     std::to_string(env.replay_state_size()) + ")");
  const auto t0 = std::chrono::steady_clock::now();
  const int act_dim = env.act_dim(), obs_dim = env.obs_dim();
  std::vector<double> action(act_dim);
  RelabelStats stats;
  for (int64_t i = 0; i < buffer->size(); ++i) {
    UnscaleAction(buffer->action(i), env.action_low().data(), env.action_high().data(), act_dim,
                  action.data());
    const StepOutcome out = env.Replay(buffer->state(i), action.data());
    const double* next = env.observation();
    const float* stored = buffer->next_obs(i);
    for (int k = 0; k < obs_dim; ++k) {
      if (static_cast<float>(next[k]) != stored[k]) {
        ++stats.mismatched_obs;
        break;
      }
    }
    stats.changed_done += (buffer->done(i) != 0) != out.terminated;
    stats.terminations += out.terminated;
    buffer->Relabel(i, out.reward, out.terminated);
    ++stats.transitions;
  }
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // the env was left mid-replay: a caller starts its next episode with Reset
  env.Reset();
  return stats;
}

bool UpgradeLegacyReplayStates(Env& env, ReplayBuffer* buffer) {
  // a buffer without states has state_dim 0, which no legacy layout has
  if (buffer->state_dim() != LegacyReplayStateSize(env.model())) return false;
  std::vector<double> action(env.act_dim());
  buffer->ConvertStates(env.replay_state_size(),
                        [&](int64_t i, const double* legacy, double* state) {
                          UnscaleAction(buffer->action(i), env.action_low().data(),
                                        env.action_high().data(), env.act_dim(), action.data());
                          env.UpgradeLegacyReplayState(legacy, action.data(), state);
                        });
  return true;
}

}  // namespace aro
