#include "core/rl/sac_config.h"

#include <cerrno>
#include <cstdlib>
#include <functional>
#include <map>

#include "core/rl/bf16_matmul.h"

namespace aro {
namespace {

// one entry per field: how to read it from text and write it to JSON
struct Field {
  std::function<bool(SacConfig&, const std::string&)> parse;
  std::function<nlohmann::json(const SacConfig&)> get;
};

bool ParseDouble(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  double v = std::strtod(s.c_str(), &end);
  if (errno != 0 || *end != '\0') return false;
  *out = v;
  return true;
}

bool ParseInt(const std::string& s, int64_t* out) {
  double d;
  // accept 1e6 and 100000 alike, but only integral values
  if (!ParseDouble(s, &d) || d != static_cast<double>(static_cast<int64_t>(d))) return false;
  *out = static_cast<int64_t>(d);
  return true;
}

bool ParseBool(const std::string& s, bool* out) {
  if (s == "1" || s == "true" || s == "yes" || s == "on") return *out = true, true;
  if (s == "0" || s == "false" || s == "no" || s == "off") return *out = false, true;
  return false;
}

#define ARO_DOUBLE(name)                                                              \
  {#name,                                                                             \
   {[](SacConfig& c, const std::string& s) { return ParseDouble(s, &c.name); },      \
    [](const SacConfig& c) { return nlohmann::json(c.name); }}}
#define ARO_INT(name)                                                                 \
  {#name,                                                                             \
   {[](SacConfig& c, const std::string& s) {                                          \
      int64_t v;                                                                      \
      if (!ParseInt(s, &v)) return false;                                             \
      c.name = static_cast<decltype(c.name)>(v);                                      \
      return true;                                                                    \
    },                                                                                \
    [](const SacConfig& c) { return nlohmann::json(c.name); }}}
#define ARO_BOOL(name)                                                                \
  {#name,                                                                             \
   {[](SacConfig& c, const std::string& s) { return ParseBool(s, &c.name); },        \
    [](const SacConfig& c) { return nlohmann::json(c.name); }}}

#define ARO_CHOICE(name, ...)                                                         \
  {#name,                                                                             \
   {[](SacConfig& c, const std::string& s) {                                          \
      for (const char* choice : {__VA_ARGS__})                                        \
        if (s == choice) return c.name = s, true;                                     \
      return false;                                                                   \
    },                                                                                \
    [](const SacConfig& c) { return nlohmann::json(c.name); }}}

const std::vector<std::pair<std::string, Field>>& Fields() {
  static const auto* fields = new std::vector<std::pair<std::string, Field>>{
      ARO_DOUBLE(learning_rate), ARO_DOUBLE(adam_beta1), ARO_DOUBLE(adam_beta2),
      ARO_DOUBLE(adam_eps), ARO_INT(buffer_size), ARO_INT(learning_starts),
      ARO_INT(batch_size), ARO_DOUBLE(tau), ARO_DOUBLE(gamma), ARO_INT(train_freq),
      ARO_INT(gradient_steps), ARO_INT(target_update_interval), ARO_DOUBLE(init_ent_coef),
      ARO_BOOL(auto_ent_coef), ARO_DOUBLE(target_entropy), ARO_INT(hidden_size),
      ARO_DOUBLE(log_std_min), ARO_DOUBLE(log_std_max), ARO_INT(total_steps),
      ARO_INT(seed), ARO_INT(threads), ARO_INT(eval_interval), ARO_INT(eval_episodes),
      ARO_INT(confirm_episodes),
      ARO_INT(log_interval), ARO_INT(checkpoint_interval), ARO_DOUBLE(checkpoint_share),
      ARO_INT(warm_critic_updates),
      ARO_DOUBLE(warm_learning_rate), ARO_CHOICE(matmul, "fp32", "bf16", "auto"),
  };
  return *fields;
}

const Field* FindField(const std::string& key) {
  for (const auto& [name, field] : Fields())
    if (name == key) return &field;
  return nullptr;
}

std::string KnownKeys() {
  std::string out;
  for (const auto& [name, field] : Fields()) out += (out.empty() ? "" : ", ") + name;
  return out;
}

}  // namespace

Status SacConfig::Set(const std::string& key_value) {
  auto eq = key_value.find('=');
  if (eq == std::string::npos)
    return MakeError("config entry '" + key_value + "' is not key=value");
  std::string key = key_value.substr(0, eq), value = key_value.substr(eq + 1);
  // SB3 spells the entropy settings as ent_coef=auto / auto_0.1 / 0.2
  if (key == "ent_coef") {
    double v;
    if (value == "auto") {
      auto_ent_coef = true;
      init_ent_coef = 1.0;
    } else if (value.rfind("auto_", 0) == 0 && ParseDouble(value.substr(5), &v)) {
      auto_ent_coef = true;
      init_ent_coef = v;
    } else if (ParseDouble(value, &v)) {
      auto_ent_coef = false;
      init_ent_coef = v;
    } else {
      return MakeError("bad value for ent_coef: '" + value + "' (auto, auto_X or a number)");
    }
    return Status::Ok();
  }
  const Field* field = FindField(key);
  if (field == nullptr)
    return MakeError("unknown config key '" + key + "'; known keys: " + KnownKeys() +
                     ", ent_coef");
  if (!field->parse(*this, value)) return MakeError("bad value for " + key + ": '" + value + "'");
  return Status::Ok();
}

Status SacConfig::SetAll(const std::vector<std::string>& key_values) {
  for (const auto& kv : key_values) {
    Status s = Set(kv);
    if (!s.ok()) return s;
  }
  return Validate();
}

nlohmann::json SacConfig::ToJson() const {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [name, field] : Fields()) j[name] = field.get(*this);
  return j;
}

