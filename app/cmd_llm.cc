// aro llm ping | render-prompt | interpret: check an endpoint, show a
// module's prompt as the loop's first iteration sends it, and what the rules
// provider makes of a task.
#include <cstdio>
#include <memory>

#include <fmt/format.h>

#include "app/command.h"
#include "app/llm_options.h"
#include "core/common/fs.h"
#include "core/llm/modules.h"
#include "core/llm/prompts.h"
#include "core/llm/rules_provider.h"
#include "core/llm/transcript.h"
#include "core/llm/usage_meter.h"
#include "core/sim/describe.h"
#include "core/sim/robot.h"

namespace aro {
namespace {

struct LlmCommandState {
  LlmOverrides overrides;
  std::string message = "Reply with the single word: pong";
  bool stream = false;
  std::string module = "rfg";
  std::string robot = "hopper";
  std::string task = "Move forward";
  bool ask = false;
};

void Ping(LlmCommandState& st, CommandContext& context) {
  auto settings = ResolveLlmOptions(st.overrides);
  if (!settings.ok()) {
    std::fprintf(stderr, "aro llm ping: %s\n", settings.error().c_str());
    context.exit_code = 2;
    return;
  }
  auto provider = MakeProvider(settings.value());
  if (!provider.ok()) {
    std::fprintf(stderr, "aro llm ping: %s\n", provider.error().c_str());
    context.exit_code = 2;
    return;
  }
  std::printf("provider: %s\n", DescribeLlmSettings(settings.value()).c_str());
  ChatOptions options;
  options.tag.module = LlmModule::kPing;
  options.max_tokens = 16;
  if (st.stream) options.on_delta = [](const std::string& d) {
    std::fputs(d.c_str(), stdout);
    std::fflush(stdout);
  };
  auto reply = provider.value()->Chat({{"user", st.message, {}}}, options);
  if (st.stream) std::printf("\n");
  if (!reply.ok()) {
    std::fprintf(stderr, "aro llm ping: %s\n", reply.error().c_str());
    context.exit_code = 1;
    return;
  }
  std::string text = reply->text;
  for (char& c : text)
    if (c == '\n') c = ' ';
  if (text.size() > 120) text = text.substr(0, 120) + "...";
  std::printf("reply: %s\nmodel: %s, latency %.2f s, %d prompt + %d completion tokens\n",
              text.c_str(), reply->model.c_str(), reply->latency_s, reply->prompt_tokens,
              reply->completion_tokens);
}

// What the loop puts into a first iteration's prompts for a robot.
struct RobotPromptFacts {
  std::string identity;     // as the loop names the robot (RobotIdentity)
  std::string name;         // for the example code
  std::string mjcf;         // EE's environment code
  std::string description;  // DescribeEnvironment: EE's input, and what the
                            // rules EE passes on to RFG, EFG and PE
};

// FindRobot as `aro run` does, then the model's description
Result<RobotPromptFacts> FactsFor(const std::string& robot) {
  auto spec = FindRobot(robot);
  if (!spec) return MakeError(spec.error());
  auto model = LoadModel(spec->mjcf_path);
  if (!model) return MakeError(model.error());
  RobotPromptFacts facts;
  facts.identity = RobotIdentity(*spec);
  facts.name = spec->name;
  facts.description = DescribeEnvironment(*spec, model->get());
  auto mjcf = ReadFile(spec->mjcf_path);
  facts.mjcf = mjcf ? *mjcf : "";
  return facts;
}

// RFG, EFG and PE inputs as the loop's first iteration fills them
template <typename Inputs>
Inputs FirstInputs(const RobotPromptFacts& robot, const std::string& task, ExampleKind example,
                   bool or_hopper) {
  Inputs in;
  in.robot = robot.identity;
  in.task = task;
  in.environment_description = robot.description;
  in.example_code = ShippedExampleCode(robot.name, example, or_hopper);
  return in;
}

// The module's messages with the inputs of the loop's first iteration
Result<std::vector<ChatMessage>> FirstPrompt(const PromptLibrary& prompts, LlmModule module,
                                             const RobotPromptFacts& robot,
                                             const std::string& task) {
  if (module == LlmModule::kEe)
    return BuildEeMessages(prompts,
                           EeInputs{robot.identity, task, robot.mjcf, robot.description, {}});
  if (module == LlmModule::kRfg)
    return BuildRfgMessages(prompts, FirstInputs<RfgInputs>(robot, task, ExampleKind::kReward,
                                                            /*or_hopper=*/true));
  if (module == LlmModule::kEfg)
    return BuildEfgMessages(prompts, FirstInputs<EfgInputs>(robot, task, ExampleKind::kEvaluation,
                                                            /*or_hopper=*/true));
  // as the loop's PE: the robot's own example reward only
  if (module == LlmModule::kPe)
    return BuildPeMessages(prompts, FirstInputs<PeInputs>(robot, task, ExampleKind::kReward,
                                                          /*or_hopper=*/false));
  return MakeError(std::string("module '") + LlmModuleName(module) +
                   "' has no prompt: use ee, rfg, efg or pe");
}

void RenderPrompt(LlmCommandState& st, CommandContext& context) {
  auto settings = ResolveLlmOptions(st.overrides);
  if (!settings.ok()) {
    std::fprintf(stderr, "aro llm render-prompt: %s\n", settings.error().c_str());
    context.exit_code = 2;
    return;
  }
  auto robot = FactsFor(st.robot);
  if (!robot.ok()) {
    std::fprintf(stderr, "aro llm render-prompt: %s\n", robot.error().c_str());
    context.exit_code = 2;
    return;
  }
  PromptLibrary prompts(settings->prompt_dir);
  // the module word is parsed once, here at the command line
  const std::optional<LlmModule> module = ParseLlmModule(st.module);
  if (!module) {
    std::fprintf(stderr, "aro llm render-prompt: unknown module '%s': use ee, rfg, efg or pe\n",
                 st.module.c_str());
    context.exit_code = 2;
    return;
  }
  auto messages = FirstPrompt(prompts, *module, *robot, st.task);
  if (!messages.ok()) {
    std::fprintf(stderr, "aro llm render-prompt: %s\n", messages.error().c_str());
    context.exit_code = 2;
    return;
  }
  for (const ChatMessage& m : messages.value())
    std::printf("===== %s =====\n%s\n", m.role.c_str(), m.text.c_str());
  if (!st.ask) return;
  auto provider = MakeProvider(settings.value());
  if (!provider.ok()) {
    std::fprintf(stderr, "aro llm render-prompt: %s\n", provider.error().c_str());
    context.exit_code = 2;
    return;
  }
  ChatOptions options;
  options.tag.module = *module;
  auto reply = provider.value()->Chat(messages.value(), options);
  if (!reply.ok()) {
    std::fprintf(stderr, "aro llm render-prompt: %s\n", reply.error().c_str());
    context.exit_code = 1;
    return;
  }
  std::printf("===== reply (%s, %.2f s) =====\n%s\n", reply->model.c_str(), reply->latency_s,
              reply->text.c_str());
}

void Interpret(LlmCommandState& st, CommandContext& context) {
  // the robot as `aro run` takes it, named as the loop names it
  auto spec = FindRobot(st.robot);
  if (!spec) {
    std::fprintf(stderr, "aro llm interpret: %s\n", spec.error().c_str());
    context.exit_code = 2;
    return;
  }
  const std::string robot = RobotIdentity(*spec);
  auto task = InterpretTask(st.task, robot);
  if (!task.ok()) {
    std::fprintf(stderr, "%s\n", task.error().c_str());
    context.exit_code = 1;
    return;
  }
  TaskTargets t = TargetsFor(task.value(), robot);
  std::printf("understood: %s\n", task->understood.c_str());
  if (!task->note.empty()) std::printf("note: %s\n", task->note.c_str());
  if (t.speed > 0) std::printf("target speed: %g m/s\n", t.speed);
  if (t.speed_tolerance > 0) std::printf("speed tolerance: %g m/s\n", t.speed_tolerance);
  if (t.max_drift > 0) std::printf("max drift: %g m\n", t.max_drift);
  if (t.height_gain > 0) std::printf("target height gain: %g m\n", t.height_gain);
  if (t.height > 0) std::printf("target height: %g m (+- %g)\n", t.height, t.height_tolerance);
  if (t.hop_rate > 0)
    std::printf("hops: at least %g per second, each a rise of %g m above standing\n", t.hop_rate,
                t.hop_height);
  std::printf("must not fall: %s\n", t.must_not_fall ? "yes" : "no");
}

void SetUp(CLI::App& root, CommandContext& context) {
  auto* llm = GetOrAddGroup(root, "llm", "LLM endpoints, prompts and the offline rules provider");
  auto st = std::make_shared<LlmCommandState>();

  auto* ping = llm->add_subcommand("ping", "Send a one-line chat to the configured LLM and "
                                           "report the reply, model and latency");
  AddLlmOptions(ping, &st->overrides);
  ping->add_option("--message", st->message, "The message to send");
  ping->add_flag("--stream", st->stream, "Stream the reply (server-sent events)");
  ping->callback([st, &context] { Ping(*st, context); });

  auto* render = llm->add_subcommand("render-prompt", "Print a module's rendered prompt "
                                                      "(optionally send it with --ask)");
  AddLlmOptions(render, &st->overrides);
  render->add_option("module", st->module, "ee, rfg, efg or pe")->required();
  render->add_option("--robot", st->robot, "Registered robot name or MJCF file");
  render->add_option("--task", st->task, "Task sentence");
  render->add_flag("--ask", st->ask, "Send the prompt to the configured provider");
  render->callback([st, &context] { RenderPrompt(*st, context); });

  auto* interpret = llm->add_subcommand("interpret", "Show how the offline rules provider "
                                                     "reads a task sentence");
  interpret->add_option("--robot", st->robot, "Registered robot name or MJCF file");
  interpret->add_option("task", st->task, "Task sentence")->required();
  interpret->callback([st, &context] { Interpret(*st, context); });
}

ARO_REGISTER_COMMAND(60, SetUp);

}  // namespace
}  // namespace aro
