#include "core/llm/settings.h"

#include <cstdlib>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/common/fs.h"
#include "core/llm/openai_provider.h"
#include "core/llm/rules_provider.h"
#include "core/llm/transcript.h"

namespace aro {
namespace {

using nlohmann::json;

std::optional<std::string> Env(const std::map<std::string, std::string>* env,
                               const std::string& name) {
  if (env != nullptr) {
    auto it = env->find(name);
    if (it == env->end() || it->second.empty()) return std::nullopt;
    return it->second;
  }
  const char* v = std::getenv(name.c_str());
  if (v == nullptr || *v == '\0') return std::nullopt;
  return std::string(v);
}

Result<double> ToDouble(const std::string& what, const std::string& text) {
  char* end = nullptr;
  double v = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || *end != '\0')
    return MakeError(fmt::format("{} must be a number, got '{}'", what, text));
  return v;
}

Status Validate(const LlmSettings& s) {
  if (s.provider != "rules" && s.provider != "openai" && s.provider != "replay")
    return MakeError(fmt::format("unknown LLM provider '{}': use rules, openai or replay",
                                 s.provider));
  if (s.temperature < 0 || s.temperature > 2)
    return MakeError(fmt::format("temperature must be in [0, 2], got {:g}", s.temperature));
  if (s.max_tokens <= 0) return MakeError("max tokens must be positive");
  if (s.timeout_s <= 0) return MakeError("the LLM timeout must be positive");
  if (s.max_retries < 0) return MakeError("retries must not be negative");
  return Status::Ok();
}

}  // namespace

Result<LlmSettings> ResolveLlmSettings(const LlmOverrides& o,
                                       const std::map<std::string, std::string>* env) {
  LlmSettings s;
  // config file: explicit path must exist; the default one may be absent
  std::optional<std::string> config_path = o.config_path;
  bool explicit_config = config_path.has_value();
  if (!config_path) {
    config_path = Env(env, "ARO_LLM_CONFIG");
    explicit_config = config_path.has_value();
  }
  if (!config_path) {
    if (auto home = Env(env, "HOME")) config_path = *home + "/.config/aro/config.json";
  }
  if (config_path && (explicit_config || FileExists(*config_path))) {
    auto j = ReadJson(*config_path);
    if (!j.ok()) return MakeError(fmt::format("LLM config {}: {}", *config_path, j.error()));
    json llm = j->contains("llm") ? j.value()["llm"] : j.value();
    if (!llm.is_object())
      return MakeError(fmt::format("LLM config {}: \"llm\" must be an object", *config_path));
    if (llm.contains("api_key"))
      return MakeError(fmt::format(
          "LLM config {}: keys do not belong in files; put the key in an environment "
          "variable and name it with \"api_key_env\"", *config_path));
    try {
      s.provider = llm.value("provider", s.provider);
      s.base_url = llm.value("base_url", s.base_url);
      s.model = llm.value("model", s.model);
      s.api_key_env = llm.value("api_key_env", s.api_key_env);
      s.temperature = llm.value("temperature", s.temperature);
      s.max_tokens = llm.value("max_tokens", s.max_tokens);
      s.timeout_s = llm.value("timeout_s", s.timeout_s);
      s.max_retries = llm.value("max_retries", s.max_retries);
      s.stream = llm.value("stream", s.stream);
      s.stream_usage = llm.value("stream_usage", s.stream_usage);
      s.price_input_per_mtok = llm.value("price_input_per_mtok", s.price_input_per_mtok);
      s.price_output_per_mtok = llm.value("price_output_per_mtok", s.price_output_per_mtok);
      s.transcript = llm.value("transcript", s.transcript);
      s.prompt_dir = llm.value("prompt_dir", s.prompt_dir);
    } catch (const json::exception& e) {
      return MakeError(fmt::format("LLM config {}: {}", *config_path, e.what()));
    }
  }
  // environment
  if (auto v = Env(env, "ARO_LLM")) s.provider = *v;
  if (auto v = Env(env, "ARO_LLM_BASE_URL")) s.base_url = *v;
  if (auto v = Env(env, "ARO_LLM_MODEL")) s.model = *v;
  if (auto v = Env(env, "ARO_LLM_API_KEY_ENV")) s.api_key_env = *v;
  if (auto v = Env(env, "ARO_LLM_TRANSCRIPT")) s.transcript = *v;
  if (auto v = Env(env, "ARO_PROMPTS")) s.prompt_dir = *v;
  struct NumberVar {
    const char* name;
    double* target;
  };
  double max_tokens = s.max_tokens;
  for (NumberVar n : {NumberVar{"ARO_LLM_TEMPERATURE", &s.temperature},
                      NumberVar{"ARO_LLM_TIMEOUT", &s.timeout_s},
                      NumberVar{"ARO_LLM_MAX_TOKENS", &max_tokens}}) {
    if (auto v = Env(env, n.name)) {
      auto d = ToDouble(n.name, *v);
      if (!d.ok()) return MakeError(d.error());
      *n.target = d.value();
    }
  }
  s.max_tokens = static_cast<int>(max_tokens);
  // flags
  if (o.provider) s.provider = *o.provider;
  if (o.base_url) s.base_url = *o.base_url;
  if (o.model) s.model = *o.model;
  if (o.api_key_env) s.api_key_env = *o.api_key_env;
  if (o.transcript) s.transcript = *o.transcript;
  if (o.prompt_dir) s.prompt_dir = *o.prompt_dir;
  if (o.temperature) s.temperature = *o.temperature;
  if (o.timeout_s) s.timeout_s = *o.timeout_s;
  if (o.max_tokens) s.max_tokens = *o.max_tokens;
  if (o.max_retries) s.max_retries = *o.max_retries;
  if (o.price_input_per_mtok) s.price_input_per_mtok = *o.price_input_per_mtok;
  if (o.price_output_per_mtok) s.price_output_per_mtok = *o.price_output_per_mtok;
  Status valid = Validate(s);
  if (!valid.ok()) return MakeError(valid.error());
  return s;
}

