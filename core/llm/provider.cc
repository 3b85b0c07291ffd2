#include "core/llm/provider.h"

#include "core/protocol/json_fields.h"

namespace aro {
namespace {

constexpr EnumName<LlmModule> kModuleNames[] = {{LlmModule::kEe, "ee"},
                                                {LlmModule::kRfg, "rfg"},
                                                {LlmModule::kEfg, "efg"},
                                                {LlmModule::kPe, "pe"},
                                                {LlmModule::kPing, "ping"}};

}  // namespace

const char* LlmModuleName(LlmModule module) { return NameOf(kModuleNames, module); }

std::optional<LlmModule> ParseLlmModule(std::string_view name) {
  return ParseName(kModuleNames, name);
}

}  // namespace aro
