#include "core/llm/reply_parser.h"

#include <gtest/gtest.h>

namespace aro {
namespace {

constexpr char kReward[] =
    "#include \"aro_api.h\"\n#include <cmath>\n"
    "extern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n"
    "  r.add(\"forward\", s.qvel(0));\n}\n";

TEST(ExtractCode, SingleCppFenceWithProse) {
  std::string reply = std::string("Sure! Here is a reward that encourages forward motion.\n\n```cpp\n") +
                      kReward + "```\n\nThe forward term dominates; tune as needed.";
  auto code = ExtractCode(reply, kRewardFunction);
  ASSERT_TRUE(code.ok()) << code.error();
  EXPECT_EQ(code->code, kReward);
  EXPECT_TRUE(code->notes.empty());
}

TEST(ExtractCode, FenceWithoutLanguageTagAndOtherTags) {
  for (const char* tag : {"", "c++", "C++", "cc", "cpp title=reward.cc"}) {
    std::string reply = std::string("```") + tag + "\n" + kReward + "```";
    auto code = ExtractCode(reply, kRewardFunction);
    ASSERT_TRUE(code.ok()) << tag << ": " << code.error();
    EXPECT_EQ(code->code, kReward) << tag;
  }
}

TEST(ExtractCode, TildeFence) {
  auto code = ExtractCode(std::string("~~~cpp\n") + kReward + "~~~\n", kRewardFunction);
  ASSERT_TRUE(code.ok()) << code.error();
  EXPECT_EQ(code->code, kReward);
}

TEST(ExtractCode, SeveralBlocksChoosesTheDefiningOne) {
  std::string reply =
      "The API gives you this:\n```cpp\ndouble v = s.qvel(0);\n```\n"
      "Also some JSON config:\n```json\n{\"w\": 1}\n```\n"
      "Final answer:\n```cpp\n" + std::string(kReward) + "```\n";
  auto code = ExtractCode(reply, kRewardFunction);
  ASSERT_TRUE(code.ok()) << code.error();
  EXPECT_EQ(code->code, kReward);
}

TEST(ExtractCode, LastDefiningBlockWinsAndIsNoted) {
  std::string first = "```cpp\nextern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) { r.add(\"a\", 1); }\n```\n";
  std::string reply = first + "Wait, better:\n```cpp\n" + kReward + "```";
  auto code = ExtractCode(reply, kRewardFunction);
  ASSERT_TRUE(code.ok()) << code.error();
  EXPECT_EQ(code->code, kReward);
  ASSERT_EQ(code->notes.size(), 1u);
  EXPECT_NE(code->notes[0].find("used the last"), std::string::npos);
}

TEST(ExtractCode, MergesHelperBlocksThatTheFunctionCalls) {
  std::string reply =
      "First a helper:\n```cpp\nstatic double Speed(const aro::StepView& s) {\n  return s.qvel(0);\n}\n```\n"
      "Then the reward:\n```cpp\n#include \"aro_api.h\"\nextern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n  r.add(\"forward\", Speed(s));\n}\n```\n";
  auto code = ExtractCode(reply, kRewardFunction);
  ASSERT_TRUE(code.ok()) << code.error();
  size_t helper = code->code.find("static double Speed");
  size_t reward = code->code.find("aro_reward");
  ASSERT_NE(helper, std::string::npos) << code->code;
  EXPECT_LT(helper, reward);
}

TEST(ExtractCode, ReplyThatIsOnlyCode) {
  auto code = ExtractCode(kReward, kRewardFunction);
  ASSERT_TRUE(code.ok()) << code.error();
  EXPECT_EQ(code->code, kReward);
}

TEST(ExtractCode, UnfencedCodeAfterProse) {
  std::string reply = std::string("Here you go:\n\n") + kReward + "\nThis should work well.";
  auto code = ExtractCode(reply, kRewardFunction);
  ASSERT_TRUE(code.ok()) << code.error();
  EXPECT_EQ(code->code, kReward);
}

TEST(ExtractCode, AddsIncludeAndExternC) {
  auto code = ExtractCode(
      "```cpp\nvoid aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n  r.add(\"a\", 1);\n}\n```",
      kRewardFunction);
  ASSERT_TRUE(code.ok()) << code.error();
  EXPECT_EQ(code->code.rfind("#include \"aro_api.h\"\n", 0), 0u);
  EXPECT_NE(code->code.find("extern \"C\" void aro_reward("), std::string::npos) << code->code;
  EXPECT_EQ(code->notes.size(), 2u);
}

TEST(ExtractCode, PythonBlockIsRejectedClearly) {
  auto code = ExtractCode(
      "```python\ndef aro_reward(s, r):\n    r.add('forward', s.qvel(0))\n```", kRewardFunction);
  ASSERT_FALSE(code.ok());
  EXPECT_NE(code.error().find("Python"), std::string::npos);
  EXPECT_NE(code.error().find("C++17"), std::string::npos);
  auto untagged = ExtractCode("```\ndef aro_reward(s, r):\n    return 1\n```", kRewardFunction);
  ASSERT_FALSE(untagged.ok());
  EXPECT_NE(untagged.error().find("Python"), std::string::npos) << untagged.error();
}

TEST(ExtractCode, WrongFunctionNamesWhatWasFound) {
  auto code = ExtractCode(std::string("```cpp\n") + kReward + "```", kEvaluateFunction);
  ASSERT_FALSE(code.ok());
  EXPECT_NE(code.error().find("aro_evaluate"), std::string::npos) << code.error();
  EXPECT_NE(code.error().find("cpp"), std::string::npos) << code.error();
}

TEST(ExtractCode, NoCodeAtAll) {
  auto code = ExtractCode("I think the robot should move forward faster.", kRewardFunction);
  ASSERT_FALSE(code.ok());
  EXPECT_NE(code.error().find("no code block"), std::string::npos);
}

TEST(ExtractCode, CutOffFence) {
  auto code = ExtractCode(
      "```cpp\n#include \"aro_api.h\"\nextern \"C\" void aro_reward(const aro::StepView& s, "
      "aro::RewardTerms& r) {\n  r.add(\"forward\", s.qv",
      kRewardFunction);
  ASSERT_FALSE(code.ok());
  EXPECT_NE(code.error().find("cut off"), std::string::npos) << code.error();
}

TEST(ExtractCode, EvaluationBlock) {
  std::string reply =
      "```cpp\n#include \"aro_api.h\"\nextern \"C\" void aro_evaluate(const aro::Episode& ep, "
      "aro::Metrics& m) {\n  m.set(\"task_score\", aro::clamp01(ep.last().root_pos().x / 5));\n}\n```";
  auto code = ExtractCode(reply, kEvaluateFunction);
  ASSERT_TRUE(code.ok()) << code.error();
  EXPECT_NE(code->code.find("task_score"), std::string::npos);
}

TEST(ParseVerdict, InJsonFence) {
  auto v = ParseVerdict(
      "Analysis below.\n```json\n{\"satisfied\": false, \"analysis\": \"too slow\", "
      "\"suggestions\": [\"increase kForwardWeight from 1.0 to 1.5\"]}\n```\nGood luck!");
  ASSERT_TRUE(v.ok()) << v.error();
  EXPECT_FALSE(v->satisfied);
  EXPECT_EQ(v->analysis, "too slow");
  ASSERT_EQ(v->suggestions.size(), 1u);
  EXPECT_EQ(v->suggestions[0], "increase kForwardWeight from 1.0 to 1.5");
}

TEST(ParseVerdict, BareObjectWithTrailingProseAndCommas) {
  auto v = ParseVerdict(
      "{\n  \"satisfied\": true,\n  \"analysis\": \"fine {really}\",\n  \"suggestions\": [],\n}\n"
      "I am confident in this verdict.");
  ASSERT_TRUE(v.ok()) << v.error();
  EXPECT_TRUE(v->satisfied);
  EXPECT_EQ(v->analysis, "fine {really}");
  EXPECT_TRUE(v->suggestions.empty());
}

TEST(ParseVerdict, LenientFieldTypes) {
  auto v = ParseVerdict("```\n{\"satisfied\": \"no\", \"analysis\": \"x\", \"suggestions\": \"one\"}\n```");
  ASSERT_TRUE(v.ok()) << v.error();
  EXPECT_FALSE(v->satisfied);
  EXPECT_EQ(v->suggestions, std::vector<std::string>{"one"});
}

TEST(ParseVerdict, FreshStartIsReadLikeTheOtherFields) {
  auto asked = ParseVerdict(
      "```json\n{\"satisfied\": false, \"analysis\": \"stuck\", \"suggestions\": [],\n"
      " \"fresh_start\": true,}\n```");
  ASSERT_TRUE(asked.ok()) << asked.error();
  EXPECT_TRUE(asked->fresh_start);
  auto yes = ParseVerdict("{\"satisfied\": \"no\", \"fresh_start\": \"Yes\"}");
  ASSERT_TRUE(yes.ok()) << yes.error();
  EXPECT_TRUE(yes->fresh_start);
  // absent, false, or no truth value: no fresh start (and no error)
  for (const char* reply :
       {"{\"satisfied\": false}", "{\"satisfied\": false, \"fresh_start\": false}",
        "{\"satisfied\": false, \"fresh_start\": \"maybe\"}"}) {
    auto v = ParseVerdict(reply);
    ASSERT_TRUE(v.ok()) << reply << ": " << v.error();
    EXPECT_FALSE(v->fresh_start) << reply;
  }
  // the follow-up shows the field
  EXPECT_NE(VerdictFollowUp("x").find("\"fresh_start\": false"), std::string::npos);
}

TEST(ParseVerdict, SkipsObjectsWithoutSatisfied) {
  auto v = ParseVerdict("Metrics were {\"v\": 1}. Verdict: {\"satisfied\": true, \"analysis\": \"ok\"}");
  ASSERT_TRUE(v.ok()) << v.error();
  EXPECT_TRUE(v->satisfied);
}

TEST(ParseVerdict, TruncatedJson) {
  auto v = ParseVerdict("```json\n{\"satisfied\": false, \"analysis\": \"the robot");
  ASSERT_FALSE(v.ok());
  EXPECT_NE(v.error().find("incomplete"), std::string::npos) << v.error();
}

TEST(ParseVerdict, MissingFieldAndNoJson) {
  auto a = ParseVerdict("```json\n{\"analysis\": \"x\"}\n```");
  ASSERT_FALSE(a.ok());
  EXPECT_NE(a.error().find("\"satisfied\""), std::string::npos) << a.error();
  auto b = ParseVerdict("The policy looks good to me.");
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.error().find("no JSON"), std::string::npos) << b.error();
  auto c = ParseVerdict("{\"satisfied\": maybe}");
  ASSERT_FALSE(c.ok());
}

TEST(ParseDescription, StripsAWholeReplyFence) {
  auto d = ParseDescription("```markdown\nThe hopper has 3 actuators.\n```");
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d.value(), "The hopper has 3 actuators.");
  EXPECT_FALSE(ParseDescription("  \n").ok());
}

TEST(FollowUp, NamesTheProblemAndTheFormat) {
  std::string code = CodeFollowUp("the reply contains Python code", kEvaluateFunction);
  EXPECT_NE(code.find("the reply contains Python code"), std::string::npos);
  EXPECT_NE(code.find(kEvaluateSignature), std::string::npos);
  EXPECT_NE(code.find("```cpp"), std::string::npos);
  std::string verdict = VerdictFollowUp("the verdict JSON has no \"satisfied\" field");
  EXPECT_NE(verdict.find("\"satisfied\""), std::string::npos);
  EXPECT_NE(verdict.find("```json"), std::string::npos);
}

}  // namespace
}  // namespace aro
