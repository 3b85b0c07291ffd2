#include "core/llm/openai_provider.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/common/fs.h"
#include "core/llm/modules.h"
#include "core/llm/transcript.h"
#include "core/llm/usage_meter.h"
#include "tests/llm/fake_server.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

using nlohmann::json;
using testing::Completion;
using testing::FakeServer;

constexpr char kKeyVar[] = "ARO_TEST_LLM_KEY";
constexpr char kKey[] = "sk-test-Zq8SECRETkey4411";

LlmSettings Settings(const FakeServer& server) {
  LlmSettings s;
  s.provider = "openai";
  s.base_url = server.base_url();
  s.model = "test-model";
  s.api_key_env = kKeyVar;
  s.temperature = 0.25;
  s.max_tokens = 321;
  s.timeout_s = 1.0;
  s.max_retries = 2;
  s.initial_backoff_s = 0.01;
  s.max_backoff_s = 5;
  return s;
}

std::vector<ChatMessage> Hello() { return {{"system", "be brief", {}}, {"user", "hello", {}}}; }

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

class OpenAiTest : public ::testing::Test {
 protected:
  void SetUp() override { setenv(kKeyVar, kKey, 1); }
  void TearDown() override { unsetenv(kKeyVar); }
};

TEST_F(OpenAiTest, SendsModelMessagesTemperatureAndBearerKey) {
  FakeServer server([](int, const httplib::Request&, httplib::Response& res) {
    res.set_content(Completion("hi there"), "application/json");
  });
  OpenAiProvider provider(Settings(server));
  auto reply = provider.Chat(Hello(), {});
  ASSERT_TRUE(reply.ok()) << reply.error();
  EXPECT_EQ(reply->text, "hi there");
  EXPECT_EQ(reply->model, "fake-model");
  EXPECT_EQ(reply->prompt_tokens, 11);
  EXPECT_EQ(reply->completion_tokens, 7);
  EXPECT_GT(reply->latency_s, 0);
  ASSERT_EQ(server.calls(), 1);
  json body = json::parse(server.seen(0).body);
  EXPECT_EQ(body["model"], "test-model");
  EXPECT_DOUBLE_EQ(body["temperature"].get<double>(), 0.25);
  EXPECT_EQ(body["max_tokens"], 321);
  EXPECT_EQ(body["stream"], false);
  ASSERT_EQ(body["messages"].size(), 2u);
  EXPECT_EQ(body["messages"][0]["role"], "system");
  EXPECT_EQ(body["messages"][1]["content"], "hello");
  EXPECT_EQ(server.seen(0).authorization, std::string("Bearer ") + kKey);
}

TEST_F(OpenAiTest, NoKeyMeansNoAuthorizationHeader) {
  unsetenv(kKeyVar);
  FakeServer server([](int, const httplib::Request&, httplib::Response& res) {
    res.set_content(Completion("local"), "application/json");
  });
  OpenAiProvider provider(Settings(server));
  auto reply = provider.Chat(Hello(), {});
  ASSERT_TRUE(reply.ok()) << reply.error();
  EXPECT_EQ(server.seen(0).authorization, "");
}

TEST_F(OpenAiTest, ImagesBecomeDataUrls) {
  FakeServer server([](int, const httplib::Request&, httplib::Response& res) {
    res.set_content(Completion("seen"), "application/json");
  });
  OpenAiProvider provider(Settings(server));
  std::vector<ChatMessage> messages = {{"user", "look", {std::string("\x89PNG\r\n", 6)}}};
  ASSERT_TRUE(provider.Chat(messages, {}).ok());
  json content = json::parse(server.seen(0).body)["messages"][0]["content"];
  ASSERT_TRUE(content.is_array());
  EXPECT_EQ(content[0]["type"], "text");
  EXPECT_EQ(content[1]["type"], "image_url");
  EXPECT_EQ(content[1]["image_url"]["url"], "data:image/png;base64,iVBORw0K");
}

