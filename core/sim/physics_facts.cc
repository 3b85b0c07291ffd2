#include "core/sim/physics_facts.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <string>

#include "core/sim/robot.h"

namespace aro {
namespace {

constexpr int kRoot = 1;  // the first body under the world
constexpr double kPi = 3.14159265358979323846;

double Degrees(double radians) { return radians * 180.0 / kPi; }

bool NamedLikeAFoot(const char* name) {
  std::string lower(name == nullptr ? "" : name);
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return lower.find("foot") != std::string::npos;
}

// the angle of the root body's z axis from the world's up
double TiltDeg(const mjData* d) {
  return Degrees(std::acos(std::clamp(d->xmat[9 * kRoot + 8], -1.0, 1.0)));
}

// the heading of the root body's x axis on the ground plane
double Heading(const mjData* d) {
  return std::atan2(d->xmat[9 * kRoot + 3], d->xmat[9 * kRoot + 0]);
}

// whether body `b` touches a geom of the world body (the ground)
bool TouchesGround(const mjModel* m, const mjData* d, int b) {
  for (int i = 0; i < d->ncon; ++i) {
    const int b1 = m->geom_bodyid[d->contact[i].geom1], b2 = m->geom_bodyid[d->contact[i].geom2];
    if ((b1 == b && b2 == 0) || (b2 == b && b1 == 0)) return true;
  }
  return false;
}

// sums over every state of every episode, and per-episode totals
struct Tally {
  long long states = 0, upright = 0, upside_down = 0;
  double tilt_sum = 0, height_sum = 0;
  double height_min = std::numeric_limits<double>::infinity();
  double height_max = -std::numeric_limits<double>::infinity();
  std::vector<long long> foot_contacts;
  int fallen = 0;
  double fall_time_sum = 0, duration_sum = 0, heading_sum = 0;
  double displacement[3] = {0, 0, 0}, velocity[3] = {0, 0, 0};
};

void MeasureEpisode(const mjModel* m, mjData* d, const RecordedEpisode& ep,
                    const std::vector<int>& feet, Tally* t) {
  const double dt = ep.dt > 0 ? ep.dt : m->opt.timestep;
  const int hold = std::max(1, static_cast<int>(std::lround(PhysicsFacts::kFallHoldS / dt)));
  double start[3] = {0, 0, 0}, heading_change = 0, last_heading = 0;
  bool had_heading = false;
  int lying_run = 0;
  double fall_time = -1;
  for (size_t s = 0; s < ep.qpos.size(); ++s) {
    const std::vector<double>& q = ep.qpos[s];
    if (static_cast<int>(q.size()) != m->nq) continue;
    mju_copy(d->qpos, q.data(), m->nq);
    if (s < ep.qvel.size() && static_cast<int>(ep.qvel[s].size()) == m->nv)
      mju_copy(d->qvel, ep.qvel[s].data(), m->nv);
    mj_forward(m, d);
    const double tilt = TiltDeg(d);
    const double height = d->xpos[3 * kRoot + 2];
    ++t->states;
    t->upright += tilt <= PhysicsFacts::kUprightDeg;
    t->upside_down += tilt >= PhysicsFacts::kUpsideDownDeg;
    t->tilt_sum += tilt;
    t->height_sum += height;
    t->height_min = std::min(t->height_min, height);
    t->height_max = std::max(t->height_max, height);
    for (size_t f = 0; f < feet.size(); ++f) t->foot_contacts[f] += TouchesGround(m, d, feet[f]);
    const double* com = d->subtree_com + 3 * kRoot;
    if (s == 0) std::copy(com, com + 3, start);
    if (s + 1 == ep.qpos.size())
      for (int k = 0; k < 3; ++k) t->displacement[k] += com[k] - start[k];
    lying_run = tilt >= PhysicsFacts::kLyingDeg ? lying_run + 1 : 0;
    if (lying_run == hold && fall_time < 0) fall_time = (s + 1 - hold) * dt;
    // a lying body's x axis says nothing about where it heads
    if (tilt < PhysicsFacts::kLyingDeg - 30) {
      const double heading = Heading(d);
      if (had_heading) heading_change += std::remainder(heading - last_heading, 2 * kPi);
      last_heading = heading;
      had_heading = true;
    } else {
      had_heading = false;
    }
  }
  const double duration = ep.length() * dt;
  if (ep.terminated && fall_time < 0) fall_time = duration;
  if (fall_time >= 0) {
    ++t->fallen;
    t->fall_time_sum += fall_time;
  }
  t->duration_sum += duration;
  t->heading_sum += Degrees(heading_change);
}

}  // namespace

Result<PhysicsFacts> MeasurePhysicsFacts(const mjModel* m,
                                         const std::vector<RecordedEpisode>& episodes) {
  if (m == nullptr || m->nbody < 2) return MakeError("the model has no body under the world");
  if (episodes.empty()) return MakeError("no recorded episodes to measure");
  std::vector<int> feet;
  for (int b = 1; b < m->nbody; ++b)
    if (NamedLikeAFoot(mj_id2name(m, mjOBJ_BODY, b))) feet.push_back(b);
  DataPtr data(mj_makeData(m));
  if (!data) return MakeError("cannot allocate mjData");
  Tally t;
  t.foot_contacts.assign(feet.size(), 0);
  for (const RecordedEpisode& ep : episodes) {
    const std::array<double, 3> before{t.displacement[0], t.displacement[1], t.displacement[2]};
    MeasureEpisode(m, data.get(), ep, feet, &t);
    const double duration = ep.length() * (ep.dt > 0 ? ep.dt : m->opt.timestep);
    for (int k = 0; k < 3; ++k)
      t.velocity[k] += duration > 0 ? (t.displacement[k] - before[k]) / duration : 0;
  }
  if (t.states == 0) return MakeError("the recorded states do not fit the model (nq differs)");
  const double n = static_cast<double>(episodes.size()), states = static_cast<double>(t.states);
  PhysicsFacts f;
  f.episodes = static_cast<int>(episodes.size());
  const char* root = mj_id2name(m, mjOBJ_BODY, kRoot);
  f.root_body = root != nullptr ? root : "body 1";
  f.mean_duration_s = t.duration_sum / n;
  f.upright_fraction = t.upright / states;
  f.upside_down_fraction = t.upside_down / states;
  f.mean_tilt_deg = t.tilt_sum / states;
  f.fallen_episodes = t.fallen;
  f.mean_fall_time_s = t.fallen > 0 ? t.fall_time_sum / t.fallen : -1;
  for (int k = 0; k < 3; ++k) {
    f.displacement_m[k] = t.displacement[k] / n;
    f.mean_velocity[k] = t.velocity[k] / n;
  }
  f.root_height_mean = t.height_sum / states;
  f.root_height_min = t.height_min;
  f.root_height_max = t.height_max;
  f.heading_change_deg = t.heading_sum / n;
  for (size_t i = 0; i < feet.size(); ++i) {
    const char* name = mj_id2name(m, mjOBJ_BODY, feet[i]);
    f.foot_contact_fraction[name != nullptr ? name : "foot " + std::to_string(i)] =
        t.foot_contacts[i] / states;
  }
  return f;
}

}  // namespace aro