Result<SacConfig> SacConfig::FromJson(const nlohmann::json& json) {
  SacConfig c;
  if (!json.is_object()) return MakeError("SAC config must be a JSON object");
  for (const auto& [key, value] : json.items()) {
    const Field* field = FindField(key);
    if (field == nullptr) return MakeError("unknown config key '" + key + "'");
    std::string text = value.is_string() ? value.get<std::string>() : value.dump();
    if (!field->parse(c, text)) return MakeError("bad value for " + key + ": " + value.dump());
  }
  Status s = c.Validate();
  if (!s.ok()) return Error{s.error()};
  return c;
}

bool SacConfig::UsesBf16Matmul() const {
  return matmul == "bf16" || (matmul == "auto" && CpuHasFastBf16Matmul());
}

Status SacConfig::Validate() const {
  if (learning_rate <= 0) return MakeError("learning_rate must be > 0");
  if (batch_size <= 0) return MakeError("batch_size must be > 0");
  if (buffer_size < batch_size) return MakeError("buffer_size must be >= batch_size");
  if (!(tau > 0 && tau <= 1)) return MakeError("tau must be in (0, 1]");
  if (!(gamma >= 0 && gamma <= 1)) return MakeError("gamma must be in [0, 1]");
  if (train_freq < 1 || gradient_steps < 0 || target_update_interval < 1)
    return MakeError("train_freq and target_update_interval must be >= 1, gradient_steps >= 0");
  if (init_ent_coef <= 0) return MakeError("the entropy coefficient must be > 0");
  if (hidden_size < 1) return MakeError("hidden_size must be >= 1");
  if (log_std_min >= log_std_max) return MakeError("log_std_min must be < log_std_max");
  if (total_steps < 0 || learning_starts < 0) return MakeError("step counts must be >= 0");
  if (threads < 1) return MakeError("threads must be >= 1");
  if (!(warm_learning_rate >= 0)) return MakeError("warm_learning_rate must be >= 0");
  if (!(checkpoint_share >= 0 && checkpoint_share <= 1))
    return MakeError("checkpoint_share must be in [0, 1]");
  if (eval_interval < 0 || eval_episodes < 0 || confirm_episodes < 0 || log_interval < 0 ||
      checkpoint_interval < 0 || warm_critic_updates < 0)
    return MakeError("intervals, eval_episodes and confirm_episodes must be >= 0");
  return Status::Ok();
}

}  // namespace aro
