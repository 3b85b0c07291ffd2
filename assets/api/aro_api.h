// aro_api.h: the API that reward and evaluation code is written against.
//
// This header is self-contained (it includes nothing) so that generated code
// compiles in a fraction of a second. Generated code may include <cmath>,
// <algorithm>, <array>, <numeric>, <limits>, <cstdint>, <cstddef>, <utility>,
// <cfloat> and <climits>; nothing else.
//
// REWARD. Define exactly this function:
//
//   #include "aro_api.h"
//   #include <cmath>
//   extern "C" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {
//     r.add("forward", (s.body("torso").com().x - s.body("torso").com_before().x) / s.dt());
//     r.add("healthy", 1.0);
//     r.add("ctrl", -1e-3 * s.action_squared_norm());
//   }
//
//   The reward is the sum of the named terms; every term is recorded so that
//   per-term statistics can be compared across iterations. Use short,
//   distinct, literal names (at most 16 terms, names up to 31 characters).
//
//   Optionally also define a termination rule that replaces the robot's
//   default one (return true to end the episode now):
//
//   extern "C" bool aro_terminate(const aro::StepView& s) {
//     return s.qpos(1) < 0.7;
//   }
//
// EVALUATION. Define exactly this function; it sees one recorded episode of
// the trained policy, with the same StepView at every step:
//
//   extern "C" void aro_evaluate(const aro::Episode& ep, aro::Metrics& m) {
//     double x0 = ep.step(0).root_pos().x, x1 = ep.last().root_pos().x;
//     m.set("distance", x1 - x0);
//     m.set("task_score", aro::clamp01((x1 - x0) / 5.0));
//   }
//
//   One metric must be "task_score", in [0, 1], 1 meaning the task is fully
//   achieved; it ranks candidates. "success" (1: this episode does the task,
//   0: not) is optional: the same function scores every periodic evaluation
//   during training, and when every episode succeeds in two evaluations in a
//   row training stops early. The host aggregates each metric over all
//   episodes (mean, std, min, max).
//
// CONVENTIONS. Units are SI; z is up; x is the robot's forward direction.
// Quaternions are (w, x, y, z). Velocities are in the world frame.
// Every accessor is cheap: names are resolved once per call site and cached.
// A name that does not exist yields an invalid handle whose values are NaN,
// which the host reports as an error naming the bad name. An index out of
// range (s.qpos(57) when nq is 6, ep.step(ep.length())) reads NaN (-1 for
// contact geoms; ep.step clamps to the nearest step), and the host reports
// the first such read as an error naming the accessor and the valid range.
// Everything a view shows is read-only: a write to it (through const_cast,
// raw() or the mj_model / mj_data pointers) is undone by the host and fails
// the candidate, because the episodes and metrics must come from physics.

#ifndef ARO_API_H_
#define ARO_API_H_

