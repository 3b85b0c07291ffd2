// RecordedEpisode: one rollout as it happened, enough to reconstruct every
// step exactly (qpos and qvel per state, the actions, the rewards), so
// evaluation code and videos see exactly what the policy did.
//
// File format (JSON, see docs/run-format.md):
//   {"robot": "hopper", "dt": 0.008, "nq": 6, "nv": 6, "nu": 3,
//    "length": T, "terminated": false, "return": 123.4,
//    "qpos": [[...] x (T+1)], "qvel": [[...] x (T+1)],
//    "action": [[...] x T], "reward": [r x T],
//    "terms": {"forward": [x T], ...}}
// State 0 is the reset state; state t+1 follows action t.
#ifndef ARO_CORE_SIM_EPISODE_H_
#define ARO_CORE_SIM_EPISODE_H_

#include <map>
#include <string>
#include <vector>

#include "core/common/result.h"

namespace aro {

struct RecordedEpisode {
  std::string robot;
  double dt = 0;
  int nq = 0, nv = 0, nu = 0;
  bool terminated = false;
  std::vector<std::vector<double>> qpos;    // T+1 states
  std::vector<std::vector<double>> qvel;    // T+1 states
  std::vector<std::vector<double>> action;  // T actions
  std::vector<double> reward;               // T rewards
  std::map<std::string, std::vector<double>> terms;  // per named term, T values

  int length() const { return static_cast<int>(action.size()); }
  double total_return() const;
};

Status SaveEpisode(const std::string& path, const RecordedEpisode& episode);
Result<RecordedEpisode> LoadEpisode(const std::string& path);


}  // namespace aro

#endif  // ARO_CORE_SIM_EPISODE_H_
