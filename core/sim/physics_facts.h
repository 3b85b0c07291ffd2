// Measures PhysicsFacts (core/protocol/physics_facts.h) from recorded
// episodes: each recorded state goes through mj_forward on the robot's model
// (positions, orientations, contacts), so the facts come from physics alone.
//
// The root body is the first body under the world (the torso of every
// Gymnasium robot); feet are the bodies whose name contains "foot"; the
// ground is any geom of the world body. Any thread (its own mjData).
#ifndef ARO_CORE_SIM_PHYSICS_FACTS_H_
#define ARO_CORE_SIM_PHYSICS_FACTS_H_

#include <mujoco/mujoco.h>

#include <vector>

#include "core/common/result.h"
#include "core/protocol/physics_facts.h"
#include "core/sim/episode.h"

namespace aro {

Result<PhysicsFacts> MeasurePhysicsFacts(const mjModel* model,
                                         const std::vector<RecordedEpisode>& episodes);

}  // namespace aro

#endif  // ARO_CORE_SIM_PHYSICS_FACTS_H_
