#include "core/sim/describe.h"

#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <fmt/format.h>

#include "core/sim/step_data_builder.h"

namespace aro {
namespace {

const char* JointType(int t) {
  switch (t) {
    case mjJNT_FREE: return "free";
    case mjJNT_BALL: return "ball";
    case mjJNT_SLIDE: return "slide";
    default: return "hinge";
  }
}

std::string Name(const mjModel* m, int type, int id, const char* fallback) {
  const char* n = mj_id2name(m, type, id);
  return n ? n : fmt::format("{}{}", fallback, id);
}

// The MJCF actuator element an actuator's dynamics, gain and bias types
// correspond to (motor, position, velocity, muscle), else "general".
std::string ActuatorType(const mjModel* m, int a) {
  const int dyn = m->actuator_dyntype[a], gain = m->actuator_gaintype[a],
            bias = m->actuator_biastype[a];
  if (dyn == mjDYN_MUSCLE && gain == mjGAIN_MUSCLE && bias == mjBIAS_MUSCLE) return "muscle";
  if (dyn != mjDYN_NONE || gain != mjGAIN_FIXED) return "general";
  if (bias == mjBIAS_NONE) return "motor";
  // position: bias = -kp * length; velocity: bias = -kv * velocity
  const mjtNum* g = m->actuator_gainprm + mjNGAIN * a;
  const mjtNum* b = m->actuator_biasprm + mjNBIAS * a;
  if (bias == mjBIAS_AFFINE && b[0] == 0 && b[2] == 0 && b[1] == -g[0])
    return fmt::format("position servo, kp {:g}: the action is a target position", g[0]);
  if (bias == mjBIAS_AFFINE && b[0] == 0 && b[1] == 0 && b[2] == -g[0])
    return fmt::format("velocity servo, kv {:g}: the action is a target velocity", g[0]);
  return "general";
}

// What an actuator pushes on (mjModel actuator_trntype and actuator_trnid).
std::string Transmission(const mjModel* m, int a) {
  const int* id = m->actuator_trnid + 2 * a;
  switch (m->actuator_trntype[a]) {
    case mjTRN_JOINT: return fmt::format("joint `{}`", Name(m, mjOBJ_JOINT, id[0], "joint"));
    case mjTRN_JOINTINPARENT:
      return fmt::format("joint `{}` (in the parent frame)", Name(m, mjOBJ_JOINT, id[0], "joint"));
    case mjTRN_SLIDERCRANK:
      return fmt::format("a slider-crank (crank site `{}`, slider site `{}`)",
                         Name(m, mjOBJ_SITE, id[0], "site"), Name(m, mjOBJ_SITE, id[1], "site"));
    case mjTRN_TENDON: return fmt::format("tendon `{}`", Name(m, mjOBJ_TENDON, id[0], "tendon"));
    case mjTRN_SITE: return fmt::format("site `{}`", Name(m, mjOBJ_SITE, id[0], "site"));
    case mjTRN_BODY:
      return fmt::format("body `{}` (adhesion)", Name(m, mjOBJ_BODY, id[0], "body"));
    default: return "an unknown transmission";
  }
}

// Whole-robot centre of mass and the world-aligned box around every non-floor
// geom at the initial state (geom extents rotated by their orientation).
struct InitialGeometry {
  Eigen::Vector3d com = Eigen::Vector3d::Zero();
  Eigen::Vector3d low = Eigen::Vector3d::Constant(1e30), high = Eigen::Vector3d::Constant(-1e30);
};

InitialGeometry MeasureInitialGeometry(const mjModel* m, const mjData* d, int floor_geom) {
  InitialGeometry g;
  double mass = 0;
  for (int b = 1; b < m->nbody; ++b) {
    g.com += m->body_mass[b] * Eigen::Map<const Eigen::Vector3d>(d->xipos + 3 * b);
    mass += m->body_mass[b];
  }
  if (mass > 0) g.com /= mass;
  for (int i = 0; i < m->ngeom; ++i) {
    if (i == floor_geom || m->geom_bodyid[i] == 0) continue;
    Eigen::Map<const Eigen::Vector3d> center(d->geom_xpos + 3 * i);
    Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> rot(d->geom_xmat + 9 * i);
    // half extents in the geom frame: capsules and cylinders along z,
    // spheres round; the box of a rotated box is |R| * half-extents
    const mjtNum* size = m->geom_size + 3 * i;
    Eigen::Vector3d half;
    switch (m->geom_type[i]) {
      case mjGEOM_SPHERE: half = Eigen::Vector3d::Constant(size[0]); break;
      case mjGEOM_CAPSULE: half = Eigen::Vector3d(size[0], size[0], size[1] + size[0]); break;
      case mjGEOM_CYLINDER: half = Eigen::Vector3d(size[0], size[0], size[1]); break;
      case mjGEOM_BOX:
      case mjGEOM_ELLIPSOID: half = Eigen::Vector3d(size[0], size[1], size[2]); break;
      default: half = Eigen::Vector3d::Constant(m->geom_rbound[i]); break;
    }
    Eigen::Vector3d world_half = rot.cwiseAbs() * half;
    g.low = g.low.cwiseMin(center - world_half);
    g.high = g.high.cwiseMax(center + world_half);
  }
  return g;
}

}  // namespace

std::string DescribeEnvironment(const RobotSpec& s, const mjModel* m) {
  std::string out;
  auto add = [&out](const std::string& line) { out += line + "\n"; };
  add(fmt::format("# Environment: {}", s.name));
  if (!s.gym_id.empty()) add(fmt::format("Equivalent to Gymnasium {} (MuJoCo {}).", s.gym_id, mj_versionString()));
  add("");
  add("## Timing");
  add(fmt::format("- timestep {} s, frame skip {}, so one env step dt = {} s ({:.4g} Hz)",
                  m->opt.timestep, s.frame_skip, m->opt.timestep * s.frame_skip,
                  1.0 / (m->opt.timestep * s.frame_skip)));
  add(fmt::format("- episode: at most {} env steps", s.max_episode_steps));
  add(fmt::format("- sizes: nq {}, nv {}, nu {}, nbody {}, total mass {:.4f} kg", m->nq, m->nv, m->nu,
                  m->nbody, [&] { double t = 0; for (int b = 0; b < m->nbody; ++b) t += m->body_mass[b]; return t; }()));
  add("");
  add("## Bodies (name, parent, mass kg, initial position of the frame origin)");
  DataPtr d(mj_makeData(m));
  mj_forward(m, d.get());
  for (int b = 1; b < m->nbody; ++b)
    add(fmt::format("- `{}` (parent `{}`), mass {:.4f}, pos ({:.3f}, {:.3f}, {:.3f})",
                    Name(m, mjOBJ_BODY, b, "body"), Name(m, mjOBJ_BODY, m->body_parentid[b], "body"),
                    m->body_mass[b], d->xpos[3 * b], d->xpos[3 * b + 1], d->xpos[3 * b + 2]));
  InitialGeometry geo = MeasureInitialGeometry(m, d.get(), FindFloorGeom(m));
  add("");
  add(fmt::format("Initial whole-body centre of mass: ({:.3f}, {:.3f}, {:.3f}); the robot spans "
                  "x [{:.3f}, {:.3f}], y [{:.3f}, {:.3f}], z [{:.3f}, {:.3f}] (z up, x forward).",
                  geo.com.x(), geo.com.y(), geo.com.z(), geo.low.x(), geo.high.x(), geo.low.y(),
                  geo.high.y(), geo.low.z(), geo.high.z()));
  add("");
  add("## Joints (qpos/qvel address, type, axis, range)");
  for (int j = 0; j < m->njnt; ++j) {
    std::string range = "unlimited";
    if (m->jnt_limited[j]) {
      double lo = m->jnt_range[2 * j], hi = m->jnt_range[2 * j + 1];
      range = m->jnt_type[j] == mjJNT_HINGE
                  ? fmt::format("[{:.4f}, {:.4f}] rad ([{:.1f}, {:.1f}] deg)", lo, hi, lo * 180 / M_PI, hi * 180 / M_PI)
                  : fmt::format("[{:.4f}, {:.4f}]", lo, hi);
    }
    const double* ax = m->jnt_axis + 3 * j;
    add(fmt::format("- `{}` on body `{}`: qpos[{}], qvel[{}], {}, axis ({:.3g}, {:.3g}, {:.3g}), {}",
                    Name(m, mjOBJ_JOINT, j, "joint"), Name(m, mjOBJ_BODY, m->jnt_bodyid[j], "body"),
                    m->jnt_qposadr[j], m->jnt_dofadr[j], JointType(m->jnt_type[j]), ax[0], ax[1], ax[2], range));
  }
  add("");
  add("## Actuators (action index, type, transmission, gear, control range)");
  for (int a = 0; a < m->nu; ++a) {
    std::string range = m->actuator_ctrllimited[a]
                            ? fmt::format("[{}, {}]", m->actuator_ctrlrange[2 * a], m->actuator_ctrlrange[2 * a + 1])
                            : "unlimited";
    // site and joint-in-parent gears are 6-D (force, torque); show them whole
    const mjtNum* g = m->actuator_gear + 6 * a;
    std::string gear = g[1] == 0 && g[2] == 0 && g[3] == 0 && g[4] == 0 && g[5] == 0
                           ? fmt::format("{}", g[0])
                           : fmt::format("({}, {}, {}, {}, {}, {})", g[0], g[1], g[2], g[3], g[4], g[5]);
    add(fmt::format("- action[{}] `{}` ({}) drives {}, gear {}, control {}", a,
                    Name(m, mjOBJ_ACTUATOR, a, "actuator"), ActuatorType(m, a), Transmission(m, a),
                    gear, range));
  }
  add("");
  add(fmt::format("## Observation ({} values, float64)", s.obs_dim));
  if (static_cast<int>(s.obs_labels.size()) == s.obs_dim) {
    for (int i = 0; i < s.obs_dim; ++i) add(fmt::format("- obs[{}]: {}", i, s.obs_labels[i]));
  } else {
    add("- (labels unavailable)");
  }
  add("");
  add("## Termination");
  add("- " + s.termination_text);
  add("");
  add("## Reset");
  add("- " + s.reset_text);
  add("");
  add("## Standard reward");
  add("- " + s.reward_text);
  return out;
}

}  // namespace aro
