#include "core/protocol/code_check.h"

#include "core/protocol/json_fields.h"

namespace aro {
namespace {

constexpr EnumName<CheckStage> kCheckStageNames[] = {
    {CheckStage::kOk, "ok"},           {CheckStage::kParse, "parse"}, {CheckStage::kScreen, "screen"},
    {CheckStage::kCompile, "compile"}, {CheckStage::kLoad, "load"},   {CheckStage::kRun, "run"}};

}  // namespace

const char* CheckStageName(CheckStage stage) { return NameOf(kCheckStageNames, stage); }

std::optional<CheckStage> ParseCheckStage(std::string_view name) {
  return ParseName(kCheckStageNames, name);
}

nlohmann::json CodeDiagnostic::ToJson() const {
  return {{"file", file}, {"line", line}, {"column", column}, {"severity", severity}, {"text", text}};
}

CodeDiagnostic CodeDiagnostic::FromJson(const nlohmann::json& j) {
  CodeDiagnostic d;
  Get(j, "file", &d.file);
  Get(j, "line", &d.line);
  Get(j, "column", &d.column);
  Get(j, "severity", &d.severity);
  Get(j, "text", &d.text);
  return d;
}

nlohmann::json DiagnosticsToJson(const std::vector<CodeDiagnostic>& diagnostics) {
  nlohmann::json out = nlohmann::json::array();
  for (const CodeDiagnostic& d : diagnostics) out.push_back(d.ToJson());
  return out;
}

std::vector<CodeDiagnostic> DiagnosticsFromJson(const nlohmann::json& j) {
  std::vector<CodeDiagnostic> out;
  if (j.is_array())
    for (const auto& d : j)
      if (d.is_object()) out.push_back(CodeDiagnostic::FromJson(d));
  return out;
}

}  // namespace aro