namespace aro {

inline constexpr int kApiVersion = 1;

// ---------------------------------------------------------------------------
// small math
struct Vec3 {
  double x = 0, y = 0, z = 0;
  Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  Vec3 operator*(double k) const { return {x * k, y * k, z * k}; }
  Vec3 operator/(double k) const { return {x / k, y / k, z / k}; }
  double dot(const Vec3& o) const { return x * o.x + y * o.y + z * o.z; }
  Vec3 cross(const Vec3& o) const {
    return {y * o.z - z * o.y, z * o.x - x * o.z, x * o.y - y * o.x};
  }
  double squared_norm() const { return x * x + y * y + z * z; }
  double norm() const { return __builtin_sqrt(squared_norm()); }
};

struct Quat {
  double w = 1, x = 0, y = 0, z = 0;
  // rotate a vector from the body frame to the world frame
  Vec3 rotate(const Vec3& v) const {
    Vec3 u{x, y, z};
    Vec3 t = u.cross(v) * 2.0;
    return v + t * w + u.cross(t);
  }
  // world-frame direction of the body's local z axis (1 when upright)
  Vec3 up() const { return rotate(Vec3{0, 0, 1}); }
  Vec3 forward() const { return rotate(Vec3{1, 0, 0}); }
};

inline double clamp01(double v) { return v < 0 ? 0 : (v > 1 ? 1 : v); }
inline double clamp(double v, double lo, double hi) {
  return v < lo ? lo : (v > hi ? hi : v);
}
// 1 at value == target, falling smoothly to about 0.1 at |value-target| == margin
inline double tolerance(double value, double target, double margin) {
  double d = (value - target) / (margin > 0 ? margin : 1e-9);
  return __builtin_exp(-2.302585 * d * d);
}

// ---------------------------------------------------------------------------
// The first out-of-range index read through a view. The host owns it
// (StepData::bad_access) and reports it; generated code never needs it.
struct BadAccess {
  const char* what = nullptr;   // the accessor, e.g. "qpos"; null: none yet
  const char* limit = nullptr;  // what bounds the index, e.g. "nq"
  int index = 0;
  int size = 0;                 // valid indices are 0 .. size - 1
  int step = -1;                // the view's step; -1 for ep.step
};

// ---------------------------------------------------------------------------
// The raw data behind a view. Filled by the host, plain pointers only, so
// the same layout serves live simulation and recorded episodes.
struct StepData {
  int api_version;
  int step;          // env step index within the episode, 0 for the first
  double time;       // simulation time after the step (s)
  double dt;         // env step duration = timestep * frame_skip (s)
  int nq, nv, nu, nbody, njnt, ngeom, ncontact;
  const double* qpos;       // nq, after the step
  const double* qvel;       // nv, after the step
  const double* qpos_prev;  // nq, before the step
  const double* qvel_prev;  // nv, before the step
  const double* action;     // nu, as applied (in actuator control range)
  const double* ctrl_low;   // nu
  const double* ctrl_high;  // nu
  const double* xpos;       // nbody x 3, body frame origins
  const double* xquat;      // nbody x 4, body orientations (w, x, y, z)
  const double* xipos;      // nbody x 3, body centres of mass
  const double* xipos_prev; // nbody x 3, body centres of mass before the step
  const double* cvel;       // nbody x 6, MuJoCo com-based velocity (rot; lin)
  const double* subtree_com;// nbody x 3
  const double* body_mass;  // nbody
  const int* body_rootid;   // nbody
  const int* jnt_qposadr;   // njnt
  const int* jnt_dofadr;    // njnt
  const int* geom_bodyid;   // ngeom
  const int* contact_geoms; // ncontact x 2, geom ids of each active contact
  int floor_geom;           // geom id of the ground plane, -1 if none
  double total_mass;
  const void* mj_model;     // const mjModel*, for anything not covered here
  const void* mj_data;      // const mjData* (live steps only; may be null)
  // name lookup with a per-call-site cache; kind: 0 body, 1 joint, 2 geom
  void* lookup_ctx;
  int (*lookup)(void* ctx, int kind, const char* name);
  BadAccess* bad_access;    // first out-of-range index is recorded here (may be null)
};

namespace detail {
// one unsigned compare covers both i < 0 and i >= n
inline bool InRange(int i, int n) { return static_cast<unsigned>(i) < static_cast<unsigned>(n); }
// out of line and cold, so an in-range read stays one compare and a load
__attribute__((noinline, cold)) inline void RecordBadAccess(BadAccess* b, const char* what,
                                                            const char* limit, int i, int n,
                                                            int step) {
  if (b != nullptr && b->what == nullptr) *b = BadAccess{what, limit, i, n, step};
}
inline double Element(const StepData* d, const double* a, int i, int n, const char* what,
                      const char* limit) {
  if (InRange(i, n)) return a[i];
  RecordBadAccess(d->bad_access, what, limit, i, n, d->step);
  return __builtin_nan("");
}
}  // namespace detail

class StepView;

// A body by name.
class Body {
 public:
  Body(const StepData* d, int id) : d_(d), id_(id) {}
  bool valid() const { return id_ >= 0; }
  int id() const { return id_; }
  Vec3 pos() const { return v3(d_->xpos); }          // frame origin
  Vec3 com() const { return v3(d_->xipos); }         // centre of mass
  Vec3 com_before() const { return v3(d_->xipos_prev); }
  Quat quat() const {
    if (id_ < 0) return Quat{nan(), nan(), nan(), nan()};
    const double* q = d_->xquat + 4 * id_;
    return Quat{q[0], q[1], q[2], q[3]};
  }
  // world-frame angular velocity (rad/s)
  Vec3 angvel() const {
    if (id_ < 0) return Vec3{nan(), nan(), nan()};
    const double* c = d_->cvel + 6 * id_;
    return Vec3{c[0], c[1], c[2]};
  }
  // world-frame linear velocity of the body's centre of mass (m/s)
  Vec3 linvel() const {
    if (id_ < 0) return Vec3{nan(), nan(), nan()};
    const double* c = d_->cvel + 6 * id_;
    Vec3 w{c[0], c[1], c[2]}, v{c[3], c[4], c[5]};
    const double* r = d_->subtree_com + 3 * d_->body_rootid[id_];
    Vec3 arm = com() - Vec3{r[0], r[1], r[2]};
    return v + w.cross(arm);
  }
  double mass() const { return id_ < 0 ? nan() : d_->body_mass[id_]; }
  // true if any geom of this body touches the floor
  bool touches_floor() const {
    if (id_ < 0 || d_->floor_geom < 0) return false;
    for (int i = 0; i < d_->ncontact; ++i) {
      int g1 = d_->contact_geoms[2 * i], g2 = d_->contact_geoms[2 * i + 1];
      if ((g1 == d_->floor_geom && d_->geom_bodyid[g2] == id_) ||
          (g2 == d_->floor_geom && d_->geom_bodyid[g1] == id_))
        return true;
    }
    return false;
  }

