// Shared LLM flags (no subcommand of its own; see llm_options.h).
#include "app/llm_options.h"

namespace aro {
namespace {

template <typename T>
void AddOptional(CLI::App* cmd, const std::string& name, std::optional<T>* target,
                 const std::string& help) {
  cmd->add_option_function<T>(name, [target](const T& v) { *target = v; }, help);
}

}  // namespace

void AddLlmOptions(CLI::App* cmd, LlmOverrides* o) {
  AddOptional<std::string>(cmd, "--llm", &o->provider,
                           "LLM provider: rules (offline), openai (any OpenAI-compatible "
                           "server) or replay (a recorded transcript) [env ARO_LLM]");
  AddOptional<std::string>(cmd, "--base-url", &o->base_url,
                           "OpenAI-compatible base URL, e.g. http://localhost:11434/v1 "
                           "[env ARO_LLM_BASE_URL]");
  AddOptional<std::string>(cmd, "--model", &o->model, "Model name [env ARO_LLM_MODEL]");
  AddOptional<std::string>(cmd, "--api-key-env", &o->api_key_env,
                           "Name of the environment variable holding the API key "
                           "(default OPENAI_API_KEY) [env ARO_LLM_API_KEY_ENV]");
  AddOptional<double>(cmd, "--temperature", &o->temperature,
                      "Sampling temperature [env ARO_LLM_TEMPERATURE]");
  AddOptional<int>(cmd, "--max-tokens", &o->max_tokens,
                   "Most tokens per reply [env ARO_LLM_MAX_TOKENS]");
  AddOptional<double>(cmd, "--timeout", &o->timeout_s,
                      "Request timeout in seconds (streams: longest silence) "
                      "[env ARO_LLM_TIMEOUT]");
  AddOptional<int>(cmd, "--llm-retries", &o->max_retries,
                   "Retries on 429, 5xx, connection errors and timeouts");
  AddOptional<std::string>(cmd, "--transcript", &o->transcript,
                           "transcript.jsonl to replay (with --llm replay) "
                           "[env ARO_LLM_TRANSCRIPT]");
  AddOptional<std::string>(cmd, "--prompts", &o->prompt_dir,
                           "Folder of prompt templates overriding assets/prompts "
                           "[env ARO_PROMPTS]");
  AddOptional<std::string>(cmd, "--llm-config", &o->config_path,
                           "LLM config file (default ~/.config/aro/config.json) "
                           "[env ARO_LLM_CONFIG]");
}

Result<LlmSettings> ResolveLlmOptions(const LlmOverrides& overrides) {
  return ResolveLlmSettings(overrides);
}

}  // namespace aro
