#include "core/llm/openai_provider.h"

#include <curl/curl.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <mutex>
#include <random>
#include <regex>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/common/log.h"

namespace aro {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void GlobalInitOnce() {
  static std::once_flag once;
  std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

// what one HTTP attempt produced
struct Attempt {
  CURLcode curl_code = CURLE_OK;
  std::string curl_error;
  long status = 0;
  std::string body;  // raw bytes (for errors and non-stream replies)
  double retry_after_s = -1;
  bool cancelled = false;
  bool idle_timeout = false;
  // streaming state
  bool streaming = false;
  std::string pending;  // incomplete line
  std::string text;
  bool saw_data = false;
  bool done = false;
  std::string finish_reason;
  std::string stream_error;
  int prompt_tokens = 0, completion_tokens = 0;
  std::string model;
  // callbacks
  const ChatOptions* options = nullptr;
  Clock::time_point last_byte;
  double idle_limit_s = 0;
  CURL* curl = nullptr;
};

void HandleEventLine(Attempt& a, std::string line) {
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line.rfind("data:", 0) != 0) return;  // comments, event:, id:, blank
  std::string data = line.substr(5);
  if (!data.empty() && data[0] == ' ') data.erase(0, 1);
  a.saw_data = true;
  if (data == "[DONE]") {
    a.done = true;
    return;
  }
  json event = json::parse(data, nullptr, /*allow_exceptions=*/false);
  if (event.is_discarded() || !event.is_object()) {
    if (a.stream_error.empty())
      a.stream_error = "malformed event in the stream: " + data.substr(0, 120);
    return;
  }
  if (event.contains("error")) {
    a.stream_error = "the server reported an error in the stream: " +
                     event["error"].dump().substr(0, 300);
    return;
  }
  if (event.contains("model") && event["model"].is_string())
    a.model = event["model"].get<std::string>();
  if (event.contains("usage") && event["usage"].is_object()) {
    a.prompt_tokens = event["usage"].value("prompt_tokens", a.prompt_tokens);
    a.completion_tokens =
        event["usage"].value("completion_tokens", a.completion_tokens);
  }
  if (event.contains("choices") && event["choices"].is_array() &&
      !event["choices"].empty()) {
    const json& choice = event["choices"][0];
    if (choice.contains("delta") && choice["delta"].is_object()) {
      const json& delta = choice["delta"];
      if (delta.contains("content") && delta["content"].is_string()) {
        std::string piece = delta["content"].get<std::string>();
        if (!piece.empty()) {
          a.text += piece;
          if (a.options->on_delta) a.options->on_delta(piece);
        }
      }
    }
    if (choice.contains("finish_reason") && choice["finish_reason"].is_string())
      a.finish_reason = choice["finish_reason"].get<std::string>();
  }
}

size_t WriteCallback(char* ptr, size_t size, size_t nmemb, void* user) {
  auto& a = *static_cast<Attempt*>(user);
  size_t n = size * nmemb;
  a.last_byte = Clock::now();
  a.body.append(ptr, n);
  if (a.streaming) {
    long status = 0;
    curl_easy_getinfo(a.curl, CURLINFO_RESPONSE_CODE, &status);
    if (status == 200) {
      a.pending.append(ptr, n);
      size_t start = 0, nl;
      while ((nl = a.pending.find('\n', start)) != std::string::npos) {
        HandleEventLine(a, a.pending.substr(start, nl - start));
        start = nl + 1;
      }
      a.pending.erase(0, start);
    }
  }
  return n;
}

size_t HeaderCallback(char* buffer, size_t size, size_t nitems, void* user) {
  auto& a = *static_cast<Attempt*>(user);
  size_t n = size * nitems;
  std::string line(buffer, n);
  std::string lower = line;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (lower.rfind("retry-after:", 0) == 0) {
    std::string value = line.substr(12);
    value.erase(0, value.find_first_not_of(" \t"));
    while (!value.empty() && std::isspace(static_cast<unsigned char>(value.back())))
      value.pop_back();
    char* end = nullptr;
    double seconds = std::strtod(value.c_str(), &end);
    if (end != value.c_str() && *end == '\0') {
      a.retry_after_s = std::max(0.0, seconds);
    } else {
      time_t when = curl_getdate(value.c_str(), nullptr);
      if (when > 0) a.retry_after_s = std::max(0.0, double(when - time(nullptr)));
    }
  }
  return n;
}

int ProgressCallback(void* user, curl_off_t, curl_off_t, curl_off_t, curl_off_t) {
  auto& a = *static_cast<Attempt*>(user);
  if (a.options->cancel != nullptr && a.options->cancel->cancelled()) {
    a.cancelled = true;
    return 1;
  }
  if (a.idle_limit_s > 0 && SecondsSince(a.last_byte) > a.idle_limit_s) {
    a.idle_timeout = true;
    return 1;
  }
  return 0;
}

std::string StatusName(long status) {
  switch (status) {
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 403: return "Forbidden";
    case 404: return "Not Found";
    case 408: return "Request Timeout";
    case 409: return "Conflict";
    case 429: return "Too Many Requests";
    case 500: return "Internal Server Error";
    case 502: return "Bad Gateway";
    case 503: return "Service Unavailable";
    case 504: return "Gateway Timeout";
    default: return "HTTP error";
  }
}

// the server's own message, if its body is the usual {"error": {...}}
std::string ServerMessage(const std::string& body) {
  json j = json::parse(body, nullptr, false);
  std::string message;
  if (!j.is_discarded() && j.is_object() && j.contains("error")) {
    const json& e = j["error"];
    if (e.is_string()) message = e.get<std::string>();
    else if (e.is_object() && e.contains("message") && e["message"].is_string())
      message = e["message"].get<std::string>();
  }
  if (message.empty()) message = body;
  if (message.size() > 300) message = message.substr(0, 300) + "...";
  return message;
}

// connection failures that another attempt may not repeat
bool IsTransient(CURLcode code) {
  switch (code) {
    case CURLE_COULDNT_CONNECT:
    case CURLE_COULDNT_RESOLVE_HOST:
    case CURLE_COULDNT_RESOLVE_PROXY:
    case CURLE_SEND_ERROR:
    case CURLE_RECV_ERROR:
    case CURLE_GOT_NOTHING:
    case CURLE_PARTIAL_FILE:
      return true;
    default:
      return false;
  }
}

Error Cancelled() { return MakeError("LLM request cancelled", ErrorCode::kCancelled); }

// Waits `seconds`, polling the token; false when cancelled meanwhile.
bool SleepUnlessCancelled(double seconds, const CancelToken* cancel) {
  auto until = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < until) {
    if (cancel != nullptr && cancel->cancelled()) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

}  // namespace

std::string RedactSecret(const std::string& text, const std::string& secret) {
  std::string out = text;
  if (secret.size() >= 4) {
    size_t pos = 0;
    while ((pos = out.find(secret, pos)) != std::string::npos) {
      out.replace(pos, secret.size(), "[redacted]");
      pos += 10;
    }
  }
  static const std::regex kKeyShape("sk-[A-Za-z0-9_\\-\\*]{6,}");
  return std::regex_replace(out, kKeyShape, "[redacted]");
}

struct OpenAiProvider::Impl {
  LlmSettings settings;
  std::string endpoint;
  // a server that rejected a request with images: later requests go without
  std::atomic<bool> images_refused{false};
  // a server that refused `n` or answered it with fewer choices: later
  // ChatChoices calls ask once per choice
  std::atomic<bool> n_refused{false};
  std::mt19937_64 rng{std::random_device{}()};
  std::mutex rng_mutex;

