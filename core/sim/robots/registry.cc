// The robot registry: one entry function per robot, each in its own file
// in this folder, listed here in `aro robots` order (as MuJoCo MPC lists
// its tasks). docs/architecture.md, "Adding a robot", has the recipe.
#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/sim/robot.h"

namespace aro {

RobotSpec HopperRobot();       // hopper.cc
RobotSpec HalfCheetahRobot();  // half_cheetah.cc
RobotSpec HumanoidRobot();     // humanoid.cc

std::vector<RobotSpec> RegisteredRobots() {
  return {HopperRobot(), HalfCheetahRobot(), HumanoidRobot()};
}

namespace {

// "hopper, half_cheetah, humanoid" for error messages
std::string KnownNames() {
  std::string out;
  for (const std::string& name : RobotNames()) out += (out.empty() ? "" : ", ") + name;
  return out;
}

}  // namespace

std::vector<std::string> RobotNames() {
  std::vector<std::string> names;
  for (const RobotSpec& s : RegisteredRobots()) names.push_back(s.name);
  return names;
}

Result<RobotSpec> FindRegisteredRobot(const std::string& name) {
  for (RobotSpec& s : RegisteredRobots())
    if (s.name == name) return std::move(s);
  return MakeError("'" + name + "' is not a registered robot (" + KnownNames() + ")");
}

Result<RobotSpec> FindRobot(const std::string& name_or_path) {
  if (name_or_path.empty())
    return MakeError("no robot given: use one of " + KnownNames() + " or an MJCF .xml path");
  // registry names in any case ("Hopper"); a path is taken as written
  std::string lower = name_or_path;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  for (RobotSpec& spec : RegisteredRobots()) {
    const auto& aliases = spec.aliases;
    if (spec.name != lower && std::find(aliases.begin(), aliases.end(), lower) == aliases.end())
      continue;
    // labels name the model's joints and bodies, so they need the model
    if (auto model = LoadModel(spec.mjcf_path)) {
      spec.label_observation(model->get(), &spec.obs_labels);
    }
    return std::move(spec);
  }
  std::filesystem::path p(name_or_path);
  if (p.extension() == ".xml" || std::filesystem::exists(p)) return GenericRobot(name_or_path);
  return MakeError("unknown robot '" + name_or_path + "': known robots are " + KnownNames() +
                   "; or give the path of an MJCF .xml file");
}

std::string RobotIdentity(const RobotSpec& spec) {
  return spec.generic ? spec.mjcf_path : spec.name;
}

std::string RobotFileHash(const RobotSpec& spec) {
  std::ifstream in(spec.mjcf_path, std::ios::binary);
  if (!in) return "";
  uint64_t h = 1469598103934665603ull;
  char buf[8192];
  while (in.read(buf, sizeof(buf)) || in.gcount() > 0) {
    for (std::streamsize i = 0; i < in.gcount(); ++i) {
      h ^= static_cast<unsigned char>(buf[i]);
      h *= 1099511628211ull;
    }
  }
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

}  // namespace aro
