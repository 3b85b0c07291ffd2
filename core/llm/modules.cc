#include "core/llm/modules.h"

#include <fmt/format.h>

namespace aro {
namespace {

ChatOptions Options(const ModuleCall& call, LlmModule module, int turn) {
  ChatOptions o;
  o.tag = call.tag;
  o.tag.module = module;
  o.tag.turn = turn;
  o.on_delta = call.on_delta;
  o.cancel = call.cancel;
  o.temperature = call.temperature;
  o.max_tokens = call.max_tokens;
  return o;
}

// parse the reply to turn 0, and on failure one follow-up naming the problem
template <typename T, typename Parse, typename FollowUp>
Result<std::pair<T, int>> ParseOrFollowUp(const ModuleCall& call, LlmModule module,
                                          std::vector<ChatMessage> messages,
                                          const Result<ChatReply>& reply, Parse parse,
                                          FollowUp follow_up, std::string* reply_text) {
  if (!reply.ok())
    return MakeError(fmt::format("{}: {}", LlmModuleName(module), reply.error()), reply.code());
  Result<T> parsed = parse(reply->text);
  if (parsed.ok()) {
    *reply_text = reply->text;
    return std::make_pair(std::move(parsed.value()), 1);
  }
  std::string problem = parsed.error();
  messages.push_back({"assistant", reply->text, {}});
  messages.push_back({"user", follow_up(problem), {}});
  auto second = call.provider->Chat(messages, Options(call, module, 1));
  if (!second.ok())
    return MakeError(fmt::format("{} (follow-up): {}", LlmModuleName(module), second.error()),
                     second.code());
  Result<T> again = parse(second->text);
  if (!again.ok())
    return MakeError(fmt::format("{}: the reply could not be used ({}), nor the reply to "
                                 "the follow-up ({})",
                                 LlmModuleName(module), problem, again.error()),
                     ErrorCode::kUnusableReply);
  *reply_text = second->text;
  return std::make_pair(std::move(again.value()), 2);
}

// chat, parse, and on failure one follow-up naming the problem
template <typename T, typename Parse, typename FollowUp>
Result<std::pair<T, int>> ChatParsed(const ModuleCall& call, LlmModule module,
                                     std::vector<ChatMessage> messages, Parse parse,
                                     FollowUp follow_up, std::string* reply_text) {
  if (call.provider == nullptr)
    return MakeError(fmt::format("{}: no LLM provider configured", LlmModuleName(module)));
  auto reply = call.provider->Chat(messages, Options(call, module, 0));
  return ParseOrFollowUp<T>(call, module, std::move(messages), reply, parse, follow_up, reply_text);
}

Result<CodeResult> ToCodeResult(Result<std::pair<ExtractedCode, int>> result, std::string reply) {
  if (!result.ok()) return MakeError(result.error(), result.code());
  CodeResult out;
  out.code = result->first.code;
  out.notes = result->first.notes;
  out.turns = result->second;
  out.reply = std::move(reply);
  return out;
}

Result<CodeResult> RunCode(const ModuleCall& call, LlmModule module,
                           Result<std::vector<ChatMessage>> messages, const std::string& function) {
  if (!messages.ok())
    return MakeError(fmt::format("{}: {}", LlmModuleName(module), messages.error()));
  std::string reply;
  auto result = ChatParsed<ExtractedCode>(
      call, module, std::move(messages.value()),
      [&](const std::string& text) { return ExtractCode(text, function); },
      [&](const std::string& problem) { return CodeFollowUp(problem, function); }, &reply);
  return ToCodeResult(std::move(result), reply);
}

}  // namespace

Result<std::string> RunEe(const ModuleCall& call, const EeInputs& inputs) {
  auto messages = BuildEeMessages(*call.prompts, inputs);
  if (!messages.ok()) return MakeError("ee: " + messages.error());
  std::string reply;
  auto result = ChatParsed<std::string>(
      call, LlmModule::kEe, std::move(messages.value()), ParseDescription,
      [](const std::string& problem) {
        return "Your previous reply could not be used: " + problem +
               ". Reply with the environment description as plain text.";
      },
      &reply);
  if (!result.ok()) return MakeError(result.error(), result.code());
  return result->first;
}

Result<CodeResult> RunRfg(const ModuleCall& call, const RfgInputs& inputs) {
  return RunCode(call, LlmModule::kRfg, BuildRfgMessages(*call.prompts, inputs), kRewardFunction);
}

std::vector<Result<CodeResult>> RunRfgChoices(const std::vector<ModuleCall>& calls,
                                              const RfgInputs& inputs) {
  const int n = static_cast<int>(calls.size());
  if (n == 0) return {};
  auto messages = BuildRfgMessages(*calls[0].prompts, inputs);
  if (!messages.ok() || calls[0].provider == nullptr)
    return std::vector<Result<CodeResult>>(
        n, MakeError(messages.ok() ? "no LLM provider configured" : messages.error()));
  auto replies =
      calls[0].provider->ChatChoices(*messages, Options(calls[0], LlmModule::kRfg, 0), n);
  if (static_cast<int>(replies.size()) < n)
    replies.resize(n, MakeError("the LLM provider returned fewer choices than asked"));
  std::vector<Result<CodeResult>> out;
  for (int i = 0; i < n; ++i) {
    const ModuleCall& call = calls[i];
    // the choices are not streamed: each candidate's view gets its reply whole
    if (replies[i].ok() && call.on_delta) call.on_delta(replies[i]->text);
    std::string reply;
    auto result = ParseOrFollowUp<ExtractedCode>(
        call, LlmModule::kRfg, *messages, replies[i],
        [&](const std::string& text) { return ExtractCode(text, kRewardFunction); },
        [&](const std::string& problem) { return CodeFollowUp(problem, kRewardFunction); }, &reply);
    out.push_back(ToCodeResult(std::move(result), reply));
  }
  return out;
}

Result<CodeResult> RunEfg(const ModuleCall& call, const EfgInputs& inputs) {
  return RunCode(call, LlmModule::kEfg, BuildEfgMessages(*call.prompts, inputs), kEvaluateFunction);
}

Result<Verdict> RunPe(const ModuleCall& call, const PeInputs& inputs) {
  auto messages = BuildPeMessages(*call.prompts, inputs);
  if (!messages.ok()) return MakeError("pe: " + messages.error());
  std::string reply;
  auto result = ChatParsed<Verdict>(call, LlmModule::kPe, std::move(messages.value()), ParseVerdict,
                                    VerdictFollowUp, &reply);
  if (!result.ok()) return MakeError(result.error(), result.code());
  return result->first;
}

}  // namespace aro
