// Prompt templates and the module inputs they carry.
//
// Templates are Markdown files with {{name}} placeholders in assets/prompts/
// (system.md, ee.md, rfg.md, rfg_repair.md, efg.md, efg_repair.md, pe.md);
// a user folder (--prompts DIR / ARO_PROMPTS) overrides any of them file by
// file. Rendering fails, naming the file and the placeholders, when a
// template asks for a value that was not given.
//
// Every shipped template starts with machine-readable header lines
// ("Module: RFG", "Robot: hopper", "Task: ...") and fences its structured
// inputs between "----- BEGIN X -----" / "----- END X -----" markers
// (DESCRIPTION, SUGGESTIONS, PERFORMANCE); the offline rules provider reads
// exactly these, so a user template that drops them works with LLMs only.
#ifndef ARO_CORE_LLM_PROMPTS_H_
#define ARO_CORE_LLM_PROMPTS_H_

#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/llm/provider.h"
#include "core/protocol/physics_facts.h"

namespace aro {

class PromptLibrary {
 public:
  // user_dir may be empty (shipped prompts only)
  explicit PromptLibrary(std::string user_dir = "") : user_dir_(std::move(user_dir)) {}
  // the path a template is read from (user folder first)
  std::string PathOf(const std::string& name) const;
  Result<std::string> Load(const std::string& name) const;
  // loads and renders; errors name the file and every missing placeholder
  Result<std::string> Render(const std::string& name,
                             const std::map<std::string, std::string>& values) const;

 private:
  std::string user_dir_;
};

// Replaces {{name}} (letters, digits, '_') with values[name]; every missing
// name is an error ("prompt 'rfg.md' needs {{a}}, {{b}}").
Result<std::string> RenderTemplate(const std::string& text,
                                   const std::map<std::string, std::string>& values,
                                   const std::string& label = "template");

// Inputs per module, as the method defines them.
struct EeInputs {
  std::string robot, task;
  std::string environment_code;          // MJCF and spec text
  std::string programmatic_description;  // what the spec says in words
  std::vector<std::string> suggestions;
};

// One finished iteration as the RFG and PE prompts list them.
struct HistoryRow {
  int iteration = 0;
  int best_candidate = -1;  // -1: none scored
  double task_score = -1;
  bool judged = false, satisfied = false;
  std::string reward_code;  // the best candidate's
  bool fresh_start = false;  // its verdict asked the next iteration to train from scratch
};

// A compact table of every earlier iteration: its best candidate and
// task_score, the verdict, the reward's named constants, and which iteration
// is the best so far (`best`: its index, -1 none), so a regression reads as
// one. "(none)" without rows.
std::string FormatHistory(const std::vector<HistoryRow>& rows, int best);

// "kForwardWeight=1.5, kSpeedCap=0.9": the numeric constants a reward names
// at file scope (`constexpr double kX = v;`, `const double kX = v;`).
std::string RewardConstants(const std::string& code);

struct RfgInputs {
  std::string robot, task;
  std::string environment_description;
  std::string example_code;
  std::vector<std::string> suggestions;
  std::string reward_reflection;  // per-term statistics of the last training
  // the reward the last iteration's PE judged (its suggestions refer to it)
  std::string previous_code;
  std::string history;  // FormatHistory of the iterations so far
  // repair (rfg_repair.md) when last_code is not empty
  std::string last_code, errors;
};

struct EfgInputs {
  std::string robot, task;
  std::string environment_description;
  std::string example_code;
  std::vector<std::string> suggestions;
  std::string last_code, errors;  // repair when last_code is not empty
};

// Performance data, by convention (docs/llm.md):
//   {"episodes": R,
//    "metrics": {"task_score": {"mean": .., "std": .., "min": .., "max": ..}, ...},
//    "reward_terms": {"checkpoints": [steps ...], "terms": {"forward": [...], ...}},
//    "training": {"budget": N, "steps": n, ...}}  (core/loop/stages.h: JudgedTraining)
struct PeInputs {
  std::string robot, task;
  std::string environment_description;
  std::string example_code;
  std::string reward_code, evaluation_code;
  nlohmann::json performance = nlohmann::json::object();
  // measured by the product from the episodes, not by generated code
  std::optional<PhysicsFacts> physics_facts;
  std::vector<std::string> keyframes_png;  // optional rollout images
  std::string history;  // FormatHistory of the earlier iterations
};

// system + user messages for each module (the API header text is added)
Result<std::vector<ChatMessage>> BuildEeMessages(const PromptLibrary& prompts,
                                                 const EeInputs& in);
Result<std::vector<ChatMessage>> BuildRfgMessages(const PromptLibrary& prompts,
                                                  const RfgInputs& in);
Result<std::vector<ChatMessage>> BuildEfgMessages(const PromptLibrary& prompts,
                                                  const EfgInputs& in);
Result<std::vector<ChatMessage>> BuildPeMessages(const PromptLibrary& prompts,
                                                 const PeInputs& in);

// The PE prompt's physics facts: readable lines and the same as JSON,
// between these markers (the rules judge reads the JSON).
inline constexpr const char* kPhysicsFactsBegin = "----- BEGIN PHYSICS FACTS -----";
inline constexpr const char* kPhysicsFactsEnd = "----- END PHYSICS FACTS -----";
std::string PhysicsFactsSection(const std::optional<PhysicsFacts>& facts);

// The shipped example code for prompts' {{example_code}}:
// assets/examples/<robot_name>_reward.cpp or _eval.cpp; the hopper's when
// the robot has none and `or_hopper`, else "".
enum class ExampleKind { kReward, kEvaluation };
std::string ShippedExampleCode(const std::string& robot_name, ExampleKind kind, bool or_hopper);

// "- a\n- b", or "(none)" for an empty list
std::string FormatSuggestions(const std::vector<std::string>& suggestions);

// The text between "----- BEGIN <name> -----" and "----- END <name> -----"
// (trimmed), or nothing if the markers are absent.
std::optional<std::string> PromptSection(const std::string& prompt, const std::string& name);
// The value of a header line "<key>: value" (first match), or nothing.
std::optional<std::string> PromptHeader(const std::string& prompt, const std::string& key);

}  // namespace aro

#endif  // ARO_CORE_LLM_PROMPTS_H_
