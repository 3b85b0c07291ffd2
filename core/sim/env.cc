#include "core/sim/env.h"

#include <algorithm>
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
  // the Env owns it from here (its destructor frees it)
  return std::unique_ptr<Env>(new Env(spec, model->release()));
}

Env::Env(RobotSpec spec, mjModel* model) : spec_(std::move(spec)), model_(model), view_(nullptr) {
  data_ = mj_makeData(model_);
  obs_.assign(spec_.obs_dim, 0);
  replay_state_.assign(ReplayStateSize(model_), 0);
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
  BeginStep(action);
  return FinishStep(action);
}

void Env::BeginStep(const double* action) {
  builder_.CaptureBefore(data_);
  // Gymnasium writes the action unclipped; MuJoCo clamps internally
  std::memcpy(data_->ctrl, action, sizeof(double) * model_->nu);
  for (int k = 0; k + 1 < spec_.frame_skip; ++k) mj_step(model_, data_);
  CaptureReplayState();
}

StepOutcome Env::FinishStep(const double* action) {
  mj_step(model_, data_);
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

int ReplayStateSize(const mjModel* m) {
  return 2 + m->nq + m->nv + 3 * m->nbody + m->nq + 2 * m->nv + m->na;
}

int LegacyReplayStateSize(const mjModel* m) { return 2 + m->nq + 2 * m->nv + m->na + 3 * m->nbody; }

int Env::replay_state_size() const { return ReplayStateSize(model_); }

namespace {

using Fields = std::array<std::pair<double*, int>, 4>;

// The physics state at the start of a step's last substep. A replay state
// is time, episode step, the "before" qpos, qvel and xipos the reward reads,
// then these (ReplayStateSize counts them all); the legacy layout had these
// first, then xipos, all at the step's start.
Fields LastSubstepArrays(const mjModel* m, mjData* d) {
  return {{{d->qpos, m->nq}, {d->qvel, m->nv}, {d->act, m->na}, {d->qacc_warmstart, m->nv}}};
}

void SaveFields(const Fields& fields, double** p) {
  for (auto [field, n] : fields) {
    if (n > 0) std::memcpy(*p, field, sizeof(double) * n);
    *p += n;
  }
}

void LoadFields(const Fields& fields, const double** p) {
  for (auto [field, n] : fields) {
    if (n > 0) std::memcpy(field, *p, sizeof(double) * n);
    *p += n;
  }
}

}  // namespace

void Env::CaptureReplayState() {
  double* p = replay_state_.data();
  *p++ = data_->time;
  *p++ = episode_step_;
  for (const std::vector<double>* before :
       {&builder_.qpos_before(), &builder_.qvel_before(), &builder_.xipos_before()}) {
    p = std::copy(before->begin(), before->end(), p);
  }
  SaveFields(LastSubstepArrays(model_, data_), &p);
}

StepOutcome Env::Replay(const double* state, const double* action) {
  replay_state_.assign(state, state + ReplayStateSize(model_));
  const double* p = state;
  data_->time = *p++;
  episode_step_ = static_cast<int>(*p++);
  const double* qpos = p;
  const double* qvel = qpos + model_->nq;
  const double* xipos = qvel + model_->nv;
  builder_.SetBefore(qpos, qvel, xipos);
  const double* last = xipos + 3 * model_->nbody;
  LoadFields(LastSubstepArrays(model_, data_), &last);
  std::memcpy(data_->ctrl, action, sizeof(double) * model_->nu);
  return FinishStep(action);
}

void Env::UpgradeLegacyReplayState(const double* legacy, const double* action, double* state) {
  // the legacy layout: time, episode step, qpos, qvel, act, qacc_warmstart,
  // xipos, all at the start of the step
  const double* p = legacy;
  data_->time = *p++;
  episode_step_ = static_cast<int>(*p++);
  LoadFields(LastSubstepArrays(model_, data_), &p);
  std::memcpy(data_->xipos, p, sizeof(double) * 3 * model_->nbody);
  BeginStep(action);
  std::copy(replay_state_.begin(), replay_state_.end(), state);
}

void Env::Observe() {
  if (spec_.observe) spec_.observe(model_, data_, obs_.data());
}

}  // namespace aro