 private:
  static double nan() { return __builtin_nan(""); }
  Vec3 v3(const double* a) const {
    if (id_ < 0) return Vec3{nan(), nan(), nan()};
    return Vec3{a[3 * id_], a[3 * id_ + 1], a[3 * id_ + 2]};
  }
  const StepData* d_;
  int id_;
};

// A joint by name. Hinge and slide joints have one position and velocity;
// free joints seven and six (use qpos()/qvel() of the view for those).
class Joint {
 public:
  Joint(const StepData* d, int id) : d_(d), id_(id) {}
  bool valid() const { return id_ >= 0; }
  double pos() const {
    return id_ < 0 ? __builtin_nan("") : d_->qpos[d_->jnt_qposadr[id_]];
  }
  double vel() const {
    return id_ < 0 ? __builtin_nan("") : d_->qvel[d_->jnt_dofadr[id_]];
  }
  double pos_before() const {
    return id_ < 0 ? __builtin_nan("") : d_->qpos_prev[d_->jnt_qposadr[id_]];
  }

 private:
  const StepData* d_;
  int id_;
};

// One transition: the state after an env step, with the state before it.
class StepView {
 public:
  explicit StepView(const StepData* d) : d_(d) {}
  int step() const { return d_->step; }
  double time() const { return d_->time; }
  double dt() const { return d_->dt; }
  int nq() const { return d_->nq; }
  int nv() const { return d_->nv; }
  int nu() const { return d_->nu; }
  // indexed reads: NaN out of range (0 .. nq-1, nv-1, nu-1)
  double qpos(int i) const { return detail::Element(d_, d_->qpos, i, d_->nq, "qpos", "nq"); }
  double qvel(int i) const { return detail::Element(d_, d_->qvel, i, d_->nv, "qvel", "nv"); }
  double qpos_before(int i) const {
    return detail::Element(d_, d_->qpos_prev, i, d_->nq, "qpos_before", "nq");
  }
  double qvel_before(int i) const {
    return detail::Element(d_, d_->qvel_prev, i, d_->nv, "qvel_before", "nv");
  }
  double action(int i) const { return detail::Element(d_, d_->action, i, d_->nu, "action", "nu"); }
  double action_low(int i) const {
    return detail::Element(d_, d_->ctrl_low, i, d_->nu, "action_low", "nu");
  }
  double action_high(int i) const {
    return detail::Element(d_, d_->ctrl_high, i, d_->nu, "action_high", "nu");
  }
  double action_squared_norm() const {
    double s = 0;
    for (int i = 0; i < d_->nu; ++i) s += d_->action[i] * d_->action[i];
    return s;
  }
  Body body(const char* name) const {
    return Body(d_, d_->lookup(d_->lookup_ctx, 0, name));
  }
  Joint joint(const char* name) const {
    return Joint(d_, d_->lookup(d_->lookup_ctx, 1, name));
  }
  // the root body (the first child of the world), e.g. the torso
  Body root() const { return Body(d_, d_->nbody > 1 ? 1 : -1); }
  Vec3 root_pos() const { return root().pos(); }
  // whole-robot centre of mass, after and before the step, and its velocity
  Vec3 com() const { return mass_center(d_->xipos); }
  Vec3 com_before() const { return mass_center(d_->xipos_prev); }
  Vec3 com_velocity() const { return (com() - com_before()) / d_->dt; }
  double total_mass() const { return d_->total_mass; }
  int contact_count() const { return d_->ncontact; }
  // geom id of contact i's two geoms (-1 out of range, 0 .. contact_count()-1);
  // compare with geom_id("...")
  int contact_geom1(int i) const { return contact_geom(i, 0, "contact_geom1"); }
  int contact_geom2(int i) const { return contact_geom(i, 1, "contact_geom2"); }
  int geom_id(const char* name) const {
    return d_->lookup(d_->lookup_ctx, 2, name);
  }
  int floor_contacts() const {
    int n = 0;
    for (int i = 0; i < d_->ncontact; ++i)
      if (d_->contact_geoms[2 * i] == d_->floor_geom ||
          d_->contact_geoms[2 * i + 1] == d_->floor_geom)
        ++n;
    return n;
  }
  const StepData& raw() const { return *d_; }

