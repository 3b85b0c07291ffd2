// The smoke test's child (`aro worker smoke REQUEST`, core/codegen/smoke.h)
// and the sandbox's violation notice, as types: the request the parent
// sends, and the lines the child answers with, one JSON object each.
//
//   sandbox    the sandbox layers it runs under          first
//   loaded     the library loaded                        (a crash after it is a run failure)
//   result     ok, stage, message, and what it measured  the last message
//   ready      `aro worker ping`: the sandbox came up     the start-up probe
//   violation  the sandbox's seccomp handler: what the code tried
//
// Any worker's channel may carry a violation line; Worker reads it with
// ParseViolation. The seccomp handler writes it without allocating
// (core/codegen/sandbox.cc), with the keys ToJson writes; a protocol test
// parses that line.
#ifndef ARO_CORE_PROTOCOL_SMOKE_MESSAGES_H_
#define ARO_CORE_PROTOCOL_SMOKE_MESSAGES_H_

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "core/common/result.h"
#include "core/protocol/worker_messages.h"

namespace aro {

struct SmokeRequest {
  std::string kind;     // "reward" | "eval" (CodeKindName; the child parses it)
  std::string robot;    // RobotIdentity
  std::string library;  // absolute path of the compiled candidate
  int steps = 300;      // reward: env steps; eval: max steps per episode
  int episodes = 2;     // eval: recorded random episodes
  uint64_t seed = 1;
  double reward_call_ms = 100;
  double eval_call_ms = 2000;
  std::vector<std::string> episode_files;  // eval: recorded episodes to use as well
  bool unsandboxed = false;                // the caller's explicit choice: trust the library
  nlohmann::json ToJson() const;
  static SmokeRequest FromJson(const nlohmann::json& j);
};

struct SmokeSandboxMessage {
  nlohmann::json layers;  // SandboxStatus::ToJson
};

struct SmokeLoadedMessage {};

struct SmokeReadyMessage {
  bool ok = false;
  nlohmann::json layers;
};

// The outcome, for the LLM (stage and message) and for people: `measured`
// holds what the run measured (steps, episodes, terms or metrics with their
// mean/min/max, call times), kept in check.json's "run" beside these keys.
struct SmokeResultMessage {
  bool ok = false;
  std::string stage;  // "ok", or the stage that failed ("load", "run")
  std::string message;
  nlohmann::json measured = nlohmann::json::object();
};

struct ViolationMessage {
  std::string syscall;
  std::string message;
};

using SmokeMessage = std::variant<SmokeSandboxMessage, SmokeLoadedMessage, SmokeReadyMessage,
                                  SmokeResultMessage, ViolationMessage, TextMessage>;

nlohmann::json SmokeMessageToJson(const SmokeMessage& message);
// The one parser of the smoke channel's lines: an error names an unknown type.
Result<SmokeMessage> SmokeMessageFromJson(const nlohmann::json& json);
// A sandbox violation notice, on any worker's channel.
std::optional<ViolationMessage> ParseViolation(const nlohmann::json& json);

}  // namespace aro

#endif  // ARO_CORE_PROTOCOL_SMOKE_MESSAGES_H_
