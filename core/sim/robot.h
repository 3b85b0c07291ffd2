// Robots are data: an MJCF file in assets/robots/ plus a small spec that
// says how Gymnasium v4 turns the simulation into an RL environment
// (observation, standard reward, health, reset noise), what the environment
// description and the offline rules provider say about it, and its
// benchmark budget. Each robot is one file in core/sim/robots/, listed by
// one registry function, as MuJoCo MPC does with tasks.
#ifndef ARO_CORE_SIM_ROBOT_H_
#define ARO_CORE_SIM_ROBOT_H_

#include <mujoco/mujoco.h>

#include <cstdint>
#include <functional>
#include <memory>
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

// What the offline rules provider (core/llm/rules_provider.h) composes its
// reward and evaluation code from. Expressions are C++ on the StepView `s`
// of generated code; targets say when a skill counts as learned.
struct RulesDefaults {
  std::string x, x_before;  // forward position after / before the step
  std::string healthy;      // the default health rule; empty: never terminates
  std::string upright;      // about 1 when upright
  // for robots without a health rule: what evaluation counts as not fallen
  // (empty: the robot cannot fall)
  std::string not_fallen;
  // its moving gaits can turn it over and no termination ends a flipped
  // episode: the rules reward of a moving task adds an upright term (and
  // its evaluation does not score falls; the physics facts judge posture)
  bool may_move_flipped = false;
  double ctrl_weight = 0;
  double healthy_weight = 0;  // alive bonus per step (with a health rule)
  double forward_weight = 0;  // per m/s of velocity
  double stand_height = 0;    // root com height when standing (0: unknown)
  // m/s for "move forward", "move backward", "as fast as possible"; m of
  // root rise for "jump"
  double forward_target = 0, backward_target = 0, fast_target = 0;
  double jump_target = 0;
  // m/s: the fastest speed target a sentence may ask for; faster ones are
  // refused as beyond what the robot can do
  double max_speed = 0;
  // m of root rise above stand_height that counts as a hop (0: the robot
  // cannot hop, and "hop in place" / "hop forward" are refused)
  double hop_height = 0;
  // hopping is how the robot moves (the one-legged hopper): "hop forward" is
  // its ordinary forward motion, with no separate hopping term
  bool moves_by_hopping = false;
};

struct RobotSpec {
  std::string name;          // registry name, e.g. "hopper"; file stem for generic robots
  // other names FindRobot accepts, e.g. "halfcheetah"
  std::vector<std::string> aliases;
  std::string mjcf_path;     // absolute path of the MJCF file
  std::string summary;       // one line for `aro robots`
  std::string gym_id;        // e.g. "Hopper-v4"; empty for generic robots
  bool generic = false;      // loaded from a user's MJCF file
  int frame_skip = 1;
  int max_episode_steps = 1000;

  // observation: dimension, a label per index, and the function that fills it
  int obs_dim = 0;
  std::vector<std::string> obs_labels;  // from the model, by FindRobot and GenericRobot
  std::function<void(const mjModel*, const mjData*, double* obs)> observe;
  std::function<void(const mjModel*, std::vector<std::string>* labels)> label_observation;

  // standard reward (null for generic robots) and its description
  RewardFunction standard_reward;
  std::string reward_text;

  // health: null means always healthy (never terminates)
  std::function<bool(const mjModel*, const mjData*)> is_healthy;
  std::string termination_text;

  // reset: adds noise to qpos0 and zero qvel (null: no noise)
  std::function<void(const mjModel*, mjData*, Rng&)> reset_noise;
  std::string reset_text;

  RulesDefaults rules;

  // `aro bench basic`: SAC steps per reward candidate (0: not benchmarked)
  int64_t bench_steps = 0;
};

// The registered robots in listing order, built on each call (cheap: no
// model is loaded, obs_labels are empty). Any thread.
std::vector<RobotSpec> RegisteredRobots();

// Names of the registered robots, in listing order.
std::vector<std::string> RobotNames();

// A registered robot by its registry name (not an alias), without loading
// its model (obs_labels empty).
Result<RobotSpec> FindRegisteredRobot(const std::string& name);

// A registered robot by name or alias, or a generic robot if `name_or_path`
// is an existing .xml file. Unknown names give an error listing the known
// ones.
Result<RobotSpec> FindRobot(const std::string& name_or_path);

// How a robot travels between processes: its registry name, or the
// absolute path of a generic robot's MJCF file (what FindRobot takes back
// in any working directory).
std::string RobotIdentity(const RobotSpec& spec);

// A checksum of the robot's MJCF file (FNV-1a 64, hex), so a worker can tell
// that the file changed since the run recorded it; "" if unreadable.
std::string RobotFileHash(const RobotSpec& spec);

// A generic robot for any MJCF file: observation qpos then qvel, actions from
// actuator_ctrlrange, no reward, no termination, no reset noise.
Result<RobotSpec> GenericRobot(const std::string& mjcf_path);

// What the rules provider uses for robots that are not registered.
RulesDefaults GenericRulesDefaults();

// Owners of MuJoCo's models and data: what they hold is freed however the
// scope is left (an early error return included).
struct ModelDeleter {
  void operator()(mjModel* model) const { mj_deleteModel(model); }
};
struct DataDeleter {
  void operator()(mjData* data) const { mj_deleteData(data); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

// Loads the spec's model; a broken file yields MuJoCo's own message.
Result<ModelPtr> LoadModel(const std::string& mjcf_path);

}  // namespace aro

#endif  // ARO_CORE_SIM_ROBOT_H_
