#include "core/llm/settings.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "core/common/fs.h"
#include "core/llm/usage_meter.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

TEST(ResolveLlmSettings, FlagsBeatEnvironmentBeatConfigBeatDefaults) {
  std::string dir = testing::MakeTempDir("aro_llm_cfg");
  std::string config = dir + "/config.json";
  ASSERT_TRUE(WriteFileAtomic(config, R"({"llm": {"provider": "openai", "model": "cfg-model",
      "base_url": "http://cfg/v1", "temperature": 0.1, "max_tokens": 100}})").ok());
  std::map<std::string, std::string> env = {{"HOME", dir + "/nohome"},
                                            {"ARO_LLM_CONFIG", config},
                                            {"ARO_LLM_MODEL", "env-model"},
                                            {"ARO_LLM_TEMPERATURE", "0.2"}};
  LlmOverrides flags;
  flags.temperature = 0.3;
  auto s = ResolveLlmSettings(flags, &env);
  ASSERT_TRUE(s.ok()) << s.error();
  EXPECT_EQ(s->provider, "openai");          // config
  EXPECT_EQ(s->base_url, "http://cfg/v1");   // config
  EXPECT_EQ(s->model, "env-model");          // env over config
  EXPECT_DOUBLE_EQ(s->temperature, 0.3);     // flag over env
  EXPECT_EQ(s->max_tokens, 100);
  EXPECT_EQ(s->api_key_env, "OPENAI_API_KEY");  // default

  std::map<std::string, std::string> bare = {{"HOME", dir + "/nohome"}};
  auto d = ResolveLlmSettings({}, &bare);
  ASSERT_TRUE(d.ok()) << d.error();
  EXPECT_EQ(d->provider, "rules");
  std::filesystem::remove_all(dir);
}

TEST(ResolveLlmSettings, ErrorsAreActionable) {
  std::string dir = testing::MakeTempDir("aro_llm_cfg_bad");
  std::map<std::string, std::string> env = {{"HOME", dir}};
  LlmOverrides o;
  o.provider = "gpt";
  auto bad = ResolveLlmSettings(o, &env);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().find("rules, openai or replay"), std::string::npos);
  o = {};
  o.config_path = dir + "/missing.json";
  EXPECT_FALSE(ResolveLlmSettings(o, &env).ok());
  ASSERT_TRUE(WriteFileAtomic(dir + "/key.json", R"({"llm": {"api_key": "sk-abc"}})").ok());
  o.config_path = dir + "/key.json";
  auto key = ResolveLlmSettings(o, &env);
  ASSERT_FALSE(key.ok());
  EXPECT_NE(key.error().find("api_key_env"), std::string::npos);
  EXPECT_EQ(key.error().find("sk-abc"), std::string::npos);
  env["ARO_LLM_TIMEOUT"] = "soon";
  EXPECT_FALSE(ResolveLlmSettings({}, &env).ok());
  std::filesystem::remove_all(dir);
}

TEST(MakeProvider, BuildsEachKind) {
  LlmSettings s;
  auto rules = MakeProvider(s);
  ASSERT_TRUE(rules.ok());
  EXPECT_EQ((*rules)->name(), "rules");
  s.provider = "openai";
  auto openai = MakeProvider(s);
  ASSERT_TRUE(openai.ok());
  EXPECT_EQ((*openai)->model(), "gpt-4o");
  s.provider = "replay";
  auto replay = MakeProvider(s);
  ASSERT_FALSE(replay.ok());
  EXPECT_NE(replay.error().find("--transcript"), std::string::npos);
}

TEST(UsageMeter, SumsTokensAndCost) {
  UsageMeter meter(1.0, 2.0);
  ChatReply r;
  r.prompt_tokens = 1000000;
  r.completion_tokens = 500000;
  r.latency_s = 2;
  meter.Add("rfg", r);
  meter.Add("pe", r);
  EXPECT_EQ(meter.Total().calls, 2);
  EXPECT_DOUBLE_EQ(meter.Total().cost_usd, 4.0);
  EXPECT_EQ(meter.ByModule().at("rfg").prompt_tokens, 1000000);
  EXPECT_NE(meter.Summary().find("$4.0000"), std::string::npos) << meter.Summary();
}

}  // namespace
}  // namespace aro
