// Relabeling: the transitions of a replay buffer under a new reward and
// termination. A warm-started candidate keeps the experience of the agent it
// starts from, but that experience was labeled by another reward; each stored
// step is taken again from its recorded physics state (Env::Replay), so the
// new reward sees exactly what it would have seen had it been the reward
// when the step was collected.
//
// Threading: the calling thread, which must own `env`.
#ifndef ARO_CORE_RL_RELABEL_H_
#define ARO_CORE_RL_RELABEL_H_

#include <cstdint>

#include "core/common/result.h"
#include "core/rl/replay_buffer.h"
#include "core/sim/env.h"

namespace aro {

struct RelabelStats {
  int64_t transitions = 0;
  int64_t terminations = 0;     // transitions that end in a termination now
  int64_t changed_done = 0;     // done flags that differ from the old labels
  // replayed next observations that differ from the stored ones: 0 unless
  // the model changed under the buffer (then the labels are approximate)
  int64_t mismatched_obs = 0;
  double seconds = 0;
  double per_second() const { return seconds > 0 ? transitions / seconds : 0; }
};

// Replays every stored transition on `env` (with the reward and termination
// it has now) and writes the new reward and done into `buffer`. An error,
// leaving the buffer as it was, when the buffer holds no physics states or
// they do not fit the env.
Result<RelabelStats> RelabelBuffer(Env& env, ReplayBuffer* buffer);

// Rewrites the states of a buffer saved before 2026-12-22 (each step's start,
// LegacyReplayStateSize values) as Env::replay_state()s, by simulating each
// step up to its last substep; true if it did. Other buffers are left as
// they are. Leaves `env` mid-step: Reset before stepping it.
bool UpgradeLegacyReplayStates(Env& env, ReplayBuffer* buffer);

}  // namespace aro

#endif  // ARO_CORE_RL_RELABEL_H_
