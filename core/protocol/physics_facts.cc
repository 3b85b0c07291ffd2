#include "core/protocol/physics_facts.h"

#include <fmt/format.h>

#include "core/protocol/json_fields.h"

namespace aro {

nlohmann::json PhysicsFacts::ToJson() const {
  return {{"episodes", episodes},
          {"mean_duration_s", mean_duration_s},
          {"root_body", root_body},
          {"upright_fraction", upright_fraction},
          {"upside_down_fraction", upside_down_fraction},
          {"mean_tilt_deg", mean_tilt_deg},
          {"fallen_episodes", fallen_episodes},
          {"mean_fall_time_s", mean_fall_time_s},
          {"displacement_m", displacement_m},
          {"mean_velocity", mean_velocity},
          {"root_height",
           {{"mean", root_height_mean}, {"min", root_height_min}, {"max", root_height_max}}},
          {"heading_change_deg", heading_change_deg},
          {"foot_contact_fraction", foot_contact_fraction}};
}

PhysicsFacts PhysicsFacts::FromJson(const nlohmann::json& j) {
  PhysicsFacts f;
  Get(j, "episodes", &f.episodes);
  Get(j, "mean_duration_s", &f.mean_duration_s);
  Get(j, "root_body", &f.root_body);
  Get(j, "upright_fraction", &f.upright_fraction);
  Get(j, "upside_down_fraction", &f.upside_down_fraction);
  Get(j, "mean_tilt_deg", &f.mean_tilt_deg);
  Get(j, "fallen_episodes", &f.fallen_episodes);
  Get(j, "mean_fall_time_s", &f.mean_fall_time_s);
  Get(j, "displacement_m", &f.displacement_m);
  Get(j, "mean_velocity", &f.mean_velocity);
  if (j.is_object() && j.contains("root_height")) {
    const nlohmann::json& h = j["root_height"];
    Get(h, "mean", &f.root_height_mean);
    Get(h, "min", &f.root_height_min);
    Get(h, "max", &f.root_height_max);
  }
  Get(j, "heading_change_deg", &f.heading_change_deg);
  Get(j, "foot_contact_fraction", &f.foot_contact_fraction);
  return f;
}

std::string PhysicsFacts::Describe() const {
  std::string out = fmt::format(
      "- posture of {}: upright (within {:.0f} deg of vertical) {:.0f}% of the time, upside down "
      "(over {:.0f} deg) {:.0f}%, mean tilt {:.0f} deg\n",
      root_body.empty() ? "the root body" : root_body, kUprightDeg, 100 * upright_fraction,
      kUpsideDownDeg, 100 * upside_down_fraction, mean_tilt_deg);
  out +=
      fmt::format("- falls: {} of {} episodes{}\n", fallen_episodes, episodes,
                  fallen_episodes > 0 ? fmt::format(" (on average at {:.1f} s)", mean_fall_time_s)
                                      : std::string());
  out += fmt::format(
      "- centre of mass: moved x {:+.2f} m, y {:+.2f} m, z {:+.2f} m in {:.1f} s (mean velocity "
      "x {:+.3f}, y {:+.3f}, z {:+.3f} m/s)\n",
      displacement_m[0], displacement_m[1], displacement_m[2], mean_duration_s, mean_velocity[0],
      mean_velocity[1], mean_velocity[2]);
  out += fmt::format("- root height: mean {:.3f} m, min {:.3f}, max {:.3f}\n", root_height_mean,
                     root_height_min, root_height_max);
  out += fmt::format("- heading change: {:+.0f} deg\n", heading_change_deg);
  for (const auto& [foot, fraction] : foot_contact_fraction)
    out += fmt::format("- {} on the ground {:.0f}% of the time\n", foot, 100 * fraction);
  return out;
}

}  // namespace aro