// a text-only model rejects image parts with 400: the request goes once more
// without them, and later requests of the run skip them
TEST_F(OpenAiTest, ImagesRejectedWith400AreDroppedForTheRun) {
  FakeServer server([](int, const httplib::Request& req, httplib::Response& res) {
    if (req.body.find("image_url") != std::string::npos) {
      res.status = 400;
      res.set_content(R"({"error":{"message":"image_url is only supported by certain models"}})",
                      "application/json");
      return;
    }
    res.set_content(Completion("judged"), "application/json");
  });
  OpenAiProvider provider(Settings(server));
  std::vector<ChatMessage> messages = {{"user", "judge", {std::string("\x89PNG\r\n", 6)}}};
  auto first = provider.Chat(messages, {});
  ASSERT_TRUE(first.ok()) << first.error();
  EXPECT_EQ(first->text, "judged");
  ASSERT_EQ(server.calls(), 2);  // with images (400), then without
  EXPECT_EQ(json::parse(server.seen(1).body)["messages"][0]["content"], "judge");
  auto second = provider.Chat(messages, {});
  ASSERT_TRUE(second.ok()) << second.error();
  EXPECT_EQ(server.calls(), 3) << "the refusal is remembered";
  // other 400s are errors, not retried without images
  FakeServer strict([](int, const httplib::Request&, httplib::Response& res) {
    res.status = 400;
    res.set_content(R"({"error":{"message":"bad request"}})", "application/json");
  });
  OpenAiProvider plain(Settings(strict));
  EXPECT_FALSE(plain.Chat(Hello(), {}).ok());
  EXPECT_EQ(strict.calls(), 1);
}

TEST_F(OpenAiTest, StreamsDeltasAndUsage) {
  FakeServer server([](int, const httplib::Request&, httplib::Response& res) {
    res.set_chunked_content_provider("text/event-stream", [](size_t, httplib::DataSink& sink) {
      auto event = [&](const std::string& s) {
        std::string line = "data: " + s + "\n\n";
        sink.write(line.data(), line.size());
      };
      event(R"({"model":"streamer","choices":[{"delta":{"role":"assistant"}}]})");
      event(R"({"choices":[{"delta":{"content":"Hel"}}]})");
      std::string comment = ": keep-alive\n\n";
      sink.write(comment.data(), comment.size());
      event(R"({"choices":[{"delta":{"content":"lo!"},"finish_reason":"stop"}]})");
      event(R"({"choices":[],"usage":{"prompt_tokens":5,"completion_tokens":2}})");
      event("[DONE]");
      sink.done();
      return true;
    });
  });
  OpenAiProvider provider(Settings(server));
  std::vector<std::string> deltas;
  ChatOptions options;
  options.on_delta = [&](const std::string& d) { deltas.push_back(d); };
  auto reply = provider.Chat(Hello(), options);
  ASSERT_TRUE(reply.ok()) << reply.error();
  EXPECT_EQ(reply->text, "Hello!");
  EXPECT_EQ(deltas, (std::vector<std::string>{"Hel", "lo!"}));
  EXPECT_EQ(reply->model, "streamer");
  EXPECT_EQ(reply->prompt_tokens, 5);
  EXPECT_EQ(reply->completion_tokens, 2);
  json body = json::parse(server.seen(0).body);
  EXPECT_EQ(body["stream"], true);
  EXPECT_EQ(body["stream_options"]["include_usage"], true);
}

TEST_F(OpenAiTest, RetriesAfter429HonouringRetryAfter) {
  FakeServer server([](int call, const httplib::Request&, httplib::Response& res) {
    if (call == 0) {
      res.status = 429;
      res.set_header("Retry-After", "1");
      res.set_content(R"({"error":{"message":"slow down"}})", "application/json");
      return;
    }
    res.set_content(Completion("after wait"), "application/json");
  });
  OpenAiProvider provider(Settings(server));
  auto t0 = std::chrono::steady_clock::now();
  auto reply = provider.Chat(Hello(), {});
  double elapsed = Seconds(t0);
  ASSERT_TRUE(reply.ok()) << reply.error();
  EXPECT_EQ(reply->text, "after wait");
  EXPECT_EQ(server.calls(), 2);
  EXPECT_GE(elapsed, 0.95);  // Retry-After: 1, not the 10 ms backoff
}

TEST_F(OpenAiTest, ServerErrorsUntilRetriesAreExhausted) {
  FakeServer server([](int, const httplib::Request&, httplib::Response& res) {
    res.status = 500;
    res.set_content(R"({"error":{"message":"boom"}})", "application/json");
  });
  OpenAiProvider provider(Settings(server));
  auto reply = provider.Chat(Hello(), {});
  ASSERT_FALSE(reply.ok());
  EXPECT_EQ(server.calls(), 3);  // 1 + max_retries
  EXPECT_NE(reply.error().find("500"), std::string::npos) << reply.error();
  EXPECT_NE(reply.error().find("boom"), std::string::npos) << reply.error();
  EXPECT_NE(reply.error().find("3 attempts"), std::string::npos) << reply.error();
}