  std::string Key() const {
    const char* key = std::getenv(settings.api_key_env.c_str());
    return key != nullptr ? std::string(key) : std::string();
  }

  json Body(const std::vector<ChatMessage>& messages, const ChatOptions& options, bool stream,
            int n) const {
    json msgs = json::array();
    for (const ChatMessage& m : messages) {
      if (m.png_images.empty()) {
        msgs.push_back({{"role", m.role}, {"content", m.text}});
        continue;
      }
      json parts = json::array();
      parts.push_back({{"type", "text"}, {"text", m.text}});
      for (const std::string& png : m.png_images)
        parts.push_back({{"type", "image_url"},
                         {"image_url",
                          {{"url", "data:image/png;base64," + Base64Encode(png)}}}});
      msgs.push_back({{"role", m.role}, {"content", parts}});
    }
    json body = {{"model", settings.model},
                 {"messages", msgs},
                 {"temperature", options.temperature.value_or(settings.temperature)},
                 {"max_tokens", options.max_tokens.value_or(settings.max_tokens)},
                 {"stream", stream}};
    if (stream && settings.stream_usage)
      body["stream_options"] = {{"include_usage", true}};
    if (n > 1) body["n"] = n;
    return body;
  }

  Attempt Perform(const std::string& body, const ChatOptions& options,
                  bool stream, const std::string& key) {
    Attempt a;
    a.options = &options;
    a.streaming = stream;
    a.last_byte = Clock::now();
    CURL* curl = curl_easy_init();
    a.curl = curl;
    char error_buffer[CURL_ERROR_SIZE] = {0};
    curl_slist* headers = nullptr;
    headers = curl_slist_append(headers, "Content-Type: application/json");
    headers = curl_slist_append(headers, stream ? "Accept: text/event-stream"
                                                : "Accept: application/json");
    std::string auth;
    if (!key.empty()) {
      auth = "Authorization: Bearer " + key;
      headers = curl_slist_append(headers, auth.c_str());
    }
    long timeout_ms = std::max(1L, long(settings.timeout_s * 1000));
    curl_easy_setopt(curl, CURLOPT_URL, endpoint.c_str());
    curl_easy_setopt(curl, CURLOPT_HTTPHEADER, headers);
    curl_easy_setopt(curl, CURLOPT_POST, 1L);
    curl_easy_setopt(curl, CURLOPT_POSTFIELDS, body.data());
    curl_easy_setopt(curl, CURLOPT_POSTFIELDSIZE_LARGE, curl_off_t(body.size()));
    curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, WriteCallback);
    curl_easy_setopt(curl, CURLOPT_WRITEDATA, &a);
    curl_easy_setopt(curl, CURLOPT_HEADERFUNCTION, HeaderCallback);
    curl_easy_setopt(curl, CURLOPT_HEADERDATA, &a);
    curl_easy_setopt(curl, CURLOPT_NOPROGRESS, 0L);
    curl_easy_setopt(curl, CURLOPT_XFERINFOFUNCTION, ProgressCallback);
    curl_easy_setopt(curl, CURLOPT_XFERINFODATA, &a);
    curl_easy_setopt(curl, CURLOPT_ERRORBUFFER, error_buffer);
    curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);
    curl_easy_setopt(curl, CURLOPT_CONNECTTIMEOUT_MS, std::min(timeout_ms, 30000L));
    if (stream) {
      // a stream may legitimately run long; what must not happen is silence
      a.idle_limit_s = settings.timeout_s;
    } else {
      curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, timeout_ms);
    }
    curl_easy_setopt(curl, CURLOPT_USERAGENT, "aro-workbench/0.1");
    a.curl_code = curl_easy_perform(curl);
    a.curl_error = error_buffer[0] ? error_buffer : curl_easy_strerror(a.curl_code);
    curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &a.status);
    if (stream && !a.pending.empty() && a.status == 200) {
      HandleEventLine(a, a.pending);
      a.pending.clear();
    }
    curl_slist_free_all(headers);
    // the header list held the key; wipe our copy
    std::fill(auth.begin(), auth.end(), '\0');
    curl_easy_cleanup(curl);
    return a;
  }

  // the message for an HTTP status that no retry will change (not 200)
  std::string StatusError(const Attempt& a, const std::string& key) const {
    const LlmSettings& s = settings;
    if (a.status == 401) {
      std::string why = key.empty()
                            ? fmt::format(
                                  "the server requires an API key (401): set {} "
                                  "(or --api-key-env VAR)",
                                  s.api_key_env)
                            : fmt::format("API key rejected (401): check {}", s.api_key_env);
      return why + " [server: " + ServerMessage(a.body) + "]";
    }
    if (a.status == 403)
      return fmt::format(
          "access denied (403) for model '{}': check that the key in {} may use "
          "it [server: {}]",
          s.model, s.api_key_env, ServerMessage(a.body));
    if (a.status == 404)
      return fmt::format(
          "not found (404) at {}: check --base-url (most servers want it to "
          "end in /v1) and --model '{}' [server: {}]",
          endpoint, s.model, ServerMessage(a.body));
    if (a.status == 400)
      return fmt::format("request rejected (400) by {}: {}", endpoint, ServerMessage(a.body));
    return fmt::format("unexpected HTTP status {} from {}: {}", a.status, endpoint,
                       ServerMessage(a.body));
  }

  // the reply of a complete stream
  ChatReply StreamedReply(const Attempt& a, const ChatOptions& options,
                          Clock::time_point t0) const {
    ChatReply reply;
    reply.model = settings.model;
    reply.text = a.text;
    reply.prompt_tokens = a.prompt_tokens;
    reply.completion_tokens = a.completion_tokens;
    if (!a.model.empty()) reply.model = a.model;
    if (a.finish_reason == "length")
      spdlog::warn("LLM reply hit max_tokens ({}); it may be cut off",
                   options.max_tokens.value_or(settings.max_tokens));
    reply.latency_s = SecondsSince(t0);
    return reply;
  }

  // The replies of a plain (non-stream) completion, one per usable choice in
  // the server's order, or why there is none. The request's usage goes with
  // the first; a choice without text is left out (an n request asks again
  // for what is missing).
  Result<std::vector<ChatReply>> PlainReplies(const Attempt& a, const ChatOptions& options,
                                              const std::string& key, Clock::time_point t0) const {
    json j = json::parse(a.body, nullptr, false);
    if (j.is_discarded() || !j.is_object())
      return MakeError(RedactSecret(
          fmt::format("malformed JSON in the reply from {} (is this an OpenAI-compatible "
                      "endpoint?): {}",
                      endpoint, a.body.substr(0, 200)),
          key));
    if (!j.contains("choices") || !j["choices"].is_array() || j["choices"].empty() ||
        !j["choices"][0].contains("message"))
      return MakeError(RedactSecret(fmt::format("reply from {} has no choices[0].message: {}",
                                                endpoint, a.body.substr(0, 200)),
                                    key));
    std::vector<ChatReply> replies;
    for (const json& choice : j["choices"]) {
      if (!choice.is_object() || !choice.contains("message") || !choice["message"].is_object())
        continue;
      const json& msg = choice["message"];
      if (!msg.contains("content") || !msg["content"].is_string()) continue;
      ChatReply reply;
      reply.model = settings.model;
      reply.text = msg["content"].get<std::string>();
      if (j.contains("model") && j["model"].is_string())
        reply.model = j["model"].get<std::string>();
      reply.choice = static_cast<int>(replies.size());
      replies.push_back(std::move(reply));
    }
    if (replies.empty())
      return MakeError(fmt::format("reply from {} has no text content (finish_reason: {})",
                                   endpoint,
                                   j["choices"][0].value("finish_reason", std::string("?"))));
    if (j.contains("usage") && j["usage"].is_object()) {
      replies[0].prompt_tokens = j["usage"].value("prompt_tokens", 0);
      replies[0].completion_tokens = j["usage"].value("completion_tokens", 0);
    }
    if (options.on_delta) options.on_delta(replies[0].text);
    for (ChatReply& reply : replies) reply.latency_s = SecondsSince(t0);
    return replies;
  }

  // What one attempt means for Chat: a reply or an error to return, or the
  // error of a failure worth another attempt.
  struct Outcome {
    std::optional<Result<std::vector<ChatReply>>> final;
    std::string retry_error;
    double wait = -1;  // the server's Retry-After (s); -1: back off
  };

  // Timeouts, transient connection failures, 408, 429 and 5xx are worth
  // another attempt, other failures are not. A 200 is a stream, or a plain
  // completion (also when a server ignores stream).
  Outcome Judge(const Attempt& a, const ChatOptions& options, bool stream, const std::string& key,
                Clock::time_point t0) const {
    Outcome out;
    const std::string& url = endpoint;
    if (a.idle_timeout || a.curl_code == CURLE_OPERATION_TIMEDOUT) {
      out.retry_error =
          fmt::format("the request to {} timed out after {:g} s", url, settings.timeout_s);
    } else if (a.curl_code != CURLE_OK && a.status == 0) {
      std::string error = fmt::format("could not reach {}: {}", url, a.curl_error);
      if (IsTransient(a.curl_code))
        out.retry_error = error;
      else
        out.final = MakeError(RedactSecret(error, key));
    } else if (a.status == 429 || a.status == 408 || a.status >= 500) {
      out.retry_error =
          a.status == 429 ? fmt::format("rate limited (429) by {}: {}", url, ServerMessage(a.body))
                          : fmt::format("server error {} ({}) from {}: {}", a.status,
                                        StatusName(a.status), url, ServerMessage(a.body));
      out.wait = a.retry_after_s;
    } else if (a.status != 200) {
      // 400: the server understood the request and will not take it as it is
      out.final = MakeError(RedactSecret(StatusError(a, key), key),
                            a.status == 400 ? ErrorCode::kInvalidInput : ErrorCode::kUnavailable);
    } else if (stream && a.saw_data) {
      if (!a.stream_error.empty())
        out.final = MakeError(RedactSecret(a.stream_error, key));
      else if (!a.done && a.finish_reason.empty())
        out.retry_error = fmt::format(
            "the stream from {} ended before completion ({} characters "
            "received, no [DONE])",
            url, a.text.size());
      else
        out.final = std::vector<ChatReply>{StreamedReply(a, options, t0)};
    } else {
      out.final = PlainReplies(a, options, key, t0);
    }
    return out;
  }

  double Backoff(int retry) {
    double base = settings.initial_backoff_s * std::pow(2.0, retry);
    std::lock_guard<std::mutex> lock(rng_mutex);
    std::uniform_real_distribution<double> jitter(0.5, 1.0);
    return std::min(settings.max_backoff_s, base * jitter(rng));
  }
};

