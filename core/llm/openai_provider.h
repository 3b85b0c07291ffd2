// OpenAiProvider: any OpenAI-compatible /v1/chat/completions endpoint
// (OpenAI, Ollama, vLLM, llama.cpp's server, LM Studio), chosen by base URL.
// libcurl is hidden behind a pimpl. The API key is read from the environment
// variable named in the settings and never written anywhere: not in logs,
// transcripts or error messages (server messages are scrubbed of it).
//
// Threads: Chat() and ChatChoices() may be called from several threads at once (each call uses
// its own curl handle).
#ifndef ARO_CORE_LLM_OPENAI_PROVIDER_H_
#define ARO_CORE_LLM_OPENAI_PROVIDER_H_

#include <memory>
#include <string>

#include "core/common/text.h"
#include "core/llm/provider.h"
#include "core/llm/settings.h"

namespace aro {

class OpenAiProvider : public LlmProvider {
 public:
  explicit OpenAiProvider(const LlmSettings& settings);
  ~OpenAiProvider() override;
  std::string name() const override { return "openai"; }
  std::string model() const override;
  // A request with images that the server rejects (400) is sent again
  // without them, and later requests of this provider go without images.
  Result<ChatReply> Chat(const std::vector<ChatMessage>& messages,
                         const ChatOptions& options) override;
  // One request with "n": n (never streamed). A server that rejects it
  // (400) or answers with fewer choices gets one request per missing choice,
  // and later calls of this provider ask once per choice (a warning says so,
  // once). Messages with images go once per choice (Chat's image fallback).
  std::vector<Result<ChatReply>> ChatChoices(const std::vector<ChatMessage>& messages,
                                             const ChatOptions& options, int n) override;
  // the full endpoint URL, e.g. http://127.0.0.1:11434/v1/chat/completions
  std::string endpoint() const;

 private:
  // one request with retries, as the messages are
  Result<ChatReply> ChatOnce(const std::vector<ChatMessage>& messages, const ChatOptions& options);
  // one request with retries for n choices (a stream only for n 1)
  Result<std::vector<ChatReply>> Request(const std::vector<ChatMessage>& messages,
                                         const ChatOptions& options, int n);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Replaces every occurrence of `secret` (and anything shaped like an OpenAI
// key, "sk-...") in `text` by "[redacted]".
std::string RedactSecret(const std::string& text, const std::string& secret);

}  // namespace aro

#endif  // ARO_CORE_LLM_OPENAI_PROVIDER_H_