TEST_F(OpenAiTest, UnauthorizedFailsAtOnceWithoutLeakingTheKey) {
  FakeServer server([](int, const httplib::Request& req, httplib::Response& res) {
    res.status = 401;
    // OpenAI echoes part of the key; a careless server echoes all of it
    res.set_content(json{{"error", {{"message", "Incorrect API key provided: " +
                                                    req.get_header_value("Authorization")}}}}
                        .dump(),
                    "application/json");
  });
  OpenAiProvider provider(Settings(server));
  auto reply = provider.Chat(Hello(), {});
  ASSERT_FALSE(reply.ok());
  EXPECT_EQ(server.calls(), 1);
  EXPECT_NE(reply.error().find(std::string("API key rejected (401): check ") + kKeyVar),
            std::string::npos)
      << reply.error();
  EXPECT_EQ(reply.error().find(kKey), std::string::npos) << reply.error();
  EXPECT_EQ(reply.error().find("SECRET"), std::string::npos) << reply.error();
}

TEST_F(OpenAiTest, NotFoundAndBadRequestAreNotRetried) {
  for (int status : {400, 403, 404}) {
    FakeServer server([status](int, const httplib::Request&, httplib::Response& res) {
      res.status = status;
      res.set_content(R"({"error":{"message":"nope"}})", "application/json");
    });
    OpenAiProvider provider(Settings(server));
    auto reply = provider.Chat(Hello(), {});
    ASSERT_FALSE(reply.ok());
    EXPECT_EQ(server.calls(), 1) << status;
    EXPECT_NE(reply.error().find(std::to_string(status)), std::string::npos) << reply.error();
  }
}

TEST_F(OpenAiTest, SlowServerHitsTheTimeout) {
  FakeServer server([](int, const httplib::Request&, httplib::Response& res) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    res.set_content(Completion("too late"), "application/json");
  });
  LlmSettings s = Settings(server);
  s.timeout_s = 0.4;
  s.max_retries = 1;
  OpenAiProvider provider(s);
  auto t0 = std::chrono::steady_clock::now();
  auto reply = provider.Chat(Hello(), {});
  ASSERT_FALSE(reply.ok());
  EXPECT_NE(reply.error().find("timed out after 0.4 s"), std::string::npos) << reply.error();
  EXPECT_LT(Seconds(t0), 1.4);
  EXPECT_EQ(server.calls(), 2);
}

TEST_F(OpenAiTest, MalformedJsonIsAClearError) {
  FakeServer server([](int, const httplib::Request&, httplib::Response& res) {
    res.set_content("{\"choices\": [ oops", "application/json");
  });
  OpenAiProvider provider(Settings(server));
  auto reply = provider.Chat(Hello(), {});
  ASSERT_FALSE(reply.ok());
  EXPECT_NE(reply.error().find("malformed JSON"), std::string::npos) << reply.error();
  EXPECT_EQ(server.calls(), 1);
}

TEST_F(OpenAiTest, StreamCutInTheMiddleIsAClearError) {
  FakeServer server([](int, const httplib::Request&, httplib::Response& res) {
    res.set_chunked_content_provider("text/event-stream", [](size_t, httplib::DataSink& sink) {
      std::string line = "data: {\"choices\":[{\"delta\":{\"content\":\"half a rep\"}}]}\n\n";
      sink.write(line.data(), line.size());
      return false;  // drop the connection
    });
  });
  LlmSettings s = Settings(server);
  s.max_retries = 1;
  OpenAiProvider provider(s);
  ChatOptions options;
  options.on_delta = [](const std::string&) {};
  auto reply = provider.Chat(Hello(), options);
  ASSERT_FALSE(reply.ok());
  EXPECT_NE(reply.error().find("ended before completion"), std::string::npos) << reply.error();
  EXPECT_EQ(server.calls(), 2);
}

TEST_F(OpenAiTest, ConnectionRefusedIsRetriedThenNamed) {
  int port;
  {
    FakeServer server([](int, const httplib::Request&, httplib::Response&) {});
    port = std::stoi(server.base_url().substr(17));
  }
  LlmSettings s;
  s.base_url = "http://127.0.0.1:" + std::to_string(port) + "/v1";
  s.timeout_s = 1;
  s.max_retries = 1;
  s.initial_backoff_s = 0.01;
  OpenAiProvider provider(s);
  auto reply = provider.Chat(Hello(), {});
  ASSERT_FALSE(reply.ok());
  EXPECT_NE(reply.error().find("could not reach"), std::string::npos) << reply.error();
  EXPECT_NE(reply.error().find("2 attempts"), std::string::npos) << reply.error();
}

