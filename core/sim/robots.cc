// The robot registry: Gymnasium v4 Hopper, HalfCheetah and Humanoid, plus
// generic robots from any MJCF file. Numbers follow
// shared/specs/gymnasium-mujoco-and-sac.md, section A.
//
//   robot         obs  act  dt      reward terms                 terminates
//   hopper        11   3    0.008   forward, healthy, ctrl        unhealthy
//   half_cheetah  17   6    0.05    forward, ctrl                 never
//   humanoid      376  17   0.015   forward, healthy, ctrl        unhealthy
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include "core/common/paths.h"
#include "core/sim/robot.h"

namespace aro {
namespace {

std::string JointName(const mjModel* m, int j) {
  const char* n = mj_id2name(m, mjOBJ_JOINT, j);
  return n ? n : ("joint" + std::to_string(j));
}

std::string BodyName(const mjModel* m, int b) {
  const char* n = mj_id2name(m, mjOBJ_BODY, b);
  return n ? n : ("body" + std::to_string(b));
}

// joint that owns qpos address `adr` (or dof address when `dof` is true)
std::string CoordinateName(const mjModel* m, int adr, bool dof) {
  for (int j = m->njnt - 1; j >= 0; --j) {
    int start = dof ? m->jnt_dofadr[j] : m->jnt_qposadr[j];
    if (adr >= start) {
      int offset = adr - start;
      std::string name = JointName(m, j);
      if (m->jnt_type[j] == mjJNT_FREE) {
        static const char* kPos[] = {"x", "y", "z", "qw", "qx", "qy", "qz"};
        static const char* kVel[] = {"vx", "vy", "vz", "wx (local)", "wy (local)", "wz (local)"};
        return name + " " + (dof ? kVel[offset] : kPos[offset]);
      }
      if (m->jnt_type[j] == mjJNT_BALL) return name + "[" + std::to_string(offset) + "]";
      return name;
    }
  }
  return "?";
}

void AddQposLabels(const mjModel* m, int from, std::vector<std::string>* out) {
  for (int i = from; i < m->nq; ++i)
    out->push_back("qpos[" + std::to_string(i) + "] " + CoordinateName(m, i, false) + " position");
}

void AddQvelLabels(const mjModel* m, const std::string& suffix, std::vector<std::string>* out) {
  for (int i = 0; i < m->nv; ++i)
    out->push_back("qvel[" + std::to_string(i) + "] " + CoordinateName(m, i, true) + " velocity" +
                   suffix);
}

bool AllFiniteWithin(const double* x, int n, double limit) {
  for (int i = 0; i < n; ++i)
    if (!(std::fabs(x[i]) < limit)) return false;
  return true;
}

void UniformNoise(double* x, const double* base, int n, double scale, Rng& rng) {
  std::uniform_real_distribution<double> u(-scale, scale);
  for (int i = 0; i < n; ++i) x[i] = (base ? base[i] : 0.0) + u(rng);
}

std::string RobotPath(const std::string& file) { return AssetPath("robots/" + file); }

RobotSpec Hopper() {
  RobotSpec s;
  s.name = "hopper";
  s.gym_id = "Hopper-v4";
  s.summary = "Gymnasium Hopper-v4: one-legged planar hopper, 3 actuators";
  s.mjcf_path = RobotPath("hopper.xml");
  s.frame_skip = 4;
  s.obs_dim = 11;
  s.observe = [](const mjModel*, const mjData* d, double* obs) {
    for (int i = 0; i < 5; ++i) obs[i] = d->qpos[1 + i];
    for (int i = 0; i < 6; ++i) obs[5 + i] = std::clamp(d->qvel[i], -10.0, 10.0);
  };
  s.standard_reward = [](const StepView& v, RewardTerms& r) {
    r.add("forward", 1.0 * (v.qpos(0) - v.qpos_before(0)) / v.dt());
    // v4 quirk: paid whenever terminate_when_unhealthy is true, so always
    r.add("healthy", 1.0);
    r.add("ctrl", -1e-3 * v.action_squared_norm());
  };
  s.reward_text =
      "forward = 1.0 * (x_after - x_before) / dt with x = qpos[0]; healthy = 1.0 on every step "
      "(Gymnasium v4 pays it on the terminating step too); ctrl = -0.001 * sum(action^2). "
      "reward = forward + healthy + ctrl.";
  s.is_healthy = [](const mjModel* m, const mjData* d) {
    double z = d->qpos[1], angle = d->qpos[2];
    if (!AllFiniteWithin(d->qpos + 2, m->nq - 2, 100.0)) return false;
    if (!AllFiniteWithin(d->qvel, m->nv, 100.0)) return false;
    return z > 0.7 && angle > -0.2 && angle < 0.2;
  };
  s.termination_text =
      "terminates when unhealthy: healthy requires 0.7 < torso height qpos[1], "
      "-0.2 < torso angle qpos[2] < 0.2, and |qpos[2:]|, |qvel| all below 100 (unclipped); "
      "truncated after 1000 steps";
  s.reset_noise = [](const mjModel* m, mjData* d, Rng& rng) {
    UniformNoise(d->qpos, m->qpos0, m->nq, 5e-3, rng);
    UniformNoise(d->qvel, nullptr, m->nv, 5e-3, rng);
  };
  s.reset_text = "qpos = qpos0 + U(-0.005, 0.005), qvel = U(-0.005, 0.005), per entry";
  return s;
}

RobotSpec HalfCheetah() {
  RobotSpec s;
  s.name = "half_cheetah";
  s.gym_id = "HalfCheetah-v4";
  s.summary = "Gymnasium HalfCheetah-v4: planar two-legged runner, 6 actuators";
  s.mjcf_path = RobotPath("half_cheetah.xml");
  s.frame_skip = 5;
  s.obs_dim = 17;
  s.observe = [](const mjModel*, const mjData* d, double* obs) {
    for (int i = 0; i < 8; ++i) obs[i] = d->qpos[1 + i];
    for (int i = 0; i < 9; ++i) obs[8 + i] = d->qvel[i];
  };
  s.standard_reward = [](const StepView& v, RewardTerms& r) {
    r.add("forward", 1.0 * (v.qpos(0) - v.qpos_before(0)) / v.dt());
    r.add("ctrl", -0.1 * v.action_squared_norm());
  };
  s.reward_text =
      "forward = 1.0 * (x_after - x_before) / dt with x = qpos[0]; ctrl = -0.1 * sum(action^2). "
      "reward = forward + ctrl. No healthy term.";
  s.termination_text = "never terminates; truncated after 1000 steps";
  s.reset_noise = [](const mjModel* m, mjData* d, Rng& rng) {
    UniformNoise(d->qpos, m->qpos0, m->nq, 0.1, rng);
    std::normal_distribution<double> n(0.0, 1.0);
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = 0.1 * n(rng);
  };
  s.reset_text = "qpos = qpos0 + U(-0.1, 0.1), qvel = 0.1 * N(0, 1), per entry";
  return s;
}

RobotSpec Humanoid() {
  RobotSpec s;
  s.name = "humanoid";
  s.gym_id = "Humanoid-v4";
  s.summary = "Gymnasium Humanoid-v4: 3D humanoid, 17 actuators";
  s.mjcf_path = RobotPath("humanoid.xml");
  s.frame_skip = 5;
  s.obs_dim = 376;
  s.observe = [](const mjModel* m, const mjData* d, double* obs) {
    int k = 0;
    for (int i = 2; i < m->nq; ++i) obs[k++] = d->qpos[i];
    for (int i = 0; i < m->nv; ++i) obs[k++] = d->qvel[i];
    for (int i = 0; i < 10 * m->nbody; ++i) obs[k++] = d->cinert[i];
    for (int i = 0; i < 6 * m->nbody; ++i) obs[k++] = d->cvel[i];
    for (int i = 0; i < m->nv; ++i) obs[k++] = d->qfrc_actuator[i];
    for (int i = 0; i < 6 * m->nbody; ++i) obs[k++] = d->cfrc_ext[i];
  };
  s.standard_reward = [](const StepView& v, RewardTerms& r) {
    r.add("forward", 1.25 * (v.com().x - v.com_before().x) / v.dt());
    r.add("healthy", 5.0);
    r.add("ctrl", -0.1 * v.action_squared_norm());
  };
  s.reward_text =
      "forward = 1.25 * (com_x_after - com_x_before) / dt with the mass-weighted centre of mass "
      "of all bodies (xipos); healthy = 5.0 on every step (v4 pays it on the terminating step "
      "too); ctrl = -0.1 * sum(ctrl^2). reward = forward + healthy + ctrl. No contact cost in v4.";
  s.is_healthy = [](const mjModel*, const mjData* d) {
    return d->qpos[2] > 1.0 && d->qpos[2] < 2.0;
  };
  s.termination_text =
      "terminates when unhealthy: healthy requires 1.0 < torso height qpos[2] < 2.0; "
      "truncated after 1000 steps";
  s.reset_noise = [](const mjModel* m, mjData* d, Rng& rng) {
    UniformNoise(d->qpos, m->qpos0, m->nq, 1e-2, rng);
    UniformNoise(d->qvel, nullptr, m->nv, 1e-2, rng);
  };
  s.reset_text =
      "qpos = qpos0 + U(-0.01, 0.01) (quaternion included, renormalized by mj_forward), "
      "qvel = U(-0.01, 0.01), per entry";
  return s;
}

void FillLabels(RobotSpec* s) {
  auto model = LoadModel(s->mjcf_path);
  if (!model) return;
  const mjModel* m = *model;
  std::vector<std::string>& l = s->obs_labels;
  if (s->name == "hopper") {
    AddQposLabels(m, 1, &l);
    AddQvelLabels(m, " (clipped to [-10, 10])", &l);
  } else if (s->name == "half_cheetah") {
    AddQposLabels(m, 1, &l);
    AddQvelLabels(m, "", &l);
  } else if (s->name == "humanoid") {
    AddQposLabels(m, 2, &l);
    AddQvelLabels(m, "", &l);
    static const char* kInert[] = {"Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz", "m*dx", "m*dy", "m*dz", "m"};
    static const char* kVel6[] = {"wx", "wy", "wz", "vx", "vy", "vz"};
    static const char* kFrc6[] = {"tx", "ty", "tz", "fx", "fy", "fz"};
    for (int b = 0; b < m->nbody; ++b)
      for (int i = 0; i < 10; ++i) l.push_back("cinert " + BodyName(m, b) + " " + kInert[i]);
    for (int b = 0; b < m->nbody; ++b)
      for (int i = 0; i < 6; ++i) l.push_back("cvel " + BodyName(m, b) + " " + kVel6[i]);
    for (int i = 0; i < m->nv; ++i)
      l.push_back("qfrc_actuator[" + std::to_string(i) + "] " + CoordinateName(m, i, true));
    for (int b = 0; b < m->nbody; ++b)
      for (int i = 0; i < 6; ++i) l.push_back("cfrc_ext " + BodyName(m, b) + " " + kFrc6[i]);
  } else {
    AddQposLabels(m, 0, &l);
    AddQvelLabels(m, "", &l);
  }
  mj_deleteModel(*model);
}

}  // namespace

std::vector<std::string> RobotNames() { return {"hopper", "half_cheetah", "humanoid"}; }

Result<mjModel*> LoadModel(const std::string& mjcf_path) {
  if (!std::filesystem::exists(mjcf_path)) return MakeError("MJCF file not found: " + mjcf_path);
  char err[1000] = "";
  mjModel* m = mj_loadXML(mjcf_path.c_str(), nullptr, err, sizeof(err));
  if (!m) return MakeError("MuJoCo could not load " + mjcf_path + ": " + err);
  return m;
}

Result<RobotSpec> GenericRobot(const std::string& mjcf_path) {
  std::string path = std::filesystem::absolute(mjcf_path).string();
  auto model = LoadModel(path);
  if (!model) return MakeError(model.error());
  const mjModel* m = *model;
  RobotSpec s;
  s.name = std::filesystem::path(path).stem().string();
  s.generic = true;
  s.mjcf_path = path;
  s.summary = "generic robot from " + path;
  s.frame_skip = 1;
  s.obs_dim = m->nq + m->nv;
  s.observe = [nq = m->nq, nv = m->nv](const mjModel*, const mjData* d, double* obs) {
    for (int i = 0; i < nq; ++i) obs[i] = d->qpos[i];
    for (int i = 0; i < nv; ++i) obs[nq + i] = d->qvel[i];
  };
  s.reward_text = "none: a generic robot has no default reward";
  s.termination_text = "never terminates; truncated after 1000 steps";
  s.reset_text = "no noise: qpos = qpos0, qvel = 0";
  AddQposLabels(m, 0, &s.obs_labels);
  AddQvelLabels(m, "", &s.obs_labels);
  mj_deleteModel(*model);
  return s;
}

Result<RobotSpec> FindRobot(const std::string& name_or_path) {
  if (name_or_path.empty()) return MakeError("no robot given: use one of hopper, half_cheetah, humanoid or an MJCF .xml path");
  RobotSpec spec;
  if (name_or_path == "hopper") spec = Hopper();
  else if (name_or_path == "half_cheetah" || name_or_path == "halfcheetah") spec = HalfCheetah();
  else if (name_or_path == "humanoid") spec = Humanoid();
  else {
    std::filesystem::path p(name_or_path);
    if (p.extension() == ".xml" || std::filesystem::exists(p)) return GenericRobot(name_or_path);
    return MakeError("unknown robot '" + name_or_path +
                     "': known robots are hopper, half_cheetah, humanoid; or give the path of an "
                     "MJCF .xml file");
  }
  FillLabels(&spec);
  return spec;
}

}  // namespace aro
