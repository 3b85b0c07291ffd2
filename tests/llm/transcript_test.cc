#include "core/llm/transcript.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "core/common/fs.h"
#include "core/llm/modules.h"
#include "core/llm/rules_provider.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

// a provider with canned replies, odd bytes included
class CannedProvider : public LlmProvider {
 public:
  std::string name() const override { return "canned"; }
  std::string model() const override { return "canned-1"; }
  Result<ChatReply> Chat(const std::vector<ChatMessage>& messages,
                         const ChatOptions& options) override {
    ChatReply r;
    r.text = std::string("reply to ") + LlmModuleName(options.tag.module) +
             ": \"quotes\" \\ tab\t unicode \xc3\xa9 \n" + messages.back().text.substr(0, 20);
    r.prompt_tokens = 100 + options.tag.attempt;
    r.completion_tokens = 50;
    r.latency_s = 0.125;
    r.model = "canned-1";
    return r;
  }
};

TEST(Transcript, ReplayReproducesRecordedExchangesByteForByte) {
  std::string dir = testing::MakeTempDir("aro_replay");
  std::string path = dir + "/transcript.jsonl";
  CannedProvider canned;
  TranscriptWriter writer(path);
  UsageMeter meter;
  RecordingProvider recorder(&canned, &writer, &meter);
  std::vector<ChatMessage> prompt = {{"system", "sys", {}}, {"user", "make a reward", {"PNG"}}};
  std::vector<ChatReply> recorded;
  for (int attempt = 0; attempt < 3; ++attempt) {
    ChatOptions o;
    o.tag = {LlmModule::kRfg, 2, 1, attempt, 0};
    auto r = recorder.Chat(prompt, o);
    ASSERT_TRUE(r.ok());
    recorded.push_back(r.value());
  }
  EXPECT_EQ(meter.Total().calls, 3);

  auto replay = ReplayProvider::Open(path);
  ASSERT_TRUE(replay.ok()) << replay.error();
  std::string replay_path = dir + "/replayed.jsonl";
  TranscriptWriter replay_writer(replay_path);
  RecordingProvider rerecorder(replay->get(), &replay_writer, nullptr);
  for (int attempt = 2; attempt >= 0; --attempt) {
    ChatOptions o;
    o.tag = {LlmModule::kRfg, 2, 1, attempt, 0};
    auto r = rerecorder.Chat(prompt, o);
    ASSERT_TRUE(r.ok()) << r.error();
    EXPECT_EQ(r->text, recorded[attempt].text);
    EXPECT_EQ(r->prompt_tokens, recorded[attempt].prompt_tokens);
    EXPECT_EQ(r->model, "canned-1");
  }
  EXPECT_EQ((*replay)->prompt_mismatches(), 0);
  // the re-recorded lines equal the originals except time and provider
  auto a = ReadTranscript(path), b = ReadTranscript(replay_path);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(b->size(), 3u);
  for (int i = 0; i < 3; ++i) {
    TranscriptEntry x = (*a)[i], y = (*b)[2 - i];
    EXPECT_EQ(x.reply, y.reply);
    EXPECT_EQ(x.messages.dump(), y.messages.dump());
    x.time = y.time = "";
    x.provider = y.provider = "";
    EXPECT_EQ(EntryToJson(x).dump(), EntryToJson(y).dump());
  }

  // a changed prompt is served with a warning; an unknown tag is an error
  ChatOptions o;
  o.tag = {LlmModule::kRfg, 2, 1, 0, 0};
  auto changed = (*replay)->Chat({{"system", "sys", {}}, {"user", "other", {"PNG"}}}, o);
  ASSERT_TRUE(changed.ok());
  EXPECT_EQ((*replay)->prompt_mismatches(), 1);
  o.tag = {LlmModule::kPe, 9, 0, 0, 0};
  auto missing = (*replay)->Chat(prompt, o);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().find("pe iteration 9"), std::string::npos) << missing.error();
  std::filesystem::remove_all(dir);
}

TEST(Transcript, TornLastLineIsSkippedOtherBadLinesAreErrors) {
  std::string dir = testing::MakeTempDir("aro_torn");
  std::string path = dir + "/t.jsonl";
  TranscriptEntry e;
  e.tag.module = LlmModule::kEe;
  e.reply = "desc";
  ASSERT_TRUE(WriteFileAtomic(path, EntryToJson(e).dump() + "\n{\"module\": \"rf").ok());
  auto entries = ReadTranscript(path);
  ASSERT_TRUE(entries.ok()) << entries.error();
  EXPECT_EQ(entries->size(), 1u);
  ASSERT_TRUE(WriteFileAtomic(path, "garbage\n" + EntryToJson(e).dump() + "\n").ok());
  auto bad = ReadTranscript(path);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().find("line 1"), std::string::npos);
  // a module the loop has none of is named, not read as some module
  nlohmann::json odd = EntryToJson(e);
  EXPECT_EQ(odd["module"], "ee");
  odd["module"] = "judge";
  auto unknown = EntryFromJson(odd);
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.error().find("unknown module \"judge\""), std::string::npos) << unknown.error();
  std::filesystem::remove_all(dir);
}

TEST(Transcript, RulesRunReplaysThroughTheModules) {
  std::string dir = testing::MakeTempDir("aro_rules_replay");
  std::string path = dir + "/transcript.jsonl";
  RulesProvider rules;
  TranscriptWriter writer(path);
  RecordingProvider recorder(&rules, &writer, nullptr);
  PromptLibrary prompts;
  ModuleCall call;
  call.provider = &recorder;
  call.prompts = &prompts;
  RfgInputs in;
  in.robot = "hopper";
  in.task = "Move forward";
  auto first = RunRfg(call, in);
  ASSERT_TRUE(first.ok()) << first.error();
  auto replay = ReplayProvider::Open(path);
  ASSERT_TRUE(replay.ok());
  call.provider = replay->get();
  auto second = RunRfg(call, in);
  ASSERT_TRUE(second.ok()) << second.error();
  EXPECT_EQ(first->code, second->code);
  EXPECT_EQ(first->reply, second->reply);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace aro
