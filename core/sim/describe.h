// The programmatic environment description: what an LLM needs to write a
// reward for a robot, generated from the compiled model and the spec.
#ifndef ARO_CORE_SIM_DESCRIBE_H_
#define ARO_CORE_SIM_DESCRIBE_H_

#include <mujoco/mujoco.h>

#include <string>

#include "core/sim/robot.h"

namespace aro {

// Markdown: bodies, joints with ranges, actuators with gears and control
// ranges, the observation index by index, timing, termination, reward.
std::string DescribeEnvironment(const RobotSpec& spec, const mjModel* model);

}  // namespace aro

#endif  // ARO_CORE_SIM_DESCRIBE_H_