OpenAiProvider::OpenAiProvider(const LlmSettings& settings)
    : impl_(std::make_unique<Impl>()) {
  GlobalInitOnce();
  impl_->settings = settings;
  std::string url = settings.base_url;
  while (!url.empty() && url.back() == '/') url.pop_back();
  const std::string suffix = "/chat/completions";
  if (url.size() < suffix.size() ||
      url.compare(url.size() - suffix.size(), suffix.size(), suffix) != 0)
    url += suffix;
  impl_->endpoint = url;
}

OpenAiProvider::~OpenAiProvider() = default;

std::string OpenAiProvider::model() const { return impl_->settings.model; }
std::string OpenAiProvider::endpoint() const { return impl_->endpoint; }

namespace {

bool HasImages(const std::vector<ChatMessage>& messages) {
  for (const ChatMessage& m : messages)
    if (!m.png_images.empty()) return true;
  return false;
}

std::vector<ChatMessage> WithoutImages(std::vector<ChatMessage> messages) {
  for (ChatMessage& m : messages) m.png_images.clear();
  return messages;
}

}  // namespace

Result<ChatReply> OpenAiProvider::Chat(const std::vector<ChatMessage>& messages,
                                       const ChatOptions& options) {
  if (!HasImages(messages)) return ChatOnce(messages, options);
  if (impl_->images_refused.load()) return ChatOnce(WithoutImages(messages), options);
  auto reply = ChatOnce(messages, options);
  // text-only models answer image parts with 400 ("image_url is only
  // supported by certain models"): once without them, and so from now on
  if (!reply.ok() && reply.code() == ErrorCode::kInvalidInput) {
    impl_->images_refused.store(true);
    spdlog::warn("the LLM server rejected a request with images ({}); sending this and later "
                 "requests without keyframes (--no-keyframes-to-pe avoids the attempt)",
                 reply.error());
    return ChatOnce(WithoutImages(messages), options);
  }
  return reply;
}

