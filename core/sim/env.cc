#include "core/sim/env.h"

#include <array>
#include <cstring>
#include <utility>

namespace aro {

Result<std::unique_ptr<Env>> Env::Create(const std::string& robot) {
  auto spec = FindRobot(robot);
  if (!spec) return MakeError(spec.error());
  return Create(*spec);
}

Result<std::unique_ptr<Env>> Env::Create(const RobotSpec& spec) {
  auto model = LoadModel(spec.mjcf_path);
  if (!model) return MakeError(model.error());
  return std::unique_ptr<Env>(new Env(spec, *model));
}

Env::Env(RobotSpec spec, mjModel* model) : spec_(std::move(spec)), model_(model), view_(nullptr) {
  data_ = mj_makeData(model_);
  obs_.assign(spec_.obs_dim, 0);
  action_low_.resize(model_->nu);
  action_high_.resize(model_->nu);
  for (int i = 0; i < model_->nu; ++i) {
    bool limited = model_->actuator_ctrllimited[i];
    action_low_[i] = limited ? model_->actuator_ctrlrange[2 * i] : -1.0;
    action_high_[i] = limited ? model_->actuator_ctrlrange[2 * i + 1] : 1.0;
  }
  reward_ = spec_.standard_reward;
  builder_.Init(model_, dt());
  view_ = StepView(&builder_.data());
  rng_.seed(0);
  Reset();
}

Env::~Env() {
  if (data_) mj_deleteData(data_);
  if (model_) mj_deleteModel(model_);
}

void Env::Seed(uint64_t seed) { rng_.seed(seed); }

const double* Env::Reset() {
  mj_resetData(model_, data_);
  if (spec_.reset_noise) spec_.reset_noise(model_, data_, rng_);
  mj_forward(model_, data_);
  episode_step_ = 0;
  terms_.clear();
  // a view before any step: "before" equals "now"
  builder_.CaptureBefore(data_);
  builder_.Fill(data_, nullptr, -1);
  Observe();
  return obs_.data();
}

StepOutcome Env::Step(const double* action) {
  builder_.CaptureBefore(data_);
  // Gymnasium writes the action unclipped; MuJoCo clamps internally
  std::memcpy(data_->ctrl, action, sizeof(double) * model_->nu);
  for (int k = 0; k < spec_.frame_skip; ++k) mj_step(model_, data_);
  mj_rnePostConstraint(model_, data_);
  builder_.Fill(data_, action, episode_step_);

  StepOutcome out;
  terms_.clear();
  if (reward_) {
    reward_(view_, terms_);
    out.reward = terms_.total();
  }
  if (termination_) {
    out.terminated = termination_(view_);
  } else if (spec_.is_healthy) {
    out.terminated = !spec_.is_healthy(model_, data_);
  }
  ++episode_step_;
  out.truncated = episode_step_ >= spec_.max_episode_steps;
  Observe();
  return out;
}

void Env::SetState(const double* qpos, const double* qvel) {
  std::memcpy(data_->qpos, qpos, sizeof(double) * model_->nq);
  std::memcpy(data_->qvel, qvel, sizeof(double) * model_->nv);
  mj_forward(model_, data_);
  Observe();
}

int ReplayStateSize(const mjModel* m) { return 2 + m->nq + 2 * m->nv + m->na + 3 * m->nbody; }

int Env::replay_state_size() const { return ReplayStateSize(model_); }

namespace {

// the mjData arrays of a replay state after its time and episode step, in
// order (ReplayStateSize counts them)
std::array<std::pair<double*, int>, 5> ReplayArrays(const mjModel* m, mjData* d) {
  return {{{d->qpos, m->nq},
           {d->qvel, m->nv},
           {d->act, m->na},
           {d->qacc_warmstart, m->nv},
           {d->xipos, 3 * m->nbody}}};
}

}  // namespace

void Env::CaptureReplayState(double* state) const {
  state[0] = data_->time;
  state[1] = episode_step_;
  double* p = state + 2;
  for (auto [field, n] : ReplayArrays(model_, data_)) {
    if (n > 0) std::memcpy(p, field, sizeof(double) * n);
    p += n;
  }
}

StepOutcome Env::Replay(const double* state, const double* action) {
  data_->time = state[0];
  episode_step_ = static_cast<int>(state[1]);
  const double* p = state + 2;
  for (auto [field, n] : ReplayArrays(model_, data_)) {
    if (n > 0) std::memcpy(field, p, sizeof(double) * n);
    p += n;
  }
  return Step(action);
}

void Env::Observe() {
  if (spec_.observe) spec_.observe(model_, data_, obs_.data());
}

}  // namespace aro
