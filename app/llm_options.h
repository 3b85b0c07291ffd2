// The LLM flags every command that talks to an LLM takes (--llm, --base-url,
// --model, --api-key-env, --temperature, --max-tokens, --timeout,
// --transcript, --prompts, --llm-config), and their resolution:
// flags > environment > config file > defaults (docs/llm.md).
#ifndef ARO_APP_LLM_OPTIONS_H_
#define ARO_APP_LLM_OPTIONS_H_

#include <CLI/CLI.hpp>

#include "core/common/result.h"
#include "core/llm/settings.h"

namespace aro {

// Adds the flags to `cmd`; the values land in *overrides (must outlive parsing).
void AddLlmOptions(CLI::App* cmd, LlmOverrides* overrides);

// flags > environment > config file > defaults
Result<LlmSettings> ResolveLlmOptions(const LlmOverrides& overrides);

}  // namespace aro

#endif  // ARO_APP_LLM_OPTIONS_H_
