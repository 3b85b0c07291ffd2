#include "core/protocol/smoke_messages.h"

#include "core/common/overloaded.h"
#include "core/protocol/json_fields.h"

namespace aro {
namespace {

using json = nlohmann::json;

constexpr const char* kResultKeys[] = {"type", "ok", "stage", "message"};

}  // namespace

json SmokeRequest::ToJson() const {
  json j = {{"kind", kind},
            {"robot", robot},
            {"library", library},
            {"steps", steps},
            {"episodes", episodes},
            {"seed", seed},
            {"reward_call_ms", reward_call_ms},
            {"eval_call_ms", eval_call_ms},
            {"episode_files", episode_files}};
  if (unsandboxed) j["unsandboxed"] = true;
  return j;
}

SmokeRequest SmokeRequest::FromJson(const json& j) {
  SmokeRequest r;
  Get(j, "kind", &r.kind);
  Get(j, "robot", &r.robot);
  Get(j, "library", &r.library);
  Get(j, "steps", &r.steps);
  Get(j, "episodes", &r.episodes);
  Get(j, "seed", &r.seed);
  Get(j, "reward_call_ms", &r.reward_call_ms);
  Get(j, "eval_call_ms", &r.eval_call_ms);
  Get(j, "episode_files", &r.episode_files);
  Get(j, "unsandboxed", &r.unsandboxed);
  return r;
}

json SmokeMessageToJson(const SmokeMessage& message) {
  return std::visit(
      Overloaded{
          [](const SmokeSandboxMessage& m) -> json {
            return {{"type", "sandbox"}, {"layers", m.layers}};
          },
          [](const SmokeLoadedMessage&) -> json {
            return {{"type", "loaded"}};
          },
          [](const SmokeReadyMessage& m) -> json {
            return {{"type", "ready"}, {"ok", m.ok}, {"layers", m.layers}};
          },
          [](const SmokeResultMessage& m) -> json {
            json j = m.measured.is_object() ? m.measured : json::object();
            j["type"] = "result";
            j["ok"] = m.ok;
            j["stage"] = m.stage;
            j["message"] = m.message;
            return j;
          },
          [](const ViolationMessage& m) -> json {
            return {{"type", "violation"}, {"syscall", m.syscall}, {"message", m.message}};
          },
          [](const TextMessage& m) -> json {
            return {{"type", "text"}, {"text", m.text}};
          },
      },
      message);
}

Result<SmokeMessage> SmokeMessageFromJson(const json& j) {
  if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
    return MakeError("a smoke message without a type: " + j.dump());
  const std::string type = j["type"].get<std::string>();
  if (type == "sandbox") return SmokeMessage(SmokeSandboxMessage{j.value("layers", json())});
  if (type == "loaded") return SmokeMessage(SmokeLoadedMessage{});
  if (type == "ready") {
    SmokeReadyMessage m;
    Get(j, "ok", &m.ok);
    m.layers = j.value("layers", json());
    return SmokeMessage(m);
  }
  if (type == "result") {
    SmokeResultMessage m;
    Get(j, "ok", &m.ok);
    Get(j, "stage", &m.stage);
    Get(j, "message", &m.message);
    m.measured = j;
    for (const char* key : kResultKeys) m.measured.erase(key);
    return SmokeMessage(m);
  }
  if (auto v = ParseViolation(j)) return SmokeMessage(*v);
  if (type == "text") return SmokeMessage(TextMessage{j.value("text", "")});
  return MakeError("unknown smoke message type \"" + type + "\"");
}

std::optional<ViolationMessage> ParseViolation(const json& j) {
  if (!j.is_object() || j.value("type", json()) != "violation") return std::nullopt;
  ViolationMessage v;
  Get(j, "syscall", &v.syscall);
  Get(j, "message", &v.message);
  return v;
}

}  // namespace aro
