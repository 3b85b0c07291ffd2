// Robots are data: an MJCF file in assets/robots/ plus a small spec that
// says how Gymnasium v4 turns the simulation into an RL environment
// (observation, standard reward, health, reset noise). One registry
// function lists them, as MuJoCo MPC does with tasks.
#ifndef ARO_CORE_SIM_ROBOT_H_
#define ARO_CORE_SIM_ROBOT_H_

#include <mujoco/mujoco.h>

#include <functional>
#include <random>
#include <string>
#include <vector>

#include "assets/api/aro_api.h"
#include "core/common/result.h"

namespace aro {

using Rng = std::mt19937_64;

// reward over one transition, written against the same API as generated code
using RewardFunction = std::function<void(const StepView&, RewardTerms&)>;
// true when the episode must end (terminated, not truncated)
using TerminationFunction = std::function<bool(const StepView&)>;

struct RobotSpec {
  std::string name;          // registry name, e.g. "hopper"; file stem for generic robots
  std::string mjcf_path;     // absolute path of the MJCF file
  std::string summary;       // one line for `aro robots`
  std::string gym_id;        // e.g. "Hopper-v4"; empty for generic robots
  bool generic = false;      // loaded from a user's MJCF file
  int frame_skip = 1;
  int max_episode_steps = 1000;

  // observation: dimension, a label per index, and the function that fills it
  int obs_dim = 0;
  std::vector<std::string> obs_labels;
  std::function<void(const mjModel*, const mjData*, double* obs)> observe;

  // standard reward (null for generic robots) and its description
  RewardFunction standard_reward;
  std::string reward_text;

  // health: null means always healthy (never terminates)
  std::function<bool(const mjModel*, const mjData*)> is_healthy;
  std::string termination_text;

  // reset: adds noise to qpos0 and zero qvel (null: no noise)
  std::function<void(const mjModel*, mjData*, Rng&)> reset_noise;
  std::string reset_text;
};

// Names of the registered robots, in listing order.
std::vector<std::string> RobotNames();

// A registered robot by name, or a generic robot if `name_or_path` is an
// existing .xml file. Unknown names give an error listing the known ones.
Result<RobotSpec> FindRobot(const std::string& name_or_path);

// A generic robot for any MJCF file: observation qpos then qvel, actions from
// actuator_ctrlrange, no reward, no termination, no reset noise.
Result<RobotSpec> GenericRobot(const std::string& mjcf_path);

// Loads the spec's model; a broken file yields MuJoCo's own message.
Result<mjModel*> LoadModel(const std::string& mjcf_path);

}  // namespace aro

#endif  // ARO_CORE_SIM_ROBOT_H_