TEST_F(OpenAiTest, CancelFromAnotherThread) {
  FakeServer server([](int, const httplib::Request&, httplib::Response& res) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1200));
    res.set_content(Completion("late"), "application/json");
  });
  LlmSettings s = Settings(server);
  s.timeout_s = 5;
  OpenAiProvider provider(s);
  CancelToken cancel;
  ChatOptions options;
  options.cancel = &cancel;
  std::thread canceller([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    cancel.Cancel();
  });
  auto t0 = std::chrono::steady_clock::now();
  auto reply = provider.Chat(Hello(), options);
  canceller.join();
  ASSERT_FALSE(reply.ok());
  EXPECT_NE(reply.error().find("cancelled"), std::string::npos);
  EXPECT_LT(Seconds(t0), 1.0);
}

TEST_F(OpenAiTest, KeyIsAbsentFromEveryFileTheRunWrote) {
  // a whole RFG exchange with a follow-up, recorded, including a failed call
  FakeServer server([](int call, const httplib::Request&, httplib::Response& res) {
    if (call == 0) {
      res.set_content(Completion("Here is my idea, in words only."), "application/json");
    } else if (call == 1) {
      res.set_content(Completion("```cpp\n#include \"aro_api.h\"\nextern \"C\" void "
                                 "aro_reward(const aro::StepView& s, aro::RewardTerms& r) "
                                 "{ r.add(\"x\", s.qvel(0)); }\n```"),
                      "application/json");
    } else {
      res.status = 401;
      res.set_content(std::string("{\"error\":\"bad key ") + kKey + "\"}", "application/json");
    }
  });
  std::string dir = testing::MakeTempDir("aro_llm_key");
  TranscriptWriter transcript(dir + "/transcript.jsonl");
  UsageMeter meter(2.5, 10.0);
  OpenAiProvider openai(Settings(server));
  RecordingProvider provider(&openai, &transcript, &meter);
  PromptLibrary prompts;
  ModuleCall call;
  call.provider = &provider;
  call.prompts = &prompts;
  call.tag.iteration = 1;
  RfgInputs in;
  in.robot = "hopper";
  in.task = "Move forward";
  auto code = RunRfg(call, in);
  ASSERT_TRUE(code.ok()) << code.error();
  EXPECT_EQ(code->turns, 2);
  EXPECT_NE(code->code.find("aro_reward"), std::string::npos);
  // the follow-up says what was missing
  json second = json::parse(server.seen(1).body);
  std::string follow_up = second["messages"].back()["content"];
  EXPECT_NE(follow_up.find("no code block"), std::string::npos) << follow_up;
  auto failed = provider.Chat(Hello(), {});
  ASSERT_FALSE(failed.ok());
  EXPECT_EQ(meter.Total().calls, 2);
  EXPECT_NEAR(meter.Total().cost_usd, 2 * (11 * 2.5 + 7 * 10.0) / 1e6, 1e-12);
  int files = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    ++files;
    auto text = ReadFile(entry.path().string());
    ASSERT_TRUE(text.ok());
    EXPECT_EQ(text->find(kKey), std::string::npos) << entry.path();
    EXPECT_EQ(text->find("SECRETkey"), std::string::npos) << entry.path();
  }
  EXPECT_EQ(files, 1);
  auto entries = ReadTranscript(dir + "/transcript.jsonl");
  ASSERT_TRUE(entries.ok()) << entries.error();
  ASSERT_EQ(entries->size(), 3u);
  EXPECT_EQ((*entries)[1].tag.turn, 1);
  EXPECT_FALSE((*entries)[2].error.empty());
  std::filesystem::remove_all(dir);
}

// [SECTION] n sampling (ChatChoices)

std::string RewardReply(int i) {
  return fmt::format(
      "```cpp\n#include \"aro_api.h\"\nextern \"C\" void aro_reward(const aro::StepView& s, "
      "aro::RewardTerms& r) {{ r.add(\"x\", {} * s.qvel(0)); }}\n```",
      i + 1);
}

// the "n" a request asked for (1 when absent)
int AskedN(const testing::SeenRequest& seen) { return json::parse(seen.body).value("n", 1); }

ChatOptions RfgOptions() {
  ChatOptions o;
  o.tag = RequestTag{LlmModule::kRfg, 1, 0, 0, 0};
  return o;
}

