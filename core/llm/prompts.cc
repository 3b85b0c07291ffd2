#include "core/llm/prompts.h"

#include <regex>
#include <set>

#include <fmt/format.h>

#include "core/common/fs.h"
#include "core/common/paths.h"

namespace aro {
namespace {

std::string Trim(const std::string& s) {
  size_t a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  size_t b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

std::string OrNone(const std::string& s) { return Trim(s).empty() ? "(none)" : s; }

Result<std::string> ApiHeader() {
  auto text = ReadFile(AssetPath("api/aro_api.h"));
  if (!text.ok()) return MakeError("cannot read the API header for the prompt: " + text.error());
  return text.value();
}

Result<std::vector<ChatMessage>> Build(const PromptLibrary& prompts, const std::string& file,
                                       std::map<std::string, std::string> values,
                                       std::vector<std::string> images = {}) {
  auto api = ApiHeader();
  if (!api.ok()) return MakeError(api.error());
  values["api_header"] = api.value();
  auto system = prompts.Render("system.md", values);
  if (!system.ok()) return MakeError(system.error());
  auto user = prompts.Render(file, values);
  if (!user.ok()) return MakeError(user.error());
  std::vector<ChatMessage> messages;
  messages.push_back({"system", system.value(), {}});
  messages.push_back({"user", user.value(), std::move(images)});
  return messages;
}

}  // namespace

std::string ShippedExampleCode(const std::string& robot_name, ExampleKind kind, bool or_hopper) {
  const std::string suffix = kind == ExampleKind::kReward ? "_reward.cpp" : "_eval.cpp";
  if (auto own = ReadFile(AssetPath("examples/" + robot_name + suffix))) return *own;
  if (!or_hopper) return "";
  auto hopper = ReadFile(AssetPath("examples/hopper" + suffix));
  return hopper ? *hopper : std::string();
}

std::string PromptLibrary::PathOf(const std::string& name) const {
  if (!user_dir_.empty()) {
    std::string path = user_dir_ + "/" + name;
    if (FileExists(path)) return path;
  }
  return AssetPath("prompts/" + name);
}

Result<std::string> PromptLibrary::Load(const std::string& name) const {
  std::string path = PathOf(name);
  auto text = ReadFile(path);
  if (!text.ok()) return MakeError(fmt::format("cannot read prompt template '{}': {}", path, text.error()));
  return text.value();
}

Result<std::string> PromptLibrary::Render(const std::string& name,
                                          const std::map<std::string, std::string>& values) const {
  auto text = Load(name);
  if (!text.ok()) return MakeError(text.error());
  return RenderTemplate(text.value(), values, PathOf(name));
}

Result<std::string> RenderTemplate(const std::string& text,
                                   const std::map<std::string, std::string>& values,
                                   const std::string& label) {
  static const std::regex kPlaceholder("\\{\\{\\s*([A-Za-z0-9_]+)\\s*\\}\\}");
  std::string out;
  std::vector<std::string> missing;
  std::set<std::string> seen;
  auto begin = text.cbegin();
  for (auto it = std::sregex_iterator(text.begin(), text.end(), kPlaceholder);
       it != std::sregex_iterator(); ++it) {
    const std::smatch& m = *it;
    out.append(begin, m[0].first);
    begin = m[0].second;
    std::string name = m[1];
    auto v = values.find(name);
    if (v == values.end()) {
      if (seen.insert(name).second) missing.push_back("{{" + name + "}}");
      continue;
    }
    out += v->second;
  }
  out.append(begin, text.cend());
  if (!missing.empty())
    return MakeError(fmt::format("prompt '{}' needs {} but no value was given "
                                 "(known: the module's inputs, see docs/llm.md)",
                                 label, fmt::join(missing, ", ")));
  return out;
}

std::string FormatSuggestions(const std::vector<std::string>& suggestions) {
  if (suggestions.empty()) return "(none)";
  std::string out;
  for (const std::string& s : suggestions) out += "- " + s + "\n";
  out.pop_back();
  return out;
}

std::optional<std::string> PromptSection(const std::string& prompt, const std::string& name) {
  std::string begin = "----- BEGIN " + name + " -----";
  std::string end = "----- END " + name + " -----";
  size_t a = prompt.find(begin);
  if (a == std::string::npos) return std::nullopt;
  a += begin.size();
  size_t b = prompt.find(end, a);
  if (b == std::string::npos) return std::nullopt;
  return Trim(prompt.substr(a, b - a));
}

std::optional<std::string> PromptHeader(const std::string& prompt, const std::string& key) {
  std::regex line("(^|\\n)" + key + ":[ \\t]*([^\\n]*)");
  std::smatch m;
  if (!std::regex_search(prompt, m, line)) return std::nullopt;
  return Trim(m[2]);
}

Result<std::vector<ChatMessage>> BuildEeMessages(const PromptLibrary& prompts,
                                                 const EeInputs& in) {
  return Build(prompts, "ee.md",
               {{"robot", in.robot},
                {"task", in.task},
                {"environment_code", OrNone(in.environment_code)},
                {"programmatic_description", OrNone(in.programmatic_description)},
                {"suggestions", FormatSuggestions(in.suggestions)}});
}

std::string RewardConstants(const std::string& code) {
  static const std::regex kConstant(
      R"((?:constexpr|const)\s+(?:double|float|int)\s+(k[A-Za-z0-9_]+)\s*=\s*([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?))");
  std::string out;
  for (std::sregex_iterator it(code.begin(), code.end(), kConstant), end; it != end; ++it)
    out += (out.empty() ? "" : ", ") + (*it)[1].str() + "=" + (*it)[2].str();
  return out;
}

std::string FormatHistory(const std::vector<HistoryRow>& rows, int best) {
  if (rows.empty()) return "";
  std::string out = "| iteration | best candidate | task_score | verdict | reward constants |\n|---|---|---|---|---|\n";
  for (const HistoryRow& r : rows) {
    const std::string verdict = std::string(!r.judged ? "not judged" : r.satisfied ? "satisfied" : "not satisfied") +
                                (r.fresh_start ? ", fresh start asked" : "");
    out += fmt::format("| {}{} | {} | {} | {} | {} |\n", r.iteration, r.iteration == best ? " (best so far)" : "",
                       r.best_candidate >= 0 ? std::to_string(r.best_candidate) : "-",
                       r.task_score >= 0 ? fmt::format("{:.3f}", r.task_score) : "-", verdict,
                       r.reward_code.empty() ? "-" : RewardConstants(r.reward_code));
  }
  return out;
}

Result<std::vector<ChatMessage>> BuildRfgMessages(const PromptLibrary& prompts,
                                                  const RfgInputs& in) {
  bool repair = !Trim(in.last_code).empty();
  return Build(prompts, repair ? "rfg_repair.md" : "rfg.md",
               {{"robot", in.robot},
                {"task", in.task},
                {"environment_description", OrNone(in.environment_description)},
                {"example_code", OrNone(in.example_code)},
                {"suggestions", FormatSuggestions(in.suggestions)},
                {"reward_reflection", OrNone(in.reward_reflection)},
                {"previous_code", OrNone(in.previous_code)},
                {"history", OrNone(in.history)},
                {"last_code", in.last_code},
                {"errors", OrNone(in.errors)}});
}

Result<std::vector<ChatMessage>> BuildEfgMessages(const PromptLibrary& prompts,
                                                  const EfgInputs& in) {
  bool repair = !Trim(in.last_code).empty();
  return Build(prompts, repair ? "efg_repair.md" : "efg.md",
               {{"robot", in.robot},
                {"task", in.task},
                {"environment_description", OrNone(in.environment_description)},
                {"example_code", OrNone(in.example_code)},
                {"suggestions", FormatSuggestions(in.suggestions)},
                {"last_code", in.last_code},
                {"errors", OrNone(in.errors)}});
}

Result<std::vector<ChatMessage>> BuildPeMessages(const PromptLibrary& prompts,
                                                 const PeInputs& in) {
  std::string keyframes =
      in.keyframes_png.empty()
          ? "No rollout images are attached."
          : fmt::format("{} rollout keyframes of the best policy are attached as "
                        "images, in time order.", in.keyframes_png.size());
  const std::string facts = PhysicsFactsSection(in.physics_facts);
  auto messages = Build(prompts, "pe.md",
                        {{"robot", in.robot},
                         {"task", in.task},
                         {"environment_description", OrNone(in.environment_description)},
                         {"example_code", OrNone(in.example_code)},
                         {"reward_code", OrNone(in.reward_code)},
                         {"evaluation_code", OrNone(in.evaluation_code)},
                         {"performance", in.performance.dump(2)},
                         {"physics_facts", facts},
                         {"history", OrNone(in.history)},
                         {"keyframes", keyframes}},
                        in.keyframes_png);
  // a prompt folder's own pe.md from before the facts still shows them
  if (messages && messages->back().text.find(kPhysicsFactsBegin) == std::string::npos)
    messages->back().text += "\n\n## Physics facts\n\n" + facts + "\n";
  return messages;
}

std::string PhysicsFactsSection(const std::optional<PhysicsFacts>& facts) {
  std::string out = std::string(kPhysicsFactsBegin) + "\n";
  if (!facts) {
    out += "(not measured for this candidate)\n";
  } else {
    out += facts->Describe();
    out += "```json\n" + facts->ToJson().dump(2) + "\n```\n";
  }
  return out + kPhysicsFactsEnd;
}

}  // namespace aro
