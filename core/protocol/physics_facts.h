// Physics facts: what the product itself measures from a candidate's
// recorded evaluation episodes (core/sim/physics_facts.h), beside the
// metrics of the generated evaluation function. No generated code writes
// them, so a blind spot shared by the reward, the evaluation function and
// the judge (a robot running on its back) still shows here. metrics.json
// keeps them under "physics_facts"; the PE prompt gets them in a section of
// their own; the rules judge checks every verdict against them.
#ifndef ARO_CORE_PROTOCOL_PHYSICS_FACTS_H_
#define ARO_CORE_PROTOCOL_PHYSICS_FACTS_H_

#include <array>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

namespace aro {

struct PhysicsFacts {
  int episodes = 0;
  double mean_duration_s = 0;
  std::string root_body;  // the body whose posture and motion these are
  // posture: the angle between the root body's z axis and the world's up
  double upright_fraction = 0;      // of the time within kUprightDeg of vertical
  double upside_down_fraction = 0;  // of the time at least kUpsideDownDeg from it
  double mean_tilt_deg = 0;
  // a fall: the episode terminated early (unhealthy), or the root body lay
  // past kLyingDeg for kFallHoldS in a row
  int fallen_episodes = 0;
  double mean_fall_time_s = -1;  // over the fallen episodes; -1 none fell
  // motion of the root subtree's centre of mass, mean over episodes
  std::array<double, 3> displacement_m{0, 0, 0};  // end minus start, x y z
  std::array<double, 3> mean_velocity{0, 0, 0};   // displacement / duration, m/s
  double root_height_mean = 0, root_height_min = 0, root_height_max = 0;
  // change of the root body's heading (yaw) over the episode, counted only
  // while it is not lying (a flipped body has no heading), mean over episodes
  double heading_change_deg = 0;
  // each body named like a foot: the fraction of time it touches the ground
  std::map<std::string, double> foot_contact_fraction;

  static constexpr double kUprightDeg = 30;
  static constexpr double kUpsideDownDeg = 120;
  static constexpr double kLyingDeg = 90;
  static constexpr double kFallHoldS = 0.5;
  // the most a task that does not ask to turn over allows: this share of
  // the time upside down, and of the episodes fallen (the rules judge's
  // limits, which the workbench marks too)
  static constexpr double kMostUpsideDown = 0.1;
  static constexpr double kMostFallen = 0.2;

  double fallen_fraction() const { return episodes > 0 ? double(fallen_episodes) / episodes : 0; }
  bool too_much_upside_down() const { return upside_down_fraction > kMostUpsideDown; }
  bool too_often_fallen() const { return fallen_fraction() > kMostFallen; }
  nlohmann::json ToJson() const;
  static PhysicsFacts FromJson(const nlohmann::json& j);
  // Lines for people and for the PE prompt: "upright 12% of the time, upside
  // down 83% ...".
  std::string Describe() const;
};

}  // namespace aro

#endif  // ARO_CORE_PROTOCOL_PHYSICS_FACTS_H_
