// The transcript: every LLM exchange of a run, appended to transcript.jsonl
// (one JSON object per line, written with AppendLine: O_APPEND + fsync), and
// the replay provider that serves a recorded run's replies again.
//
// Line format (docs/llm.md):
//   {"time": "2024-05-01T12:00:00Z", "module": "rfg", "iteration": 1,
//    "candidate": 0, "attempt": 0, "turn": 0, "provider": "openai",
//    "model": "gpt-4o", "messages": [{"role": "system", "content": "..."},
//    {"role": "user", "content": "...", "images": [{"bytes": 1234,
//    "fnv1a": "..."}]}], "reply": "...", "usage": {"prompt_tokens": 1,
//    "completion_tokens": 2, "cost_usd": 0.0}, "latency_s": 1.5,
//    "error": "..." (only for failed calls; then "reply" is ""),
//    "choice": 1 (only for a later choice of an n request: its usage is in
//    choice 0's entry)}
// Images are recorded by size and hash, not content.
#ifndef ARO_CORE_LLM_TRANSCRIPT_H_
#define ARO_CORE_LLM_TRANSCRIPT_H_

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/result.h"
#include "core/llm/provider.h"
#include "core/llm/usage_meter.h"

namespace aro {

struct TranscriptEntry {
  std::string time;
  RequestTag tag;
  std::string provider, model;
  nlohmann::json messages = nlohmann::json::array();
  std::string reply;
  int prompt_tokens = 0, completion_tokens = 0;
  double cost_usd = 0;
  double latency_s = 0;
  std::string error;
  int choice = 0;  // ChatReply::choice (written only when not 0)
};

nlohmann::json MessagesToJson(const std::vector<ChatMessage>& messages);
nlohmann::json EntryToJson(const TranscriptEntry& entry);
Result<TranscriptEntry> EntryFromJson(const nlohmann::json& j);

// Appends entries; several threads may Append at once.
class TranscriptWriter {
 public:
  explicit TranscriptWriter(std::string path) : path_(std::move(path)) {}
  const std::string& path() const { return path_; }
  Status Append(const TranscriptEntry& entry);

 private:
  std::mutex mutex_;
  std::string path_;
};

// Every entry in file order; a torn last line (a kill during the write) is
// skipped with a warning, any other bad line is an error naming its number.
Result<std::vector<TranscriptEntry>> ReadTranscript(const std::string& path);

// Serves recorded replies matched by (module, iteration, candidate, attempt,
// turn); the last recorded success wins. A request whose messages differ from
// the recorded ones is served anyway, with a warning.
class ReplayProvider : public LlmProvider {
 public:
  static Result<std::unique_ptr<ReplayProvider>> Open(const std::string& path);
  std::string name() const override { return "replay"; }
  std::string model() const override { return model_; }
  Result<ChatReply> Chat(const std::vector<ChatMessage>& messages,
                         const ChatOptions& options) override;
  int prompt_mismatches() const { return mismatches_; }

 private:
  using Key = std::tuple<LlmModule, int, int, int, int>;
  std::string path_;
  std::string model_ = "replay";
  std::map<Key, TranscriptEntry> entries_;
  std::mutex mutex_;
  int mismatches_ = 0;
};

// Wraps a provider: every call (success or failure) goes to the transcript
// and successful ones to the usage meter. Either may be null.
class RecordingProvider : public LlmProvider {
 public:
  RecordingProvider(LlmProvider* inner, TranscriptWriter* transcript, UsageMeter* meter)
      : inner_(inner), transcript_(transcript), meter_(meter) {}
  // Called (on the calling thread) when an exchange could not be appended
  // to the transcript; without one, a warning is logged. The loop stops the
  // run on it: a reply that was paid for and not kept is lost data.
  void SetRecordFailureHandler(std::function<void(const Status&)> on_failure) {
    on_failure_ = std::move(on_failure);
  }
  std::string name() const override { return inner_->name(); }
  std::string model() const override { return inner_->model(); }
  Result<ChatReply> Chat(const std::vector<ChatMessage>& messages,
                         const ChatOptions& options) override;
  // the inner provider's choices, each recorded as its own tag's exchange
  std::vector<Result<ChatReply>> ChatChoices(const std::vector<ChatMessage>& messages,
                                             const ChatOptions& options, int n) override;
  // the inner provider's (nothing is recorded)
  Status CheckTask(const std::string& robot, const std::string& task) override {
    return inner_->CheckTask(robot, task);
  }

 private:
  void Record(const std::vector<ChatMessage>& messages, const RequestTag& tag,
              const Result<ChatReply>& reply);
  LlmProvider* inner_;
  TranscriptWriter* transcript_;
  UsageMeter* meter_;
  std::function<void(const Status&)> on_failure_;
};

// "rfg iteration 1 candidate 0 attempt 0 turn 0"
std::string DescribeTag(const RequestTag& tag);

}  // namespace aro

#endif  // ARO_CORE_LLM_TRANSCRIPT_H_