Result<ChatReply> OpenAiProvider::ChatOnce(const std::vector<ChatMessage>& messages,
                                           const ChatOptions& options) {
  auto replies = Request(messages, options, 1);
  if (!replies.ok()) return MakeError(replies.error(), replies.code());
  return std::move(replies->front());
}

std::vector<Result<ChatReply>> OpenAiProvider::ChatChoices(const std::vector<ChatMessage>& messages,
                                                           const ChatOptions& options, int n) {
  ChatOptions quiet = options;
  quiet.on_delta = nullptr;
  const std::vector<ChatMessage> sent =
      impl_->images_refused.load() ? WithoutImages(messages) : messages;
  // images: Chat's fallback for a server that refuses them works per request
  if (n <= 1 || impl_->n_refused.load() || HasImages(sent))
    return LlmProvider::ChatChoices(messages, quiet, n);
  auto batch = Request(sent, quiet, n);
  // a 400 may be about `n`: ask once per choice, and stop at the first 400
  // that a single choice gets too (any other failure of the batch, such as a
  // cancel or an unreachable server, is every choice's)
  if (!batch.ok() && batch.code() != ErrorCode::kInvalidInput)
    return std::vector<Result<ChatReply>>(n, MakeError(batch.error(), batch.code()));
  std::vector<Result<ChatReply>> out;
  if (batch.ok())
    for (ChatReply& reply : *batch)
      if (static_cast<int>(out.size()) < n) out.push_back(std::move(reply));
  const int got = static_cast<int>(out.size());
  bool any_single = false;
  for (int i = got; i < n; ++i) {
    quiet.tag = ChoiceTag(options.tag, i);
    out.push_back(Chat(messages, quiet));
    any_single = any_single || out.back().ok();
    // the batch's 400 came back for one choice alone: it was not about `n`
    // (a prompt too long, say), and the others would only repeat it
    if (!batch.ok() && !out.back().ok() && out.back().code() == ErrorCode::kInvalidInput) {
      const Result<ChatReply> refused = out.back();
      while (static_cast<int>(out.size()) < n) out.push_back(refused);
      break;
    }
  }
  // fewer choices, or a 400 that one choice per request avoids: the server
  // does not take `n`
  if (got < n && (batch.ok() || any_single) && !impl_->n_refused.exchange(true))
    spdlog::warn("the LLM server {} (asked for n={}); asking once per choice from now on",
                 batch.ok() ? fmt::format("answered {} choice{}", got, got == 1 ? "" : "s")
                            : "rejected the request for several choices (" + batch.error() + ")",
                 n);
  return out;
}

