// The policy a command-line argument names, for `aro eval`, `aro rollout`
// and `aro export`: a policy file; a training folder (`aro train --out`,
// its policy_best.bin, else its policy.bin); a run folder (its best candidate's evaluated policy,
// best.json); a run's candidate folder RUN/iter_II/cand_CC (its evaluated
// policy, eval/policy.json).
#ifndef ARO_APP_POLICY_SOURCE_H_
#define ARO_APP_POLICY_SOURCE_H_

#include <string>

#include "core/common/result.h"

namespace aro {

struct PolicySource {
  std::string file;                      // the policy file
  std::string robot;                     // its robot identity (registry name or MJCF path)
  bool trained_on_other_reward = false;  // a run's candidate: its own reward
};

// Checks that the file loads. Names the best candidate on stderr when `path`
// is a run folder.
Result<PolicySource> ResolvePolicy(const std::string& path);

}  // namespace aro

#endif  // ARO_APP_POLICY_SOURCE_H_
