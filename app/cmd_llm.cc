// aro llm ping | render-prompt | interpret: check an endpoint, show what a
// module's prompt looks like, and what the rules provider makes of a task.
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
  options.tag.module = "ping";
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

void RenderPrompt(LlmCommandState& st, CommandContext& context) {
  auto settings = ResolveLlmOptions(st.overrides);
  if (!settings.ok()) {
    std::fprintf(stderr, "aro llm render-prompt: %s\n", settings.error().c_str());
    context.exit_code = 2;
    return;
  }
  PromptLibrary prompts(settings->prompt_dir);
  Result<std::vector<ChatMessage>> messages = MakeError("unknown module '" + st.module +
                                                        "': use ee, rfg, efg or pe");
  if (st.module == "ee") {
    EeInputs in{st.robot, st.task, "", "", {}};
    messages = BuildEeMessages(prompts, in);
  } else if (st.module == "rfg") {
    RfgInputs in;
    in.robot = st.robot;
    in.task = st.task;
    messages = BuildRfgMessages(prompts, in);
  } else if (st.module == "efg") {
    EfgInputs in;
    in.robot = st.robot;
    in.task = st.task;
    messages = BuildEfgMessages(prompts, in);
  } else if (st.module == "pe") {
    PeInputs in;
    in.robot = st.robot;
    in.task = st.task;
    messages = BuildPeMessages(prompts, in);
  }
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
  options.tag.module = st.module;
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
  auto task = InterpretTask(st.task, st.robot);
  if (!task.ok()) {
    std::fprintf(stderr, "%s\n", task.error().c_str());
    context.exit_code = 1;
    return;
  }
  TaskTargets t = TargetsFor(task.value(), st.robot);
  std::printf("understood: %s\n", task->understood.c_str());
  if (t.speed > 0) std::printf("target speed: %g m/s\n", t.speed);
  if (t.speed_tolerance > 0) std::printf("speed tolerance: %g m/s\n", t.speed_tolerance);
  if (t.max_drift > 0) std::printf("max drift: %g m\n", t.max_drift);
  if (t.height_gain > 0) std::printf("target height gain: %g m\n", t.height_gain);
  if (t.height > 0) std::printf("target height: %g m (+- %g)\n", t.height, t.height_tolerance);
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
  render->add_option("--robot", st->robot, "Robot name");
  render->add_option("--task", st->task, "Task sentence");
  render->add_flag("--ask", st->ask, "Send the prompt to the configured provider");
  render->callback([st, &context] { RenderPrompt(*st, context); });

  auto* interpret = llm->add_subcommand("interpret", "Show how the offline rules provider "
                                                     "reads a task sentence");
  interpret->add_option("--robot", st->robot, "Robot name");
  interpret->add_option("task", st->task, "Task sentence")->required();
  interpret->callback([st, &context] { Interpret(*st, context); });
}

ARO_REGISTER_COMMAND(60, SetUp);

}  // namespace
}  // namespace aro
