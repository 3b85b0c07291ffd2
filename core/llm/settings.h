// LLM settings and the factory that turns them into a provider.
//
// Precedence (documented in docs/llm.md): command-line flags > environment
// variables (ARO_LLM, ARO_LLM_BASE_URL, ARO_LLM_MODEL, ARO_LLM_API_KEY_ENV,
// ARO_LLM_TEMPERATURE, ARO_LLM_MAX_TOKENS, ARO_LLM_TIMEOUT, ARO_LLM_TRANSCRIPT,
// ARO_PROMPTS) > config file (--llm-config, else $ARO_LLM_CONFIG, else
// ~/.config/aro/config.json, its "llm" object) > defaults.
#ifndef ARO_CORE_LLM_SETTINGS_H_
#define ARO_CORE_LLM_SETTINGS_H_

#include <map>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "core/common/result.h"
#include "core/llm/provider.h"

namespace aro {

struct LlmSettings {
  std::string provider = "rules";  // rules | openai | replay
  std::string base_url = "https://api.openai.com/v1";
  std::string model = "gpt-4o";
  std::string api_key_env = "OPENAI_API_KEY";  // the variable's name, never the key
  double temperature = 0.7;
  int max_tokens = 4096;
  double timeout_s = 120;  // whole request; for streams: longest silence
  int max_retries = 4;
  double initial_backoff_s = 1.0;
  double max_backoff_s = 60.0;
  bool stream = true;        // stream when a caller wants deltas
  bool stream_usage = true;  // send stream_options.include_usage
  double price_input_per_mtok = 0;   // USD per million prompt tokens
  double price_output_per_mtok = 0;  // USD per million completion tokens
  std::string transcript;  // replay: the transcript.jsonl to serve from
  std::string prompt_dir;  // user prompt folder, overrides assets/prompts
};

// Values given explicitly (e.g. by flags); unset fields fall through.
struct LlmOverrides {
  std::optional<std::string> provider, base_url, model, api_key_env,
      transcript, prompt_dir, config_path;
  std::optional<double> temperature, timeout_s, price_input_per_mtok,
      price_output_per_mtok;
  std::optional<int> max_tokens, max_retries;
};

// Applies overrides > environment > config file > defaults. `env` replaces
// the process environment (for tests); a missing default config file is
// fine, an unreadable or malformed one given explicitly is an error.
Result<LlmSettings> ResolveLlmSettings(
    const LlmOverrides& overrides,
    const std::map<std::string, std::string>* env = nullptr);

// Every field of `settings` as JSON (run.json "llm"), and back; the key
// itself is never a field, only the name of its variable. Missing keys keep
// their defaults, so older run directories still open.
nlohmann::json LlmSettingsToJson(const LlmSettings& settings);
LlmSettings LlmSettingsFromJson(const nlohmann::json& j);

// One line for logs: provider, model, base URL; never the key.
std::string DescribeLlmSettings(const LlmSettings& settings);

// Builds the configured provider ("rules", "openai" or "replay").
Result<std::unique_ptr<LlmProvider>> MakeProvider(const LlmSettings& settings);

}  // namespace aro

#endif  // ARO_CORE_LLM_SETTINGS_H_
