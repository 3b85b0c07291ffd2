#include "core/sim/step_data_builder.h"

#include <algorithm>
#include <cstring>
#include <limits>

#include <fmt/format.h>

namespace aro {

int NameLookup::Find(int kind, const char* name) {
  if (name == nullptr) return -1;
  // pointer hit first: literals in generated code have stable addresses
  for (const Entry& e : cache_)
    if (e.ptr == name && e.kind == kind) return e.id;
  int type = kind == 0 ? mjOBJ_BODY : (kind == 1 ? mjOBJ_JOINT : mjOBJ_GEOM);
  int id = mj_name2id(model_, type, name);
  if (id < 0) {
    bool seen = false;
    for (const auto& u : unknown_) seen = seen || u == name;
    if (!seen && unknown_.size() < 32) unknown_.push_back(name);
  }
  // cap the cache: a caller building names at run time must not grow it forever
  if (cache_.size() < 256) cache_.push_back(Entry{name, kind, id});
  return id;
}

int NameLookup::Trampoline(void* ctx, int kind, const char* name) {
  return static_cast<NameLookup*>(ctx)->Find(kind, name);
}

int FindFloorGeom(const mjModel* m) {
  int named = mj_name2id(m, mjOBJ_GEOM, "floor");
  if (named >= 0) return named;
  for (int g = 0; g < m->ngeom; ++g)
    if (m->geom_type[g] == mjGEOM_PLANE && m->geom_bodyid[g] == 0) return g;
  return -1;
}

void CtrlLimits(const mjModel* m, std::vector<double>* low, std::vector<double>* high) {
  low->resize(m->nu);
  high->resize(m->nu);
  for (int i = 0; i < m->nu; ++i) {
    bool limited = m->actuator_ctrllimited[i];
    (*low)[i] = limited ? m->actuator_ctrlrange[2 * i] : -std::numeric_limits<double>::infinity();
    (*high)[i] =
        limited ? m->actuator_ctrlrange[2 * i + 1] : std::numeric_limits<double>::infinity();
  }
}

StepData ModelStepData(const mjModel* m, double dt, const double* ctrl_low, const double* ctrl_high,
                       NameLookup* lookup) {
  double total = 0;
  for (int b = 0; b < m->nbody; ++b) total += m->body_mass[b];

  StepData sd{};
  sd.api_version = kApiVersion;
  sd.dt = dt;
  sd.nq = m->nq;
  sd.nv = m->nv;
  sd.nu = m->nu;
  sd.nbody = m->nbody;
  sd.njnt = m->njnt;
  sd.ngeom = m->ngeom;
  sd.ctrl_low = ctrl_low;
  sd.ctrl_high = ctrl_high;
  sd.body_mass = m->body_mass;
  sd.body_rootid = m->body_rootid;
  sd.jnt_qposadr = m->jnt_qposadr;
  sd.jnt_dofadr = m->jnt_dofadr;
  sd.geom_bodyid = m->geom_bodyid;
  sd.floor_geom = FindFloorGeom(m);
  sd.total_mass = total;
  sd.mj_model = m;
  sd.mj_data = nullptr;
  sd.lookup_ctx = lookup;
  sd.lookup = &NameLookup::Trampoline;
  return sd;
}

const BadAccess* FirstBadAccess(const BadAccess* record) {
  return record != nullptr && record->what != nullptr ? record : nullptr;
}

std::string DescribeBadAccess(const BadAccess& b, const std::string& file,
                              const std::string& robot) {
  const std::string what = b.what ? b.what : "?", limit = b.limit ? b.limit : "?";
  const bool model_size = limit == "nq" || limit == "nv" || limit == "nu";
  std::string s = fmt::format("{} reads {}({})", file, what, b.index);
  if (b.step >= 0) s += fmt::format(" at step {}", b.step);
  s += model_size ? fmt::format(" but the {} has {} = {}", robot, limit, b.size)
                  : fmt::format(" but {} is {}", limit, b.size);
  s += b.size > 0 ? fmt::format(" (valid 0..{})", b.size - 1) : " (no valid index)";
  // what the read gave instead, and how to stay in range
  if (what == "ep.step")
    return s + ", so it gave the nearest step; loop i < ep.length() and use ep.last() for the "
               "final step";
  if (!model_size) return s + fmt::format(", so it gave -1; loop i < s.{}", limit);
  return s + fmt::format(", so it gave NaN; bound loops by s.{}() and read joints by name "
                         "(s.joint(\"name\").pos())",
                         limit);
}

void StepDataBuilder::Init(const mjModel* m, double dt) {
  model_ = m;
  dt_ = dt;
  lookup_ = std::make_unique<NameLookup>(m);
  bad_access_ = std::make_unique<BadAccess>();
  qpos_prev_.assign(m->nq, 0);
  qvel_prev_.assign(m->nv, 0);
  xipos_prev_.assign(3 * m->nbody, 0);
  action_.assign(m->nu, 0);
  CtrlLimits(m, &low_, &high_);
  sd_ = ModelStepData(m, dt, low_.data(), high_.data(), lookup_.get());
  sd_.qpos_prev = qpos_prev_.data();
  sd_.qvel_prev = qvel_prev_.data();
  sd_.xipos_prev = xipos_prev_.data();
  sd_.action = action_.data();
  sd_.bad_access = bad_access_.get();
}

void StepDataBuilder::CaptureBefore(const mjData* d) {
  std::memcpy(qpos_prev_.data(), d->qpos, sizeof(double) * model_->nq);
  std::memcpy(qvel_prev_.data(), d->qvel, sizeof(double) * model_->nv);
  std::memcpy(xipos_prev_.data(), d->xipos, sizeof(double) * 3 * model_->nbody);
}

void StepDataBuilder::SetBefore(const double* qpos, const double* qvel, const double* xipos) {
  std::copy(qpos, qpos + model_->nq, qpos_prev_.begin());
  std::copy(qvel, qvel + model_->nv, qvel_prev_.begin());
  std::copy(xipos, xipos + 3 * model_->nbody, xipos_prev_.begin());
}

void StepDataBuilder::Fill(const mjData* d, const double* action, int step) {
  if (action != nullptr && model_->nu > 0)
    std::memcpy(action_.data(), action, sizeof(double) * model_->nu);
  contacts_.resize(2 * static_cast<size_t>(d->ncon));
  for (int i = 0; i < d->ncon; ++i) {
    contacts_[2 * i] = d->contact[i].geom1;
    contacts_[2 * i + 1] = d->contact[i].geom2;
  }
  sd_.step = step;
  sd_.time = d->time;
  sd_.ncontact = d->ncon;
  sd_.contact_geoms = contacts_.data();
  sd_.qpos = d->qpos;
  sd_.qvel = d->qvel;
  sd_.xpos = d->xpos;
  sd_.xquat = d->xquat;
  sd_.xipos = d->xipos;
  sd_.cvel = d->cvel;
  sd_.subtree_com = d->subtree_com;
  sd_.mj_data = d;
}

}  // namespace aro
