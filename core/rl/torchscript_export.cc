#include "core/rl/torchscript_export.h"

#include <sstream>

#include <torch/script.h>

#include "core/common/fs.h"
#include "core/rl/sac_agent.h"

namespace aro {
namespace {

// the deterministic actor, as ActorRunner::Act then UnscaleAction compute
// it: float32 layers, the rescaling in float64
constexpr char kForward[] = R"(
def forward(self, obs: Tensor) -> Tensor:
    assert obs.size(-1) == self.obs_dim, "AroPolicy takes observations of " + str(self.obs_dim) + " values, got " + str(obs.size(-1))
    x = obs.float()
    h = torch.relu(torch.matmul(x, self.w1.t()) + self.b1)
    h = torch.relu(torch.matmul(h, self.w2.t()) + self.b2)
    a = torch.tanh(torch.matmul(h, self.wm.t()) + self.bm).double()
    action = self.action_low + 0.5 * (a + 1.0) * (self.action_high - self.action_low)
    if obs.is_floating_point():
        return action.to(obs.dtype)
    return action
)";

// a copy of rows x cols floats at params + offset
torch::Tensor Slice(const float* params, size_t offset, int64_t rows, int64_t cols) {
  std::vector<int64_t> shape =
      cols > 0 ? std::vector<int64_t>{rows, cols} : std::vector<int64_t>{rows};
  return torch::from_blob(const_cast<float*>(params + offset), shape, torch::kFloat32).clone();
}

torch::Tensor Doubles(const std::vector<double>& v) {
  return torch::tensor(v, torch::dtype(torch::kFloat64));
}

}  // namespace

Status ExportTorchScript(const Policy& policy, const std::string& metadata,
                         const std::string& path) {
  const PolicyInfo& info = policy.info();
  const ActorLayout l(info.obs_dim, info.act_dim, info.hidden);
  const float* p = policy.params();
  const int64_t O = info.obs_dim, A = info.act_dim, H = info.hidden;
  std::ostringstream out;
  try {
    torch::jit::Module m("AroPolicy");
    m.register_parameter("w1", Slice(p, l.w1, H, O), /*is_buffer=*/false);
    m.register_parameter("b1", Slice(p, l.b1, H, 0), false);
    m.register_parameter("w2", Slice(p, l.w2, H, H), false);
    m.register_parameter("b2", Slice(p, l.b2, H, 0), false);
    // the head's first A rows are the mean; the log std rows stay behind
    m.register_parameter("wm", Slice(p, l.wh, A, H), false);
    m.register_parameter("bm", Slice(p, l.bh, A, 0), false);
    m.register_buffer("action_low", Doubles(info.action_low));
    m.register_buffer("action_high", Doubles(info.action_high));
    m.register_attribute("obs_dim", c10::IntType::get(), O);
    m.register_attribute("act_dim", c10::IntType::get(), A);
    m.define(kForward);
    m.save(out, {{kTorchScriptMetadataFile, metadata}});
  } catch (const std::exception& e) {
    return MakeError(std::string("cannot build the TorchScript module: ") + e.what());
  }
  return WriteFileAtomic(path, out.str());
}

}  // namespace aro
