#include "core/llm/prompts.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "core/common/fs.h"
#include "core/common/paths.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

TEST(RenderTemplate, FillsAndNamesMissingPlaceholders) {
  auto ok = RenderTemplate("a {{x}} b {{ y }} {{x}}", {{"x", "1"}, {"y", "2"}});
  ASSERT_TRUE(ok.ok()) << ok.error();
  EXPECT_EQ(ok.value(), "a 1 b 2 1");
  auto bad = RenderTemplate("{{task}} {{robot}} {{task}}", {{"robot", "r"}}, "rfg.md");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().find("rfg.md"), std::string::npos);
  EXPECT_NE(bad.error().find("{{task}}"), std::string::npos);
  EXPECT_EQ(bad.error().find("{{robot}}"), std::string::npos);
}

TEST(Prompts, EveryModuleCarriesItsInputs) {
  PromptLibrary prompts;
  auto api = ReadFile(AssetPath("api/aro_api.h"));
  ASSERT_TRUE(api.ok());
  RfgInputs rfg;
  rfg.robot = "hopper";
  rfg.task = "Move forward";
  rfg.environment_description = "ENVDESC";
  rfg.example_code = "EXAMPLE";
  rfg.suggestions = {"increase kForwardWeight from 1 to 1.5"};
  auto m = BuildRfgMessages(prompts, rfg);
  ASSERT_TRUE(m.ok()) << m.error();
  ASSERT_EQ(m->size(), 2u);
  EXPECT_NE((*m)[0].text.find(api.value()), std::string::npos);  // the whole header
  const std::string& user = (*m)[1].text;
  for (const char* s : {"Task: Move forward", "Robot: hopper", "ENVDESC", "EXAMPLE",
                        "- increase kForwardWeight from 1 to 1.5", "```cpp"})
    EXPECT_NE(user.find(s), std::string::npos) << s;
  EXPECT_EQ(PromptHeader(user, "Module").value_or(""), "RFG");
  EXPECT_EQ(PromptSection(user, "SUGGESTIONS").value_or(""),
            "- increase kForwardWeight from 1 to 1.5");

  rfg.last_code = "LASTCODE";
  rfg.errors = "ERRORS";
  auto repair = BuildRfgMessages(prompts, rfg);
  ASSERT_TRUE(repair.ok()) << repair.error();
  EXPECT_NE((*repair)[1].text.find("LASTCODE"), std::string::npos);
  EXPECT_NE((*repair)[1].text.find("ERRORS"), std::string::npos);

  EfgInputs efg{"humanoid", "Walk forward", "D", "E", {}, "", ""};
  auto e = BuildEfgMessages(prompts, efg);
  ASSERT_TRUE(e.ok()) << e.error();
  EXPECT_NE((*e)[1].text.find("aro_evaluate"), std::string::npos);
  EXPECT_NE((*e)[1].text.find("(none)"), std::string::npos);

  EeInputs ee{"hopper", "Move forward", "<mujoco/>", "PROGDESC", {}};
  auto d = BuildEeMessages(prompts, ee);
  ASSERT_TRUE(d.ok()) << d.error();
  EXPECT_EQ(PromptSection((*d)[1].text, "DESCRIPTION").value_or(""), "PROGDESC");

  PeInputs pe;
  pe.robot = "hopper";
  pe.task = "Move forward";
  pe.reward_code = "REWARD";
  pe.evaluation_code = "EVAL";
  pe.performance = {{"metrics", {{"task_score", {{"mean", 0.5}}}}}};
  pe.keyframes_png = {"png1", "png2"};
  auto p = BuildPeMessages(prompts, pe);
  ASSERT_TRUE(p.ok()) << p.error();
  const std::string& pu = (*p)[1].text;
  EXPECT_NE(pu.find("REWARD"), std::string::npos);
  EXPECT_NE(pu.find("EVAL"), std::string::npos);
  EXPECT_NE(pu.find("\"task_score\""), std::string::npos);
  EXPECT_NE(pu.find("\"satisfied\""), std::string::npos);
  // the PE may ask for a fresh start, and is told when that is wise
  EXPECT_NE(pu.find("\"fresh_start\": false}"), std::string::npos);
  EXPECT_NE(pu.find("has not improved for two iterations"), std::string::npos);
  EXPECT_NE(pu.find("2 rollout keyframes"), std::string::npos);
  EXPECT_EQ((*p)[1].png_images.size(), 2u);
}

TEST(Prompts, UserFolderOverridesAndMissingPlaceholderFails) {
  std::string dir = testing::MakeTempDir("aro_prompts");
  ASSERT_TRUE(WriteFileAtomic(dir + "/rfg.md", "Custom {{task}} {{not_an_input}}").ok());
  PromptLibrary prompts(dir);
  EXPECT_EQ(prompts.PathOf("rfg.md"), dir + "/rfg.md");
  EXPECT_EQ(prompts.PathOf("efg.md"), AssetPath("prompts/efg.md"));
  RfgInputs in;
  in.robot = "hopper";
  in.task = "Move forward";
  auto m = BuildRfgMessages(prompts, in);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().find("{{not_an_input}}"), std::string::npos) << m.error();
  EXPECT_NE(m.error().find(dir + "/rfg.md"), std::string::npos) << m.error();
  std::filesystem::remove_all(dir);
}

}  // namespace
// the history table: every earlier iteration, its reward's constants, and
// which one is the best so far, so a regression reads as one
TEST(Prompts, HistoryListsEveryIterationAndMarksTheBest) {
  EXPECT_EQ(RewardConstants("constexpr double kForwardWeight = 1.5;  // x\nconst double kSpeedCap = 9e-1;\n"
                            "double not_a_constant = 3;\nconstexpr int kSteps = 1000;"),
            "kForwardWeight=1.5, kSpeedCap=9e-1, kSteps=1000");
  std::vector<HistoryRow> rows(3);
  rows[0] = {0, 1, 0.61, true, false, "constexpr double kForwardWeight = 1.0;"};
  rows[1] = {1, 0, 0.83, true, false, "constexpr double kForwardWeight = 1.5;"};
  rows[2] = {2, 1, 0.42, true, false, "constexpr double kForwardWeight = 2.25;"};
  const std::string table = FormatHistory(rows, 1);
  EXPECT_NE(table.find("| 0 | 1 | 0.610 | not satisfied | kForwardWeight=1.0 |"), std::string::npos) << table;
  EXPECT_NE(table.find("| 1 (best so far) | 0 | 0.830 | not satisfied | kForwardWeight=1.5 |"), std::string::npos);
  EXPECT_NE(table.find("| 2 | 1 | 0.420 |"), std::string::npos);
  EXPECT_EQ(FormatHistory({}, -1), "");
  // both prompts carry it in a section of their own
  PromptLibrary prompts;
  RfgInputs rfg;
  rfg.robot = "hopper";
  rfg.task = "Move forward";
  rfg.history = table;
  auto rfg_messages = BuildRfgMessages(prompts, rfg);
  ASSERT_TRUE(rfg_messages.ok()) << rfg_messages.error();
  EXPECT_EQ(PromptSection(rfg_messages->back().text, "HISTORY").value_or("") + "\n", table);
  PeInputs pe;
  pe.robot = "hopper";
  pe.task = "Move forward";
  pe.history = table;
  auto pe_messages = BuildPeMessages(prompts, pe);
  ASSERT_TRUE(pe_messages.ok()) << pe_messages.error();
  EXPECT_NE(pe_messages->back().text.find("| 1 (best so far) |"), std::string::npos);
}

}  // namespace aro
