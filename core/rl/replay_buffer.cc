#include "core/rl/replay_buffer.h"

#include <algorithm>
#include <cstring>
#include <istream>
#include <ostream>

#include "core/common/binary_io.h"

namespace aro {
namespace {

constexpr uint32_t kMagicV1 = 0x41524231;  // "ARB1": no physics states
constexpr uint32_t kMagic = 0x41524232;    // "ARB2"

}  // namespace

ReplayBuffer::ReplayBuffer(int64_t capacity, int obs_dim, int act_dim, int state_dim)
    : capacity_(std::max<int64_t>(capacity, 1)),
      obs_dim_(obs_dim),
      act_dim_(act_dim),
      state_dim_(std::max(state_dim, 0)),
      obs_(capacity_ * obs_dim),
      next_obs_(capacity_ * obs_dim),
      act_(capacity_ * act_dim),
      rew_(capacity_),
      done_(capacity_),
      state_(capacity_ * state_dim_) {}

void ReplayBuffer::Add(const double* obs, const double* next_obs, const float* action,
                       double reward, bool done, const double* state) {
  if (state_dim_ > 0 && state != nullptr)
    std::memcpy(&state_[pos_ * state_dim_], state, sizeof(double) * state_dim_);
  float* o = &obs_[pos_ * obs_dim_];
  float* n = &next_obs_[pos_ * obs_dim_];
  for (int i = 0; i < obs_dim_; ++i) {
    o[i] = static_cast<float>(obs[i]);
    n[i] = static_cast<float>(next_obs[i]);
  }
  std::memcpy(&act_[pos_ * act_dim_], action, sizeof(float) * act_dim_);
  rew_[pos_] = static_cast<float>(reward);
  done_[pos_] = done ? 1.0f : 0.0f;
  if (++pos_ == capacity_) {
    full_ = true;
    pos_ = 0;
  }
}

void ReplayBuffer::Relabel(int64_t i, double reward, bool done) {
  rew_[i] = static_cast<float>(reward);
  done_[i] = done ? 1.0f : 0.0f;
}

void ReplayBuffer::Grow(int64_t capacity) {
  if (capacity <= capacity_) return;
  // full at position 0: the rows are in order, oldest first, so it can grow
  if (full_ && pos_ != 0) return;
  if (full_) full_ = false, pos_ = capacity_;
  capacity_ = capacity;
  obs_.resize(capacity_ * obs_dim_);
  next_obs_.resize(capacity_ * obs_dim_);
  act_.resize(capacity_ * act_dim_);
  rew_.resize(capacity_);
  done_.resize(capacity_);
  state_.resize(capacity_ * state_dim_);
}

void ReplayBuffer::ConvertStates(
    int state_dim, const std::function<void(int64_t, const double*, double*)>& convert) {
  const int new_dim = std::max(state_dim, 0);
  std::vector<double> converted(capacity_ * new_dim);
  for (int64_t i = 0; i < size(); ++i)
    convert(i, &state_[i * state_dim_], &converted[i * new_dim]);
  state_dim_ = new_dim;
  state_ = std::move(converted);
}

void ReplayBuffer::Sample(std::mt19937_64& rng, int batch, float* obs, float* next_obs,
                          float* action, float* reward, float* done) const {
  std::uniform_int_distribution<int64_t> pick(0, size() - 1);
  const size_t ob = sizeof(float) * obs_dim_, ab = sizeof(float) * act_dim_;
  for (int b = 0; b < batch; ++b) {
    int64_t i = pick(rng);
    std::memcpy(obs + b * obs_dim_, &obs_[i * obs_dim_], ob);
    std::memcpy(next_obs + b * obs_dim_, &next_obs_[i * obs_dim_], ob);
    std::memcpy(action + b * act_dim_, &act_[i * act_dim_], ab);
    reward[b] = rew_[i];
    done[b] = done_[i];
  }
}

void ReplayBuffer::Save(std::ostream& out) const {
  Put(out, kMagic);
  Put(out, capacity_);
  Put(out, static_cast<int32_t>(obs_dim_));
  Put(out, static_cast<int32_t>(act_dim_));
  Put(out, static_cast<int32_t>(state_dim_));
  Put(out, pos_);
  Put(out, static_cast<uint8_t>(full_));
  const size_t n = size();
  PutArray(out, obs_.data(), n * obs_dim_);
  PutArray(out, next_obs_.data(), n * obs_dim_);
  PutArray(out, act_.data(), n * act_dim_);
  PutArray(out, rew_.data(), n);
  PutArray(out, done_.data(), n);
  PutArray(out, state_.data(), n * state_dim_);
}

Result<ReplayBuffer> ReplayBuffer::Load(std::istream& in, int64_t min_capacity) {
  uint32_t magic = 0;
  int64_t capacity = 0, pos = 0;
  int32_t od = 0, ad = 0, sd = 0;
  uint8_t full = 0;
  if (!Get(in, &magic) || (magic != kMagic && magic != kMagicV1) || !Get(in, &capacity) ||
      !Get(in, &od) || !Get(in, &ad) || (magic == kMagic && !Get(in, &sd)) || !Get(in, &pos) ||
      !Get(in, &full) || capacity <= 0 || od <= 0 || ad <= 0 || sd < 0 || pos < 0 ||
      pos > capacity)
    return MakeError("replay buffer data is malformed");
  // a buffer filled exactly to capacity has not wrapped: it may still grow
  if (full && pos == 0 && min_capacity > capacity) full = 0, pos = capacity;
  int64_t cap = full ? capacity : std::max(capacity, min_capacity);
  ReplayBuffer rb(cap, od, ad, sd);
  const size_t n = full ? capacity : pos;
  bool read = GetArray(in, rb.obs_.data(), n * od) && GetArray(in, rb.next_obs_.data(), n * od) &&
              GetArray(in, rb.act_.data(), n * ad) && GetArray(in, rb.rew_.data(), n) &&
              GetArray(in, rb.done_.data(), n) && GetArray(in, rb.state_.data(), n * sd);
  if (!read) return MakeError("replay buffer data is truncated");
  rb.full_ = full != 0;
  rb.pos_ = pos;
  if (!rb.full_ && rb.pos_ == rb.capacity_) rb.full_ = true, rb.pos_ = 0;
  return rb;
}

}  // namespace aro
