#include "core/sim/describe.h"

#include <cmath>

#include <fmt/format.h>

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
  mjData* d = mj_makeData(m);
  mj_forward(m, d);
  for (int b = 1; b < m->nbody; ++b)
    add(fmt::format("- `{}` (parent `{}`), mass {:.4f}, pos ({:.3f}, {:.3f}, {:.3f})",
                    Name(m, mjOBJ_BODY, b, "body"), Name(m, mjOBJ_BODY, m->body_parentid[b], "body"),
                    m->body_mass[b], d->xpos[3 * b], d->xpos[3 * b + 1], d->xpos[3 * b + 2]));
  mj_deleteData(d);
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
  add("## Actuators (action index, joint, gear, control range)");
  for (int a = 0; a < m->nu; ++a) {
    int target = m->actuator_trnid[2 * a];
    std::string joint = m->actuator_trntype[a] == mjTRN_JOINT ? Name(m, mjOBJ_JOINT, target, "joint") : "?";
    std::string range = m->actuator_ctrllimited[a]
                            ? fmt::format("[{}, {}]", m->actuator_ctrlrange[2 * a], m->actuator_ctrlrange[2 * a + 1])
                            : "unlimited";
    add(fmt::format("- action[{}] `{}` drives joint `{}`, gear {}, control {}", a,
                    Name(m, mjOBJ_ACTUATOR, a, "actuator"), joint, m->actuator_gear[6 * a], range));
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
