// ReplayBuffer: preallocated float32 transitions, sampled uniformly with
// replacement from a caller's seeded generator, as SB3's ReplayBuffer does
// (optimize_memory_usage=False, handle_timeout_termination=True).
//
// Actions are stored normalized to [-1, 1]. `done` must already be the
// effective flag: true only for a termination, false for a time-limit
// truncation (which therefore bootstraps). next_obs of an episode's final
// step is its true final observation, not the next episode's reset.
//
// With state_dim > 0 each transition also keeps the physics state its step
// can be taken again from (Env::replay_state): the env can replay the step,
// so a warm start can relabel reward and done under a new reward function
// (core/rl/relabel.h). The normalized action is enough to replay: the env
// action is UnscaleAction of it, computed the same way.
//
// Threading: one thread.
#ifndef ARO_CORE_RL_REPLAY_BUFFER_H_
#define ARO_CORE_RL_REPLAY_BUFFER_H_

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <random>
#include <vector>

#include "core/common/result.h"

namespace aro {

class ReplayBuffer {
 public:
  ReplayBuffer(int64_t capacity, int obs_dim, int act_dim, int state_dim = 0);

  // `state`: state_dim values (ignored when state_dim is 0)
  void Add(const double* obs, const double* next_obs, const float* action, double reward,
           bool done, const double* state = nullptr);
  // Writes `batch` rows drawn uniformly from [0, size()) into the arrays
  // (obs and next_obs: batch x obs_dim, action: batch x act_dim).
  void Sample(std::mt19937_64& rng, int batch, float* obs, float* next_obs, float* action,
              float* reward, float* done) const;

  int64_t capacity() const { return capacity_; }
  int64_t size() const { return full_ ? capacity_ : pos_; }
  int64_t position() const { return pos_; }
  bool full() const { return full_; }
  int obs_dim() const { return obs_dim_; }
  int act_dim() const { return act_dim_; }
  int state_dim() const { return state_dim_; }

  // row i of the stored arrays (for tests)
  const float* obs(int64_t i) const { return &obs_[i * obs_dim_]; }
  const float* next_obs(int64_t i) const { return &next_obs_[i * obs_dim_]; }
  const float* action(int64_t i) const { return &act_[i * act_dim_]; }
  float reward(int64_t i) const { return rew_[i]; }
  float done(int64_t i) const { return done_[i]; }
  const double* state(int64_t i) const { return &state_[i * state_dim_]; }
  // a new label for row i (relabeling)
  void Relabel(int64_t i, double reward, bool done);
  // Room for `capacity` transitions; a buffer that has wrapped to a position
  // other than 0 keeps its size (new rows would overwrite the middle).
  void Grow(int64_t capacity);
  // Rewrites every row's state as `state_dim` values: convert(i, old, new).
  void ConvertStates(int state_dim,
                     const std::function<void(int64_t, const double*, double*)>& convert);

  // Binary save of the filled part and the position; Load may grow the
  // capacity to `min_capacity` when the saved buffer has not wrapped.
  void Save(std::ostream& out) const;
  static Result<ReplayBuffer> Load(std::istream& in, int64_t min_capacity);

 private:
  int64_t capacity_;
  int obs_dim_, act_dim_, state_dim_;
  int64_t pos_ = 0;
  bool full_ = false;
  std::vector<float> obs_, next_obs_, act_, rew_, done_;
  std::vector<double> state_;
};

}  // namespace aro

#endif  // ARO_CORE_RL_REPLAY_BUFFER_H_
