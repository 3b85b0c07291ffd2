// A real HTTP server on 127.0.0.1 (random port) for the provider tests.
#ifndef ARO_TESTS_LLM_FAKE_SERVER_H_
#define ARO_TESTS_LLM_FAKE_SERVER_H_

#include <httplib.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace aro::testing {

struct SeenRequest {
  std::string body;
  std::string authorization;  // "" when absent
};

class FakeServer {
 public:
  using Handler = std::function<void(int call, const httplib::Request&, httplib::Response&)>;
  explicit FakeServer(Handler handler) : handler_(std::move(handler)) {
    server_.Post("/v1/chat/completions", [this](const httplib::Request& req,
                                                httplib::Response& res) {
      int call;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        call = static_cast<int>(seen_.size());
        seen_.push_back({req.body, req.has_header("Authorization")
                                       ? req.get_header_value("Authorization")
                                       : ""});
      }
      handler_(call, req, res);
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    while (!server_.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~FakeServer() {
    server_.stop();
    thread_.join();
  }
  std::string base_url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/v1"; }
  int calls() {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<int>(seen_.size());
  }
  SeenRequest seen(int i) {
    std::lock_guard<std::mutex> lock(mutex_);
    return seen_.at(i);
  }

 private:
  Handler handler_;
  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
  std::mutex mutex_;
  std::vector<SeenRequest> seen_;
};

// a chat completion body with `text`
inline std::string Completion(const std::string& text, const std::string& model = "fake-model") {
  nlohmann::json j = {{"id", "x"},
                      {"object", "chat.completion"},
                      {"model", model},
                      {"choices", {{{"index", 0},
                                    {"message", {{"role", "assistant"}, {"content", text}}},
                                    {"finish_reason", "stop"}}}},
                      {"usage", {{"prompt_tokens", 11}, {"completion_tokens", 7}}}};
  return j.dump();
}

// a chat completion body with one choice per text (an answer to "n"); the
// usage is the request's
inline std::string Completions(const std::vector<std::string>& texts, int prompt_tokens = 11,
                               int completion_tokens = 7) {
  nlohmann::json choices = nlohmann::json::array();
  for (size_t i = 0; i < texts.size(); ++i)
    choices.push_back({{"index", i},
                       {"message", {{"role", "assistant"}, {"content", texts[i]}}},
                       {"finish_reason", "stop"}});
  nlohmann::json j = {
      {"id", "x"},
      {"object", "chat.completion"},
      {"model", "fake-model"},
      {"choices", choices},
      {"usage", {{"prompt_tokens", prompt_tokens}, {"completion_tokens", completion_tokens}}}};
  return j.dump();
}

}  // namespace aro::testing

#endif  // ARO_TESTS_LLM_FAKE_SERVER_H_