 private:
  int contact_geom(int i, int side, const char* what) const {
    if (detail::InRange(i, d_->ncontact)) return d_->contact_geoms[2 * i + side];
    detail::RecordBadAccess(d_->bad_access, what, "contact_count()", i, d_->ncontact, d_->step);
    return -1;
  }
  Vec3 mass_center(const double* x) const {
    Vec3 c;
    for (int b = 1; b < d_->nbody; ++b) {
      double m = d_->body_mass[b];
      c = c + Vec3{x[3 * b], x[3 * b + 1], x[3 * b + 2]} * m;
    }
    return c / (d_->total_mass > 0 ? d_->total_mass : 1.0);
  }
  const StepData* d_;
};

// Reward terms: fixed capacity, no allocation.
class RewardTerms {
 public:
  static constexpr int kMaxTerms = 16;
  static constexpr int kMaxName = 32;
  void add(const char* name, double value) {
    for (int i = 0; i < count_; ++i)
      if (same(names_[i], name)) {
        values_[i] += value;
        return;
      }
    if (count_ == kMaxTerms) {
      overflow_ = true;
      return;
    }
    names_[count_] = name;
    values_[count_++] = value;
  }
  double total() const {
    double t = 0;
    for (int i = 0; i < count_; ++i) t += values_[i];
    return t;
  }
  int count() const { return count_; }
  // "" and NaN out of range (0 .. count()-1)
  const char* name(int i) const { return detail::InRange(i, count_) ? names_[i] : ""; }
  double value(int i) const { return detail::InRange(i, count_) ? values_[i] : __builtin_nan(""); }
  bool overflow() const { return overflow_; }
  void clear() {
    count_ = 0;
    overflow_ = false;
  }

 private:
  static bool same(const char* a, const char* b) {
    if (a == b) return true;
    while (*a && *a == *b) ++a, ++b;
    return *a == *b;
  }
  const char* names_[kMaxTerms] = {};
  double values_[kMaxTerms] = {};
  int count_ = 0;
  bool overflow_ = false;
};

// One recorded episode (never empty): step(i) is the transition into state
// i+1, for i in 0 .. length()-1; the host reports an index out of that range
// and step(i) then gives the nearest step.
class Episode {
 public:
  Episode(const StepData* steps, int length) : steps_(steps), length_(length) {}
  int length() const { return length_; }
  StepView step(int i) const {
    if (!detail::InRange(i, length_)) {
      int near = i < 0 ? 0 : length_ - 1;
      if (near >= 0)
        detail::RecordBadAccess(steps_[near].bad_access, "ep.step", "ep.length()", i, length_, -1);
      i = near;
    }
    return StepView(&steps_[i]);
  }
  StepView last() const { return step(length_ - 1); }
  double duration() const { return length_ > 0 ? steps_[length_ - 1].time - steps_[0].time + steps_[0].dt : 0; }

 private:
  const StepData* steps_;
  int length_;
};

// Named metrics for one episode; "task_score" in [0, 1] is required.
class Metrics {
 public:
  static constexpr int kMaxMetrics = 32;
  void set(const char* name, double value) {
    for (int i = 0; i < count_; ++i)
      if (same(names_[i], name)) {
        values_[i] = value;
        return;
      }
    if (count_ == kMaxMetrics) return;
    names_[count_] = name;
    values_[count_++] = value;
  }
  int count() const { return count_; }
  // "" and NaN out of range (0 .. count()-1)
  const char* name(int i) const { return detail::InRange(i, count_) ? names_[i] : ""; }
  double value(int i) const { return detail::InRange(i, count_) ? values_[i] : __builtin_nan(""); }
  void clear() { count_ = 0; }

 private:
  static bool same(const char* a, const char* b) {
    while (*a && *a == *b) ++a, ++b;
    return *a == *b;
  }
  const char* names_[kMaxMetrics] = {};
  double values_[kMaxMetrics] = {};
  int count_ = 0;
};

}  // namespace aro

#endif  // ARO_API_H_
