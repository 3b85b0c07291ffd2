// The LLM provider interface: one chat call in, one reply out. Everything the
// ARO modules (EE, RFG, EFG, PE) send goes through this seam, so the offline
// rules provider, an OpenAI-compatible endpoint and the replay of a recorded
// transcript are interchangeable. This header includes neither libcurl nor
// LibTorch.
//
// Threads: a provider may be called from one thread at a time per instance
// unless its header says otherwise; CancelToken::Cancel() may be called from
// any thread while a call is in flight.
#ifndef ARO_CORE_LLM_PROVIDER_H_
#define ARO_CORE_LLM_PROVIDER_H_

#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/result.h"

namespace aro {

struct ChatMessage {
  std::string role;  // "system", "user" or "assistant"
  std::string text;
  // PNG files (raw bytes), sent as base64 data URLs (OpenAI image_url parts)
  std::vector<std::string> png_images;
};

// Which exchange of a run a request belongs to. The transcript records it and
// the replay provider matches on (module, iteration, candidate, attempt,
// turn). `turn` is 0 for the first request and 1 for the follow-up that asks
// again after a reply could not be parsed.
// The module a request is for: the four ARO modules, and a connection check.
enum class LlmModule { kEe, kRfg, kEfg, kPe, kPing };
// "ee", "rfg", "efg", "pe", "ping": the one spelling in transcripts,
// events, prompts' "Module:" line and the command line
const char* LlmModuleName(LlmModule module);
// nullopt for any other word (callers say which ones they know)
std::optional<LlmModule> ParseLlmModule(std::string_view name);

struct RequestTag {
  LlmModule module = LlmModule::kPing;
  int iteration = 0;
  int candidate = 0;
  int attempt = 0;
  int turn = 0;
};

// Set from any thread; a call in flight notices within about 100 ms and
// returns an error "cancelled".
class CancelToken {
 public:
  void Cancel() { cancelled_.store(true); }
  void Reset() { cancelled_.store(false); }
  bool cancelled() const { return cancelled_.load(); }

 private:
  std::atomic<bool> cancelled_{false};
};

struct ChatOptions {
  RequestTag tag;
  // unset: the provider's configured value
  std::optional<double> temperature;
  std::optional<int> max_tokens;
  // called with each piece of text as it streams in (on the calling thread);
  // when set, the OpenAI provider requests a server-sent-event stream
  std::function<void(const std::string& delta)> on_delta;
  const CancelToken* cancel = nullptr;
};

struct ChatReply {
  std::string text;
  int prompt_tokens = 0;
  int completion_tokens = 0;
  double latency_s = 0;
  std::string model;
  // its index among the replies of one request (ChatChoices with n > 1); the
  // request's usage is in choice 0's tokens, so a later choice carries none
  int choice = 0;
};

// The tag of choice i of a ChatChoices call: the next candidates in turn.
inline RequestTag ChoiceTag(RequestTag tag, int i) {
  tag.candidate += i;
  return tag;
}

class LlmProvider {
 public:
  virtual ~LlmProvider() = default;
  // "rules", "openai" or "replay"
  virtual std::string name() const = 0;
  // the model that answers ("rules-v1" for the offline provider)
  virtual std::string model() const = 0;
  virtual Result<ChatReply> Chat(const std::vector<ChatMessage>& messages,
                                 const ChatOptions& options) = 0;
  // `n` replies to the same messages, one result per choice: choice i answers
  // as ChoiceTag(options.tag, i), so a transcript records, and a replay
  // serves, each as its own candidate's exchange. The replies are not
  // streamed (on_delta is not called; a caller shows each whole reply). The
  // default asks Chat once per choice; a provider that can ask for n choices
  // in one request pays the prompt once. Same threads as Chat.
  virtual std::vector<Result<ChatReply>> ChatChoices(const std::vector<ChatMessage>& messages,
                                                     const ChatOptions& options, int n) {
    ChatOptions one = options;
    one.on_delta = nullptr;
    std::vector<Result<ChatReply>> replies;
    for (int i = 0; i < n; ++i) {
      one.tag = ChoiceTag(options.tag, i);
      replies.push_back(Chat(messages, one));
    }
    return replies;
  }
  // Whether the provider can work on `task` for `robot` (a registry name or
  // an MJCF path, as RobotIdentity gives), asked before a run folder is
  // created: an error whose message a user can act on when it certainly
  // cannot. A language model reads any sentence, hence the default. Same
  // threads as Chat.
  virtual Status CheckTask(const std::string& /*robot*/, const std::string& /*task*/) {
    return Status::Ok();
  }
};

}  // namespace aro

#endif  // ARO_CORE_LLM_PROVIDER_H_
