// Helpers shared by the robot entries in this folder: observation labels
// read from the compiled model, reset noise, asset paths. Not part of the
// public robot API (core/sim/robot.h).
#ifndef ARO_CORE_SIM_ROBOTS_ROBOT_UTIL_H_
#define ARO_CORE_SIM_ROBOTS_ROBOT_UTIL_H_

#include <mujoco/mujoco.h>

#include <string>
#include <vector>

#include "core/sim/robot.h"

namespace aro {

// absolute path of assets/robots/<file>
std::string RobotPath(const std::string& file);

std::string BodyName(const mjModel* m, int b);
// joint coordinate behind qpos address `adr` (dof address when `dof`), e.g.
// "root qw" or "thigh_joint"
std::string CoordinateName(const mjModel* m, int adr, bool dof);

// "qpos[i] <coordinate> position" for i in [from, nq)
void AddQposLabels(const mjModel* m, int from, std::vector<std::string>* out);
// "qvel[i] <coordinate> velocity<suffix>" for every dof
void AddQvelLabels(const mjModel* m, const std::string& suffix, std::vector<std::string>* out);

// true when every |x[i]| < limit (false for NaN)
bool AllFiniteWithin(const double* x, int n, double limit);

// x[i] = base[i] + U(-scale, scale); base may be null (zeros)
void UniformNoise(double* x, const double* base, int n, double scale, Rng& rng);

}  // namespace aro

#endif  // ARO_CORE_SIM_ROBOTS_ROBOT_UTIL_H_