// A server that takes "n": one request, K distinct replies, each recorded as
// its candidate's exchange with the prompt's tokens counted once, and a
// replay of the transcript gives the same K candidates.
TEST_F(OpenAiTest, ChoicesAreOneRequestWithN) {
  FakeServer server([](int, const httplib::Request& req, httplib::Response& res) {
    const int n = json::parse(req.body).value("n", 1);
    std::vector<std::string> texts;
    for (int i = 0; i < n; ++i) texts.push_back(RewardReply(i));
    res.set_content(testing::Completions(texts, /*prompt_tokens=*/100, /*completion_tokens=*/30),
                    "application/json");
  });
  std::string dir = testing::MakeTempDir("aro_llm_n");
  TranscriptWriter transcript(dir + "/transcript.jsonl");
  UsageMeter meter(1.0, 2.0);
  OpenAiProvider openai(Settings(server));
  RecordingProvider provider(&openai, &transcript, &meter);
  PromptLibrary prompts;
  std::vector<ModuleCall> calls(3);
  for (int c = 0; c < 3; ++c) {
    calls[c].provider = &provider;
    calls[c].prompts = &prompts;
    calls[c].tag = RequestTag{LlmModule::kRfg, 1, c, 0, 0};
  }
  RfgInputs in;
  in.robot = "hopper";
  in.task = "Move forward";
  auto codes = RunRfgChoices(calls, in);
  ASSERT_EQ(server.calls(), 1);
  EXPECT_EQ(AskedN(server.seen(0)), 3);
  EXPECT_FALSE(json::parse(server.seen(0).body)["stream"].get<bool>());
  ASSERT_EQ(codes.size(), 3u);
  for (int c = 0; c < 3; ++c) {
    ASSERT_TRUE(codes[c].ok()) << codes[c].error();
    EXPECT_NE(codes[c]->code.find(fmt::format("{} * s.qvel(0)", c + 1)), std::string::npos)
        << codes[c]->code;
  }
  // the prompt once: one call, the request's usage
  EXPECT_EQ(meter.Total().calls, 1);
  EXPECT_EQ(meter.Total().prompt_tokens, 100);
  EXPECT_EQ(meter.Total().completion_tokens, 30);
  EXPECT_NEAR(meter.Total().cost_usd, (100 * 1.0 + 30 * 2.0) / 1e6, 1e-12);
  auto entries = ReadTranscript(dir + "/transcript.jsonl");
  ASSERT_TRUE(entries.ok()) << entries.error();
  ASSERT_EQ(entries->size(), 3u);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ((*entries)[c].tag.candidate, c);
    EXPECT_EQ((*entries)[c].choice, c);
    EXPECT_EQ((*entries)[c].prompt_tokens, c == 0 ? 100 : 0);
  }
  // replay: the same candidates, the same usage
  auto replay = ReplayProvider::Open(dir + "/transcript.jsonl");
  ASSERT_TRUE(replay.ok()) << replay.error();
  UsageMeter replay_meter;
  RecordingProvider replaying(replay->get(), nullptr, &replay_meter);
  for (ModuleCall& call : calls) call.provider = &replaying;
  auto again = RunRfgChoices(calls, in);
  ASSERT_EQ(again.size(), 3u);
  for (int c = 0; c < 3; ++c) {
    ASSERT_TRUE(again[c].ok()) << again[c].error();
    EXPECT_EQ(again[c]->code, codes[c]->code);
  }
  EXPECT_EQ((*replay)->prompt_mismatches(), 0);
  EXPECT_EQ(replay_meter.Total().calls, 1);
  EXPECT_EQ(replay_meter.Total().prompt_tokens, 100);
  EXPECT_EQ(server.calls(), 1);
  std::filesystem::remove_all(dir);
}

