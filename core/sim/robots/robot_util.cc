#include "core/sim/robots/robot_util.h"

#include <cmath>
#include <filesystem>

#include "core/common/paths.h"

namespace aro {
namespace {

std::string JointName(const mjModel* m, int j) {
  const char* n = mj_id2name(m, mjOBJ_JOINT, j);
  return n ? n : ("joint" + std::to_string(j));
}

}  // namespace

std::string RobotPath(const std::string& file) { return AssetPath("robots/" + file); }

std::string BodyName(const mjModel* m, int b) {
  const char* n = mj_id2name(m, mjOBJ_BODY, b);
  return n ? n : ("body" + std::to_string(b));
}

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

Result<ModelPtr> LoadModel(const std::string& mjcf_path) {
  if (!std::filesystem::exists(mjcf_path)) return MakeError("MJCF file not found: " + mjcf_path);
  char err[1000] = "";
  ModelPtr m(mj_loadXML(mjcf_path.c_str(), nullptr, err, sizeof(err)));
  if (!m) return MakeError("MuJoCo could not load " + mjcf_path + ": " + err);
  return m;
}

}  // namespace aro
