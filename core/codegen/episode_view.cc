#include "core/codegen/episode_view.h"

#include <cstring>
#include <limits>
#include <string>

namespace aro {

Result<std::unique_ptr<EpisodeView>> EpisodeView::Create(const mjModel* m,
                                                         const RecordedEpisode& ep, double dt) {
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
  if (dt <= 0) dt = ep.dt;

  std::unique_ptr<EpisodeView> v(new EpisodeView());
  v->lookup_ = std::make_unique<NameLookup>(m);
  const size_t S = static_cast<size_t>(T) + 1;
  const int nq = m->nq, nv = m->nv, nu = m->nu, nb = m->nbody;
  v->qpos_.resize(S * nq);
  v->qvel_.resize(S * nv);
  v->xpos_.resize(S * 3 * nb);
  v->xquat_.resize(S * 4 * nb);
  v->xipos_.resize(S * 3 * nb);
  v->cvel_.resize(S * 6 * nb);
  v->subtree_com_.resize(S * 3 * nb);
  v->action_.resize(static_cast<size_t>(T) * nu);
  v->contact_begin_.resize(S + 1);

  // replay every state through the kinematics
  mjData* d = mj_makeData(m);
  for (size_t s = 0; s < S; ++s) {
    std::memcpy(d->qpos, ep.qpos[s].data(), sizeof(double) * nq);
    std::memcpy(d->qvel, ep.qvel[s].data(), sizeof(double) * nv);
    if (nu > 0) {
      // ctrl affects actuator forces only; use the action that led here
      const double* a = s > 0 ? ep.action[s - 1].data() : nullptr;
      for (int i = 0; i < nu; ++i) d->ctrl[i] = a ? a[i] : 0;
    }
    d->time = static_cast<double>(s) * dt;
    mj_forward(m, d);
    mj_rnePostConstraint(m, d);
    std::memcpy(&v->qpos_[s * nq], d->qpos, sizeof(double) * nq);
    std::memcpy(&v->qvel_[s * nv], d->qvel, sizeof(double) * nv);
    std::memcpy(&v->xpos_[s * 3 * nb], d->xpos, sizeof(double) * 3 * nb);
    std::memcpy(&v->xquat_[s * 4 * nb], d->xquat, sizeof(double) * 4 * nb);
    std::memcpy(&v->xipos_[s * 3 * nb], d->xipos, sizeof(double) * 3 * nb);
    std::memcpy(&v->cvel_[s * 6 * nb], d->cvel, sizeof(double) * 6 * nb);
    std::memcpy(&v->subtree_com_[s * 3 * nb], d->subtree_com, sizeof(double) * 3 * nb);
    v->contact_begin_[s] = v->contacts_.size();
    for (int c = 0; c < d->ncon; ++c) {
      v->contacts_.push_back(d->contact[c].geom1);
      v->contacts_.push_back(d->contact[c].geom2);
    }
  }
  v->contact_begin_[S] = v->contacts_.size();
  mj_deleteData(d);
  for (int t = 0; t < T; ++t)
    if (nu > 0) std::memcpy(&v->action_[static_cast<size_t>(t) * nu], ep.action[t].data(), sizeof(double) * nu);

  v->low_.resize(nu);
  v->high_.resize(nu);
  for (int i = 0; i < nu; ++i) {
    bool limited = m->actuator_ctrllimited[i];
    v->low_[i] = limited ? m->actuator_ctrlrange[2 * i] : -std::numeric_limits<double>::infinity();
    v->high_[i] = limited ? m->actuator_ctrlrange[2 * i + 1] : std::numeric_limits<double>::infinity();
  }
  double total = 0;
  for (int b = 0; b < nb; ++b) total += m->body_mass[b];

  StepData base{};
  base.api_version = kApiVersion;
  base.dt = dt;
  base.nq = nq;
  base.nv = nv;
  base.nu = nu;
  base.nbody = nb;
  base.njnt = m->njnt;
  base.ngeom = m->ngeom;
  base.ctrl_low = v->low_.data();
  base.ctrl_high = v->high_.data();
  base.body_mass = m->body_mass;
  base.body_rootid = m->body_rootid;
  base.jnt_qposadr = m->jnt_qposadr;
  base.jnt_dofadr = m->jnt_dofadr;
  base.geom_bodyid = m->geom_bodyid;
  base.floor_geom = FindFloorGeom(m);
  base.total_mass = total;
  base.mj_model = m;
  base.mj_data = nullptr;
  base.lookup_ctx = v->lookup_.get();
  base.lookup = &NameLookup::Trampoline;

  v->steps_.assign(T, base);
  for (int t = 0; t < T; ++t) {
    StepData& sd = v->steps_[t];
    const size_t now = static_cast<size_t>(t) + 1, before = static_cast<size_t>(t);
    sd.step = t;
    sd.time = static_cast<double>(now) * dt;
    sd.qpos = &v->qpos_[now * nq];
    sd.qvel = &v->qvel_[now * nv];
    sd.qpos_prev = &v->qpos_[before * nq];
    sd.qvel_prev = &v->qvel_[before * nv];
    sd.action = nu > 0 ? &v->action_[static_cast<size_t>(t) * nu] : v->action_.data();
    sd.xpos = &v->xpos_[now * 3 * nb];
    sd.xquat = &v->xquat_[now * 4 * nb];
    sd.xipos = &v->xipos_[now * 3 * nb];
    sd.xipos_prev = &v->xipos_[before * 3 * nb];
    sd.cvel = &v->cvel_[now * 6 * nb];
    sd.subtree_com = &v->subtree_com_[now * 3 * nb];
    sd.ncontact = static_cast<int>((v->contact_begin_[now + 1] - v->contact_begin_[now]) / 2);
    sd.contact_geoms = v->contacts_.data() + v->contact_begin_[now];
  }
  v->episode_ = Episode(v->steps_.data(), T);
  return v;
}

}  // namespace aro