// A server that rejects "n" (400): one request per choice, the run still
// gets K replies, and later calls do not ask for n again.
TEST_F(OpenAiTest, ChoicesRejectedWith400AreAskedOneByOne) {
  FakeServer server([](int call, const httplib::Request& req, httplib::Response& res) {
    if (json::parse(req.body).contains("n")) {
      res.status = 400;
      res.set_content(R"({"error":{"message":"Only one completion choice is allowed"}})",
                      "application/json");
      return;
    }
    res.set_content(Completion(fmt::format("reply {}", call)), "application/json");
  });
  OpenAiProvider provider(Settings(server));
  auto replies = provider.ChatChoices(Hello(), RfgOptions(), 3);
  ASSERT_EQ(replies.size(), 3u);
  ASSERT_EQ(server.calls(), 4);  // n=3 (400), then three without n
  EXPECT_EQ(AskedN(server.seen(0)), 3);
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(replies[i].ok()) << replies[i].error();
    EXPECT_EQ(replies[i]->text, fmt::format("reply {}", i + 1));
    EXPECT_EQ(AskedN(server.seen(i + 1)), 1);
  }
  auto later = provider.ChatChoices(Hello(), RfgOptions(), 2);
  ASSERT_EQ(later.size(), 2u);
  EXPECT_TRUE(later[0].ok() && later[1].ok());
  ASSERT_EQ(server.calls(), 6) << "the refusal is remembered";
  EXPECT_EQ(AskedN(server.seen(4)), 1);
  // a 400 that one request per choice does not avoid is every choice's
  // error, found with one single request instead of K
  FakeServer strict([](int, const httplib::Request&, httplib::Response& res) {
    res.status = 400;
    res.set_content(R"({"error":{"message":"prompt too long"}})", "application/json");
  });
  OpenAiProvider plain(Settings(strict));
  const auto refused = plain.ChatChoices(Hello(), RfgOptions(), 4);
  ASSERT_EQ(refused.size(), 4u);
  for (const auto& r : refused) {
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.code(), ErrorCode::kInvalidInput);
    EXPECT_NE(r.error().find("prompt too long"), std::string::npos) << r.error();
  }
  ASSERT_EQ(strict.calls(), 2);  // n=4, then one without n
  EXPECT_EQ(AskedN(strict.seen(1)), 1);
  // n was not found to be the trouble: the next call still asks for it
  (void)plain.ChatChoices(Hello(), RfgOptions(), 2);
  ASSERT_EQ(strict.calls(), 4);
  EXPECT_EQ(AskedN(strict.seen(2)), 2);
}

// A server that answers n with fewer choices (Ollama gives one): the
// missing ones by separate requests, and from then on one request each.
TEST_F(OpenAiTest, FewerChoicesThanAskedAreFilledBySeparateRequests) {
  FakeServer server([](int call, const httplib::Request& req, httplib::Response& res) {
    const int n = json::parse(req.body).value("n", 1);
    std::vector<std::string> texts;
    for (int i = 0; i < std::min(n, 2); ++i)
      texts.push_back(fmt::format("call {} choice {}", call, i));
    res.set_content(testing::Completions(texts), "application/json");
  });
  UsageMeter meter;
  OpenAiProvider openai(Settings(server));
  RecordingProvider provider(&openai, nullptr, &meter);
  auto replies = provider.ChatChoices(Hello(), RfgOptions(), 4);
  ASSERT_EQ(replies.size(), 4u);
  ASSERT_EQ(server.calls(), 3);  // n=4 (two came), then two without n
  const std::vector<std::string> expected = {"call 0 choice 0", "call 0 choice 1",
                                             "call 1 choice 0", "call 2 choice 0"};
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(replies[i].ok()) << replies[i].error();
    EXPECT_EQ(replies[i]->text, expected[i]);
  }
  EXPECT_EQ(AskedN(server.seen(1)), 1);
  EXPECT_EQ(AskedN(server.seen(2)), 1);
  // three requests, each prompt counted once
  EXPECT_EQ(meter.Total().calls, 3);
  EXPECT_EQ(meter.Total().prompt_tokens, 3 * 11);
  (void)provider.ChatChoices(Hello(), RfgOptions(), 2);
  EXPECT_EQ(server.calls(), 5) << "n is not asked for again";
  EXPECT_EQ(AskedN(server.seen(3)), 1);
}

TEST(Redact, RemovesTheKeyAndKeyShapedTokens) {
  EXPECT_EQ(RedactSecret("key abc12345 here", "abc12345"), "key [redacted] here");
  EXPECT_EQ(RedactSecret("Incorrect API key provided: sk-proj-abc***wxyz.", ""),
            "Incorrect API key provided: [redacted].");
}

TEST(Base64, MatchesKnownVectors) {
  EXPECT_EQ(Base64Encode(""), "");
  EXPECT_EQ(Base64Encode("f"), "Zg==");
  EXPECT_EQ(Base64Encode("fo"), "Zm8=");
  EXPECT_EQ(Base64Encode("foo"), "Zm9v");
  EXPECT_EQ(Base64Encode("foobar"), "Zm9vYmFy");
}

}  // namespace
}  // namespace aro
