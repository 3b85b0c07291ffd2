// Screening of generated source before it reaches the compiler. Generated
// code is untrusted; the sandbox is the real barrier, and the screen exists
// so that the LLM gets an early, precise message it can act on ("line 3:
// <fstream> is not allowed: ...") instead of a sandbox kill at run time.
//
// Thread-safe: pure functions.
#ifndef ARO_CORE_CODEGEN_SCREEN_H_
#define ARO_CORE_CODEGEN_SCREEN_H_

#include <string>
#include <vector>

namespace aro {

enum class CodeKind { kReward, kEval };

const char* CodeKindName(CodeKind kind);  // "reward" or "eval"
bool ParseCodeKind(const std::string& text, CodeKind* kind);

struct ScreenIssue {
  int line = 0;          // 1-based, 0 for the whole file
  std::string what;      // the rejected construct, e.g. "#include <fstream>"
  std::string message;   // why, and what to do instead
};

struct ScreenResult {
  std::vector<ScreenIssue> issues;
  bool ok() const { return issues.empty(); }
  // one issue per line, "line N: message", for a prompt
  std::string Summary() const;
};

// Headers generated code may include (besides "aro_api.h").
const std::vector<std::string>& AllowedHeaders();

// Checks includes, preprocessor tricks, inline assembly and the process,
// file, network, thread and signal APIs, and that the entry point for `kind`
// is defined.
ScreenResult ScreenSource(const std::string& source, CodeKind kind);

}  // namespace aro

#endif  // ARO_CORE_CODEGEN_SCREEN_H_
