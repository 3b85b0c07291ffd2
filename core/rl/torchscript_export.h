// A trained policy as a TorchScript module, for use outside aro:
//   m = torch.jit.load("policy.pt"); action = m(obs)
// forward takes an observation [obs_dim] or a batch [N, obs_dim] (any
// floating dtype) and returns the deterministic action in the env's units,
// low + (tanh(mean) + 1) / 2 * (high - low), in the observation's dtype.
// The module holds the actor's layers (w1 b1 w2 b2 as in ActorLayout, the
// mean head as wm bm) and the bounds (action_low, action_high) as buffers,
// obs_dim and act_dim as attributes. Torch-free header.
#ifndef ARO_CORE_RL_TORCHSCRIPT_EXPORT_H_
#define ARO_CORE_RL_TORCHSCRIPT_EXPORT_H_

#include <string>

#include "core/common/result.h"
#include "core/rl/policy.h"

namespace aro {

// the name of `metadata` inside the archive (torch.jit.load's _extra_files)
inline constexpr char kTorchScriptMetadataFile[] = "aro_policy.json";

// Writes the module to `path` (atomically); `metadata` is stored beside the
// code as kTorchScriptMetadataFile.
Status ExportTorchScript(const Policy& policy, const std::string& metadata,
                         const std::string& path);

}  // namespace aro

#endif  // ARO_CORE_RL_TORCHSCRIPT_EXPORT_H_
