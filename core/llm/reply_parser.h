// Parsing what a model sends back: the C++ block that defines a required
// function, the PE verdict JSON, and the follow-up request that says exactly
// what was missing when parsing fails. Pure functions, any thread.
#ifndef ARO_CORE_LLM_REPLY_PARSER_H_
#define ARO_CORE_LLM_REPLY_PARSER_H_

#include <string>
#include <vector>

#include "core/common/result.h"

namespace aro {

inline constexpr char kRewardFunction[] = "aro_reward";
inline constexpr char kEvaluateFunction[] = "aro_evaluate";
inline constexpr char kRewardSignature[] =
    "extern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r)";
inline constexpr char kEvaluateSignature[] =
    "extern \"C\" void aro_evaluate(const aro::Episode& ep, aro::Metrics& m)";

struct CodeBlock {
  std::string language;  // the fence's tag, lower case ("" when none)
  std::string code;
  bool closed = true;  // false when the reply ended inside the fence
};

// Every fenced block (``` or ~~~) in order.
std::vector<CodeBlock> FindCodeBlocks(const std::string& reply);

struct ExtractedCode {
  std::string code;
  // what was adjusted, e.g. "added #include \"aro_api.h\"", "merged 2 blocks"
  std::vector<std::string> notes;
};

// The C++ code that defines `function` (e.g. "aro_reward"): the fenced block
// defining it (the last one if several do, with helper blocks it calls
// merged in front), or the code in an unfenced reply. Adds a missing
// #include "aro_api.h" and extern "C". Errors say what was wrong: no code,
// a Python block, code that does not define the function, a cut-off fence.
Result<ExtractedCode> ExtractCode(const std::string& reply, const std::string& function);

struct Verdict {
  bool satisfied = false;
  std::string analysis;
  std::vector<std::string> suggestions;
  // the next iteration should train from scratch, not from the best agent so
  // far (a way out of a basin the warm start keeps it in)
  bool fresh_start = false;
};

// {"satisfied": bool, "analysis": str, "suggestions": [str],
// "fresh_start": bool (optional)} found in a fence or in prose; tolerates
// trailing commas, "true"/"yes" strings and a string instead of a list (a
// fresh_start that is no truth value counts as false). Truncated or absent
// JSON is an error saying so.
Result<Verdict> ParseVerdict(const std::string& reply);

// The environment description from an EE reply: the text without a fence
// around the whole of it; empty is an error.
Result<std::string> ParseDescription(const std::string& reply);

// The follow-up request after a failed parse: names the problem and repeats
// the exact format wanted.
std::string CodeFollowUp(const std::string& problem, const std::string& function);
std::string VerdictFollowUp(const std::string& problem);

}  // namespace aro

#endif  // ARO_CORE_LLM_REPLY_PARSER_H_