std::string DescribeLlmSettings(const LlmSettings& s) {
  if (s.provider == "rules") return "rules (offline, deterministic)";
  if (s.provider == "replay") return "replay of " + s.transcript;
  const char* key = std::getenv(s.api_key_env.c_str());
  return fmt::format("openai-compatible {} model {} (key from {}: {})", s.base_url, s.model,
                     s.api_key_env, key != nullptr && *key ? "set" : "not set");
}

Result<std::unique_ptr<LlmProvider>> MakeProvider(const LlmSettings& settings) {
  Status valid = Validate(settings);
  if (!valid.ok()) return MakeError(valid.error());
  if (settings.provider == "rules") return std::unique_ptr<LlmProvider>(new RulesProvider());
  if (settings.provider == "openai")
    return std::unique_ptr<LlmProvider>(new OpenAiProvider(settings));
  auto replay = ReplayProvider::Open(settings.transcript);
  if (!replay.ok()) return MakeError(replay.error());
  return std::unique_ptr<LlmProvider>(std::move(replay.value()));
}

// one list of fields for both directions, so neither can forget one
template <typename Json, typename Settings, typename Visit>
void VisitLlmFields(Json& j, Settings& s, Visit visit) {
  visit(j, "provider", s.provider);
  visit(j, "base_url", s.base_url);
  visit(j, "model", s.model);
  visit(j, "api_key_env", s.api_key_env);
  visit(j, "temperature", s.temperature);
  visit(j, "max_tokens", s.max_tokens);
  visit(j, "timeout_s", s.timeout_s);
  visit(j, "max_retries", s.max_retries);
  visit(j, "initial_backoff_s", s.initial_backoff_s);
  visit(j, "max_backoff_s", s.max_backoff_s);
  visit(j, "stream", s.stream);
  visit(j, "stream_usage", s.stream_usage);
  visit(j, "price_input_per_mtok", s.price_input_per_mtok);
  visit(j, "price_output_per_mtok", s.price_output_per_mtok);
  visit(j, "transcript", s.transcript);
  visit(j, "prompt_dir", s.prompt_dir);
}

nlohmann::json LlmSettingsToJson(const LlmSettings& settings) {
  nlohmann::json j = nlohmann::json::object();
  VisitLlmFields(j, settings, [](nlohmann::json& out, const char* key, const auto& v) { out[key] = v; });
  return j;
}

LlmSettings LlmSettingsFromJson(const nlohmann::json& j) {
  LlmSettings s;
  if (!j.is_object()) return s;
  VisitLlmFields(j, s, [](const nlohmann::json& in, const char* key, auto& v) {
    using T = std::decay_t<decltype(v)>;
    auto it = in.find(key);
    if (it == in.end() || it->is_null()) return;
    // a value of the wrong type keeps the default rather than failing the run
    try {
      v = it->template get<T>();
    } catch (const nlohmann::json::exception&) {
    }
  });
  return s;
}

}  // namespace aro
