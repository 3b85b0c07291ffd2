// The four ARO modules as calls through the LLM layer: build the prompt,
// chat, parse, and, if parsing fails, send one follow-up that says exactly
// what was missing (RequestTag::turn 1). Wrap the provider in a
// RecordingProvider to get the transcript and usage.
#ifndef ARO_CORE_LLM_MODULES_H_
#define ARO_CORE_LLM_MODULES_H_

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/llm/prompts.h"
#include "core/llm/provider.h"
#include "core/llm/reply_parser.h"

namespace aro {

struct ModuleCall {
  LlmProvider* provider = nullptr;
  const PromptLibrary* prompts = nullptr;
  // iteration, candidate and attempt; module and turn are set per call
  RequestTag tag;
  std::function<void(const std::string&)> on_delta;
  const CancelToken* cancel = nullptr;
  std::optional<double> temperature;
  std::optional<int> max_tokens;
};

struct CodeResult {
  std::string code;   // ready to compile (includes aro_api.h, extern "C")
  std::string reply;  // the reply it came from
  std::vector<std::string> notes;
  int turns = 1;      // 2 when the follow-up was needed
};

Result<std::string> RunEe(const ModuleCall& call, const EeInputs& inputs);
Result<CodeResult> RunRfg(const ModuleCall& call, const RfgInputs& inputs);
// The first RFG request of several candidates as one ChatChoices request:
// calls[i] is choice i's (its tag must be calls[0]'s with candidate + i, as
// ChoiceTag makes it), and its follow-up, if its reply cannot be used, goes
// alone. The messages are calls[0]'s; results are in the order of calls.
std::vector<Result<CodeResult>> RunRfgChoices(const std::vector<ModuleCall>& calls,
                                              const RfgInputs& inputs);
Result<CodeResult> RunEfg(const ModuleCall& call, const EfgInputs& inputs);
Result<Verdict> RunPe(const ModuleCall& call, const PeInputs& inputs);

}  // namespace aro

#endif  // ARO_CORE_LLM_MODULES_H_