Result<std::vector<ChatReply>> OpenAiProvider::Request(const std::vector<ChatMessage>& messages,
                                                       const ChatOptions& options, int n) {
  const LlmSettings& s = impl_->settings;
  const bool stream = s.stream && static_cast<bool>(options.on_delta) && n == 1;
  const std::string body = impl_->Body(messages, options, stream, n).dump();
  const std::string key = impl_->Key();
  auto t0 = Clock::now();
  std::string last_error;
  const int attempts = std::max(0, s.max_retries) + 1;

  for (int i = 0; i < attempts; ++i) {
    if (options.cancel != nullptr && options.cancel->cancelled()) return Cancelled();
    Attempt a = impl_->Perform(body, options, stream, key);
    if (a.cancelled) return Cancelled();
    Impl::Outcome outcome = impl_->Judge(a, options, stream, key, t0);
    if (outcome.final) return std::move(*outcome.final);
    last_error = outcome.retry_error;
    if (i + 1 == attempts) break;
    double delay = outcome.wait >= 0 ? std::min(outcome.wait, s.max_backoff_s) : impl_->Backoff(i);
    spdlog::warn("LLM request failed ({}); retry {}/{} in {:.1f} s",
                 RedactSecret(last_error, key), i + 1, attempts - 1, delay);
    if (!SleepUnlessCancelled(delay, options.cancel)) return Cancelled();
  }
  return MakeError(RedactSecret(
      fmt::format("{} (after {} attempt{})", last_error, attempts,
                  attempts == 1 ? "" : "s"), key));
}

}  // namespace aro
