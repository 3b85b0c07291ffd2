#include "core/rl/policy.h"

#include <cstring>

#include <nlohmann/json.hpp>

#include "core/common/fs.h"
#include "core/rl/sac_agent.h"

namespace aro {
namespace {
constexpr char kMagic[4] = {'A', 'P', 'O', '1'};
}  // namespace

struct Policy::Impl {
  PolicyInfo info;
  std::vector<float> params;
  std::unique_ptr<ActorRunner> runner;
  std::mt19937_64 rng{0};
  std::vector<float> scratch;
};

Policy::Policy() : impl_(std::make_unique<Impl>()) {}
Policy::Policy(Policy&&) noexcept = default;
Policy& Policy::operator=(Policy&&) noexcept = default;
Policy::~Policy() = default;

Status Policy::Save(const std::string& path, const PolicyInfo& info, const float* params) {
  nlohmann::json h = {{"obs_dim", info.obs_dim},         {"act_dim", info.act_dim},
                      {"hidden", info.hidden},           {"log_std_min", info.log_std_min},
                      {"log_std_max", info.log_std_max}, {"action_low", info.action_low},
                      {"action_high", info.action_high}, {"robot", info.robot},
                      {"step", info.step}};
  std::string header = h.dump();
  ActorLayout layout(info.obs_dim, info.act_dim, info.hidden);
  std::string out(kMagic, 4);
  uint32_t len = static_cast<uint32_t>(header.size());
  out.append(reinterpret_cast<const char*>(&len), 4);
  out += header;
  out.append(reinterpret_cast<const char*>(params), sizeof(float) * layout.size);
  return WriteFileAtomic(path, out);
}

Result<Policy> Policy::Load(const std::string& path) {
  auto text = ReadFile(path);
  if (!text) return Error{text.error()};
  const std::string& s = *text;
  if (s.size() < 8 || std::memcmp(s.data(), kMagic, 4) != 0)
    return MakeError(path + " is not an aro policy file");
  uint32_t len = 0;
  std::memcpy(&len, s.data() + 4, 4);
  if (8ull + len > s.size()) return MakeError(path + " is truncated");
  auto h = nlohmann::json::parse(s.substr(8, len), nullptr, /*allow_exceptions=*/false);
  if (h.is_discarded() || !h.is_object()) return MakeError(path + " has a malformed header");
  Policy p;
  PolicyInfo& info = p.impl_->info;
  try {
    info.obs_dim = h.at("obs_dim").get<int>();
    info.act_dim = h.at("act_dim").get<int>();
    info.hidden = h.at("hidden").get<int>();
    info.log_std_min = h.at("log_std_min").get<double>();
    info.log_std_max = h.at("log_std_max").get<double>();
    info.action_low = h.at("action_low").get<std::vector<double>>();
    info.action_high = h.at("action_high").get<std::vector<double>>();
    info.robot = h.value("robot", "");
    info.step = h.value("step", int64_t{0});
  } catch (const nlohmann::json::exception& e) {
    return MakeError(path + " has a bad header: " + e.what());
  }
  if (info.obs_dim <= 0 || info.act_dim <= 0 || info.hidden <= 0 ||
      static_cast<int>(info.action_low.size()) != info.act_dim ||
      static_cast<int>(info.action_high.size()) != info.act_dim)
    return MakeError(path + " has inconsistent dimensions");
  ActorLayout layout(info.obs_dim, info.act_dim, info.hidden);
  if (s.size() != 8ull + len + sizeof(float) * layout.size)
    return MakeError(path + " has the wrong size for its dimensions");
  p.impl_->params.resize(layout.size);
  std::memcpy(p.impl_->params.data(), s.data() + 8 + len, sizeof(float) * layout.size);
  p.impl_->runner = std::make_unique<ActorRunner>(info.obs_dim, info.act_dim, info.hidden,
                                                  p.impl_->params.data(), info.log_std_min,
                                                  info.log_std_max);
  p.impl_->scratch.resize(info.act_dim);
  return p;
}

void Policy::ActNormalized(const double* obs, bool deterministic, float* action) {
  impl_->runner->Act(obs, deterministic, &impl_->rng, action);
}

void Policy::Act(const double* obs, bool deterministic, double* action) {
  ActNormalized(obs, deterministic, impl_->scratch.data());
  UnscaleAction(impl_->scratch.data(), impl_->info.action_low.data(),
                impl_->info.action_high.data(), impl_->info.act_dim, action);
}

void Policy::Seed(uint64_t seed) { impl_->rng.seed(seed); }
const PolicyInfo& Policy::info() const { return impl_->info; }
const float* Policy::params() const { return impl_->params.data(); }

}  // namespace aro
