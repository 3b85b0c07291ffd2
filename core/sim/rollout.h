// Rollout: an episode of a policy on an Env, the one loop that training,
// evaluation, recorded evaluation episodes, smoke tests and `aro env
// rollout` share. EpisodeStepper is the same loop one step at a time, for
// callers that do other work between steps (SAC updates) or count steps
// rather than episodes (smoke tests, benchmarks).
//
// Seeding, the one rule: every episode starts with env.Seed(seed) and then
// env.Reset(), so its reset noise depends on its own seed alone, never on
// the episodes before it. A caller running several episodes gives episode
// k the seed EpisodeSeed(base, k); recorded evaluation episodes keep the
// rule their files were written with (base + 7919 k, core/loop/workers.cc).
// Randomness inside the policy (random actions, a sampling actor) belongs to
// the policy: Rollout hands it observations only.
//
// Threading: like Env, all of this belongs to the env's thread.
#ifndef ARO_CORE_SIM_ROLLOUT_H_
#define ARO_CORE_SIM_ROLLOUT_H_

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/sim/env.h"
#include "core/sim/episode.h"
#include "core/sim/robot.h"

namespace aro {

// Writes env.act_dim() actions, in env units, for an observation.
using ActionSource = std::function<void(const double* obs, double* action)>;

// Uniform actions in the env's action box, drawn from *rng (which must
// outlive the source); a sequence of episodes shares the generator.
ActionSource UniformRandomActions(const Env& env, Rng* rng);
// All-zero actions for `act_dim` actuators.
ActionSource ZeroActions(int act_dim);

// The seed of episode `index` of a run whose base seed is `base`:
// SplitMix64(SplitMix64(base) ^ index), so neighbouring bases and indices
// give unrelated noise.
uint64_t EpisodeSeed(uint64_t base, uint64_t index);
// One SplitMix64 step, for seeds derived in other ways.
uint64_t SplitMix64(uint64_t x);

// (name, value) pairs in first-seen order, the order reward code adds them.
using NamedSums = std::vector<std::pair<std::string, double>>;
// Adds `value` to the entry called `name`, appending it when new.
void AddNamed(std::string_view name, double value, NamedSums* sums);

// Sees an episode as it is played.
class EpisodeSink {
 public:
  virtual ~EpisodeSink() = default;
  // after the reset: env holds state 0
  virtual void OnReset(const Env& env) = 0;
  // after each step: env holds the state `action` led to, and its terms
  virtual void OnStep(const Env& env, const double* action, const StepOutcome& outcome) = 0;
};

// Records the episode as a RecordedEpisode (states, actions, rewards, named
// terms; a term missing at a step counts 0 there).
class EpisodeRecorder final : public EpisodeSink {
 public:
  void OnReset(const Env& env) override;
  void OnStep(const Env& env, const double* action, const StepOutcome& outcome) override;
  const RecordedEpisode& episode() const { return episode_; }
  RecordedEpisode TakeEpisode() { return std::move(episode_); }

 private:
  void PushState(const Env& env);
  RecordedEpisode episode_;
};

// Sums each named reward term over the episode.
class TermTotals final : public EpisodeSink {
 public:
  void OnReset(const Env&) override { sums_.clear(); }
  void OnStep(const Env& env, const double* action, const StepOutcome& outcome) override;
  const NamedSums& sums() const { return sums_; }

 private:
  NamedSums sums_;
};

struct RolloutResult {
  double ret = 0;  // sum of the rewards
  int length = 0;  // steps taken
  bool terminated = false;
  bool truncated = false;  // the env's time limit
  bool stopped = false;    // RolloutLimits ended it before either
};

struct RolloutLimits {
  int max_steps = 0;                          // > 0: stop after this many steps
  const std::atomic<bool>* cancel = nullptr;  // polled after each step
};

// Steps one env through episodes: Begin, then Step until done(), then Begin
// again. Tallies the episode and tells the sink (optional, not owned).
class EpisodeStepper {
 public:
  explicit EpisodeStepper(Env& env, EpisodeSink* sink = nullptr) : env_(env), sink_(sink) {}
  // Seeds and resets the env; returns the first observation (the env's
  // buffer: valid until the next Step).
  const double* Begin(uint64_t seed);
  // One env step with `action` (env units); afterwards env.observation() is
  // the next observation.
  StepOutcome Step(const double* action);
  bool done() const { return result_.terminated || result_.truncated; }
  const RolloutResult& result() const { return result_; }

 private:
  Env& env_;
  EpisodeSink* sink_;
  RolloutResult result_;
};

// One whole episode of `policy` on `env` from `seed` (see the rule above).
RolloutResult Rollout(Env& env, const ActionSource& policy, uint64_t seed,
                      EpisodeSink* sink = nullptr, const RolloutLimits& limits = {});

}  // namespace aro

#endif  // ARO_CORE_SIM_ROLLOUT_H_
