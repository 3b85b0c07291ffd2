#include "core/codegen/episode_view.h"

#include <cstring>
#include <string>

#include "core/sim/robot.h"

namespace aro {
namespace {

// Every state and action must match the model: the buffers are sized from it.
Status CheckEpisode(const mjModel* m, const RecordedEpisode& ep) {
  const int T = ep.length();
  if (static_cast<int>(ep.qpos.size()) != T + 1 || static_cast<int>(ep.qvel.size()) != T + 1)
    return MakeError("episode: expected " + std::to_string(T + 1) + " states for " +
                     std::to_string(T) + " actions, got " + std::to_string(ep.qpos.size()) +
                     " qpos and " + std::to_string(ep.qvel.size()) + " qvel");
  for (int t = 0; t <= T; ++t) {
    if (static_cast<int>(ep.qpos[t].size()) != m->nq || static_cast<int>(ep.qvel[t].size()) != m->nv)
      return MakeError("episode: state " + std::to_string(t) + " does not match the model (nq " +
                       std::to_string(m->nq) + ", nv " + std::to_string(m->nv) + ")");
    if (t < T && static_cast<int>(ep.action[t].size()) != m->nu)
      return MakeError("episode: action " + std::to_string(t) + " has " +
                       std::to_string(ep.action[t].size()) + " values, the model has " +
                       std::to_string(m->nu) + " actuators");
  }
  return Status::Ok();
}

}  // namespace

Result<std::unique_ptr<EpisodeView>> EpisodeView::Create(const mjModel* m,
                                                         const RecordedEpisode& ep, double dt) {
  if (Status checked = CheckEpisode(m, ep); !checked.ok()) return MakeError(checked.error());
  const int T = ep.length();
  if (dt <= 0) dt = ep.dt;

  std::unique_ptr<EpisodeView> v(new EpisodeView());
  v->model_ = m;
  v->lookup_ = std::make_unique<NameLookup>(m);
  v->Allocate(m, static_cast<size_t>(T) + 1);
  v->Replay(m, ep, dt);
  CtrlLimits(m, &v->low_, &v->high_);
  StepData base = ModelStepData(m, dt, v->low_.data(), v->high_.data(), v->lookup_.get());
  base.bad_access = &v->bad_access_;
  v->PointSteps(m, base, T, dt);
  v->episode_ = Episode(v->steps_.data(), T);
  return v;
}

void EpisodeView::Allocate(const mjModel* m, size_t S) {
  const int nq = m->nq, nv = m->nv, nu = m->nu, nb = m->nbody;
  qpos_.resize(S * nq);
  qvel_.resize(S * nv);
  xpos_.resize(S * 3 * nb);
  xquat_.resize(S * 4 * nb);
  xipos_.resize(S * 3 * nb);
  cvel_.resize(S * 6 * nb);
  subtree_com_.resize(S * 3 * nb);
  action_.resize((S - 1) * nu);
  contact_begin_.resize(S + 1);
}

void EpisodeView::Replay(const mjModel* m, const RecordedEpisode& ep, double dt) {
  const int T = ep.length();
  const size_t S = static_cast<size_t>(T) + 1;
  const int nq = m->nq, nv = m->nv, nu = m->nu, nb = m->nbody;
  DataPtr d(mj_makeData(m));
  for (size_t s = 0; s < S; ++s) {
    std::memcpy(d->qpos, ep.qpos[s].data(), sizeof(double) * nq);
    std::memcpy(d->qvel, ep.qvel[s].data(), sizeof(double) * nv);
    if (nu > 0) {
      // ctrl affects actuator forces only; use the action that led here
      const double* a = s > 0 ? ep.action[s - 1].data() : nullptr;
      for (int i = 0; i < nu; ++i) d->ctrl[i] = a ? a[i] : 0;
    }
    d->time = static_cast<double>(s) * dt;
    mj_forward(m, d.get());
    mj_rnePostConstraint(m, d.get());
    std::memcpy(&qpos_[s * nq], d->qpos, sizeof(double) * nq);
    std::memcpy(&qvel_[s * nv], d->qvel, sizeof(double) * nv);
    std::memcpy(&xpos_[s * 3 * nb], d->xpos, sizeof(double) * 3 * nb);
    std::memcpy(&xquat_[s * 4 * nb], d->xquat, sizeof(double) * 4 * nb);
    std::memcpy(&xipos_[s * 3 * nb], d->xipos, sizeof(double) * 3 * nb);
    std::memcpy(&cvel_[s * 6 * nb], d->cvel, sizeof(double) * 6 * nb);
    std::memcpy(&subtree_com_[s * 3 * nb], d->subtree_com, sizeof(double) * 3 * nb);
    contact_begin_[s] = contacts_.size();
    for (int c = 0; c < d->ncon; ++c) {
      contacts_.push_back(d->contact[c].geom1);
      contacts_.push_back(d->contact[c].geom2);
    }
  }
  contact_begin_[S] = contacts_.size();
  for (int t = 0; t < T; ++t)
    if (nu > 0)
      std::memcpy(&action_[static_cast<size_t>(t) * nu], ep.action[t].data(), sizeof(double) * nu);
}

void EpisodeView::PointSteps(const mjModel* m, const StepData& base, int num_steps, double dt) {
  const int nq = m->nq, nv = m->nv, nu = m->nu, nb = m->nbody;
  steps_.assign(num_steps, base);
  for (int t = 0; t < num_steps; ++t) {
    StepData& sd = steps_[t];
    const size_t now = static_cast<size_t>(t) + 1, before = static_cast<size_t>(t);
    sd.step = t;
    sd.time = static_cast<double>(now) * dt;
    sd.qpos = &qpos_[now * nq];
    sd.qvel = &qvel_[now * nv];
    sd.qpos_prev = &qpos_[before * nq];
    sd.qvel_prev = &qvel_[before * nv];
    sd.action = nu > 0 ? &action_[static_cast<size_t>(t) * nu] : action_.data();
    sd.xpos = &xpos_[now * 3 * nb];
    sd.xquat = &xquat_[now * 4 * nb];
    sd.xipos = &xipos_[now * 3 * nb];
    sd.xipos_prev = &xipos_[before * 3 * nb];
    sd.cvel = &cvel_[now * 6 * nb];
    sd.subtree_com = &subtree_com_[now * 3 * nb];
    sd.ncontact = static_cast<int>((contact_begin_[now + 1] - contact_begin_[now]) / 2);
    sd.contact_geoms = contacts_.data() + contact_begin_[now];
  }
}

void EpisodeView::Watch(ReadOnlyGuard* guard) const {
  guard->WatchModel(model_);
  using Values = ReadOnlyGuard::Values;
  const std::pair<const char*, const std::vector<double>*> arrays[] = {
      {"the episode's qpos", &qpos_},
      {"the episode's qvel", &qvel_},
      {"the episode's xpos", &xpos_},
      {"the episode's xquat", &xquat_},
      {"the episode's xipos", &xipos_},
      {"the episode's cvel", &cvel_},
      {"the episode's subtree_com", &subtree_com_},
      {"the episode's action", &action_},
      {"the episode's ctrl_low", &low_},
      {"the episode's ctrl_high", &high_}};
  for (const auto& [name, values] : arrays)
    guard->WatchRegion(name, values->data(), sizeof(double) * values->size(), Values::kDoubles);
  guard->WatchRegion("the episode's contact list", contacts_.data(), sizeof(int) * contacts_.size(),
                     Values::kInts);
  guard->WatchRegion("the episode's step records (aro::StepData)", steps_.data(),
                     sizeof(StepData) * steps_.size(), Values::kBytes);
}

}  // namespace aro
