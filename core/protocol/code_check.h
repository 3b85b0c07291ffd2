// What a check of generated code says, in the form every reader shares: the
// stage it stopped at and its diagnostics with their place in the source.
// The loop writes them into each attempt's check.json (CheckRecord), `aro
// codegen check` prints them, and the workbench marks the lines from them.
#ifndef ARO_CORE_PROTOCOL_CODE_CHECK_H_
#define ARO_CORE_PROTOCOL_CODE_CHECK_H_

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace aro {

// Where a check of generated code stopped: kOk when it passed; kParse when
// the LLM's reply held no usable code; then screen, compile, load (dlopen,
// global constructors) and run (the smoke test).
enum class CheckStage { kOk, kParse, kScreen, kCompile, kLoad, kRun };
const char* CheckStageName(CheckStage stage);
std::optional<CheckStage> ParseCheckStage(std::string_view name);

// One finding of the screen or the compiler, at its place in the source.
struct CodeDiagnostic {
  std::string file;      // "reward.cpp"
  int line = 0;          // 1-based; 0: the whole file
  int column = 0;        // 1-based; 0: unknown
  std::string severity;  // "error", "warning", "fatal error", "screen"
  std::string text;
  nlohmann::json ToJson() const;
  static CodeDiagnostic FromJson(const nlohmann::json& j);
};

nlohmann::json DiagnosticsToJson(const std::vector<CodeDiagnostic>& diagnostics);
std::vector<CodeDiagnostic> DiagnosticsFromJson(const nlohmann::json& j);

}  // namespace aro

#endif  // ARO_CORE_PROTOCOL_CODE_CHECK_H_
