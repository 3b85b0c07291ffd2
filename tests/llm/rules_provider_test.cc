#include "core/llm/rules_provider.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

#include <fmt/format.h>

#include "core/common/fs.h"
#include "core/llm/modules.h"
#include "core/llm/transcript.h"
#include "core/llm/usage_meter.h"
#include "core/sim/robot.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

struct TaskRow {
  std::string robot, task, kind;
};

std::vector<TaskRow> ReadTasks(const std::string& file) {
  std::vector<TaskRow> rows;
  std::ifstream in(std::string(ARO_SOURCE_DIR) + "/assets/tasks/" + file);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    TaskRow row;
    std::getline(fields, row.robot, '\t');
    std::getline(fields, row.task, '\t');
    std::getline(fields, row.kind, '\t');
    if (!row.robot.empty()) rows.push_back(row);
  }
  return rows;
}

// Compiles the files (paths joined by spaces) against the shipped API
// header, as strictly as the loop's code checks; the compiler's output on
// failure.
::testing::AssertionResult CompilesAgainstTheApi(const std::string& dir, const std::string& files) {
  std::string cmd = "c++ -std=c++17 -fsyntax-only -Wall -Wextra -Werror -I " +
                    std::string(ARO_SOURCE_DIR) + "/assets/api" + files + " > " + dir +
                    "/log.txt 2>&1";
  int rc = std::system(cmd.c_str());
  if (rc == 0) return ::testing::AssertionSuccess();
  auto log = ReadFile(dir + "/log.txt");
  return ::testing::AssertionFailure() << (log.ok() ? log.value() : std::string());
}

class RulesTest : public ::testing::Test {
 protected:
  RulesTest() {
    call_.provider = &rules_;
    call_.prompts = &prompts_;
  }
  RulesProvider rules_;
  PromptLibrary prompts_;
  ModuleCall call_;
};

TEST_F(RulesTest, EveryTaskYieldsCodeThatCompiles) {
  std::vector<TaskRow> rows = ReadTasks("basic.tsv");
  ASSERT_EQ(rows.size(), 9u);
  for (const TaskRow& r : ReadTasks("extra.tsv"))
    if (r.kind != "unsupported") rows.push_back(r);
  std::string dir = testing::MakeTempDir("aro_rules_code");
  std::string files;
  int n = 0;
  for (const TaskRow& row : rows) {
    for (int candidate : {0, 1}) {
      RfgInputs rfg;
      rfg.robot = row.robot;
      rfg.task = row.task;
      call_.tag.candidate = candidate;
      auto reward = RunRfg(call_, rfg);
      ASSERT_TRUE(reward.ok()) << row.task << ": " << reward.error();
      EXPECT_EQ(reward->turns, 1);
      EXPECT_TRUE(reward->notes.empty()) << row.task;
      EXPECT_NE(reward->code.find("extern \"C\" void aro_reward("), std::string::npos);
      if (candidate == 1) {
        // candidates differ in weights only; the compile of candidate 0 covers them
        EXPECT_NE(reward->code.find("// candidate 1:"), std::string::npos);
        continue;
      }
      std::string path = dir + "/reward" + std::to_string(n++) + ".cc";
      ASSERT_TRUE(WriteFileAtomic(path, reward->code).ok());
      files += " " + path;
    }
    EfgInputs efg;
    efg.robot = row.robot;
    efg.task = row.task;
    auto eval = RunEfg(call_, efg);
    ASSERT_TRUE(eval.ok()) << row.task << ": " << eval.error();
    EXPECT_NE(eval->code.find("extern \"C\" void aro_evaluate("), std::string::npos);
    EXPECT_NE(eval->code.find("\"task_score\""), std::string::npos);
    std::string path = dir + "/eval" + std::to_string(n++) + ".cc";
    ASSERT_TRUE(WriteFileAtomic(path, eval->code).ok());
    files += " " + path;
  }
  // a real compile of every file against the shipped API header
  EXPECT_TRUE(CompilesAgainstTheApi(dir, files));
  std::filesystem::remove_all(dir);
}

TEST_F(RulesTest, UnsupportedSentencesGetTheClearMessage) {
  int count = 0;
  for (const TaskRow& row : ReadTasks("extra.tsv")) {
    if (row.kind != "unsupported") continue;
    ++count;
    RfgInputs rfg;
    rfg.robot = row.robot;
    rfg.task = row.task;
    auto reward = RunRfg(call_, rfg);
    ASSERT_FALSE(reward.ok()) << row.task;
    EXPECT_NE(reward.error().find("cannot interpret"), std::string::npos) << reward.error();
    EXPECT_NE(reward.error().find("Understood:"), std::string::npos) << reward.error();
    EXPECT_NE(reward.error().find("--llm openai"), std::string::npos) << reward.error();
  }
  EXPECT_GE(count, 3);
  auto partly = InterpretTask("Walk forward while turning left", "humanoid");
  ASSERT_FALSE(partly.ok());
  EXPECT_NE(partly.error().find("Understood: forward"), std::string::npos) << partly.error();
  EXPECT_NE(partly.error().find("'turning', 'left'"), std::string::npos) << partly.error();
  EXPECT_FALSE(InterpretTask("Stand still and run forward", "hopper").ok());
  EXPECT_FALSE(InterpretTask("Move forward and backward", "hopper").ok());
}

TEST(InterpretTask, ReadsSkillsAndTargets) {
  auto stand = InterpretTask("Stand still and keep balance without falling", "hopper");
  ASSERT_TRUE(stand.ok()) << stand.error();
  EXPECT_EQ(stand->skill, Skill::kStand);
  auto back = InterpretTask("Walk backward", "humanoid");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->skill, Skill::kBackward);
  auto speed = InterpretTask("Run forward at 2.5 m/s", "half_cheetah");
  ASSERT_TRUE(speed.ok());
  EXPECT_EQ(speed->skill, Skill::kForward);
  EXPECT_DOUBLE_EQ(speed->target_speed.value_or(0), 2.5);
  auto fast = InterpretTask("Run forward as fast as possible!", "half_cheetah");
  ASSERT_TRUE(fast.ok());
  EXPECT_TRUE(fast->fast);
  EXPECT_DOUBLE_EQ(TargetsFor(fast.value(), "half_cheetah").speed, 3.0);
  auto jump = InterpretTask("Hop high", "hopper");
  ASSERT_TRUE(jump.ok()) << jump.error();
  EXPECT_EQ(jump->skill, Skill::kJump);
  auto hop = InterpretTask("Hop forward", "hopper");
  ASSERT_TRUE(hop.ok());
  EXPECT_EQ(hop->skill, Skill::kForward);
  auto height = InterpretTask("Stay upright at a height of 130 cm", "humanoid");
  ASSERT_TRUE(height.ok()) << height.error();
  EXPECT_EQ(height->skill, Skill::kHeight);
  EXPECT_NEAR(height->target_height.value_or(0), 1.3, 1e-9);
  EXPECT_DOUBLE_EQ(TargetsFor(InterpretTask("Move forward", "hopper").value(), "hopper").speed, 0.5);
}

TEST_F(RulesTest, EeReturnsTheProgrammaticDescription) {
  EeInputs in{"hopper", "Move forward", "<mujoco/>", "Hopper: torso, thigh, leg, foot.", {}};
  auto d = RunEe(call_, in);
  ASSERT_TRUE(d.ok()) << d.error();
  EXPECT_EQ(d.value(), "Hopper: torso, thigh, leg, foot.");
}

nlohmann::json Perf(std::map<std::string, double> means) {
  nlohmann::json metrics = nlohmann::json::object();
  for (auto& [k, v] : means) metrics[k] = {{"mean", v}, {"std", 0}, {"min", v}, {"max", v}};
  return {{"episodes", 5}, {"metrics", metrics}};
}

// a verdict's suggestions, one per line, to search and to print on failure
std::string Suggestions(const Verdict& verdict) {
  std::string all;
  for (const std::string& s : verdict.suggestions) all += s + "\n";
  return all;
}

TEST_F(RulesTest, PeJudgesMetricsAndItsSuggestionsFeedTheNextReward) {
  RfgInputs rfg;
  rfg.robot = "hopper";
  rfg.task = "Move forward";
  auto reward = RunRfg(call_, rfg);
  ASSERT_TRUE(reward.ok());
  EXPECT_NE(reward->code.find("constexpr double kForwardWeight = 1;"), std::string::npos)
      << reward->code;
  PeInputs pe;
  pe.robot = "hopper";
  pe.task = "Move forward";
  pe.reward_code = reward->code;
  pe.evaluation_code = "(rules)";

  pe.performance = Perf({{"forward_velocity", 0.8}, {"fell", 0}, {"task_score", 1}});
  auto good = RunPe(call_, pe);
  ASSERT_TRUE(good.ok()) << good.error();
  EXPECT_TRUE(good->satisfied) << good->analysis;
  EXPECT_TRUE(good->suggestions.empty());

  // slow and falling: only the alive bonus rises (raising both would merely
  // rescale the reward)
  pe.performance = Perf({{"forward_velocity", 0.2}, {"fell", 0.4}, {"task_score", 0.3}});
  auto falling = RunPe(call_, pe);
  ASSERT_TRUE(falling.ok()) << falling.error();
  EXPECT_FALSE(falling->satisfied);
  EXPECT_NE(falling->analysis.find("0.200"), std::string::npos) << falling->analysis;
  std::string all = Suggestions(*falling);
  EXPECT_NE(all.find("increase kHealthyWeight from 1 to 1.5"), std::string::npos) << all;
  EXPECT_EQ(all.find("kForwardWeight"), std::string::npos) << all;

  // slow without falling: the speed weight rises, and actions get cheaper
  pe.performance = Perf({{"forward_velocity", 0.2}, {"fell", 0}, {"task_score", 0.4}});
  auto slow = RunPe(call_, pe);
  ASSERT_TRUE(slow.ok()) << slow.error();
  EXPECT_FALSE(slow->satisfied);
  all = Suggestions(*slow);
  // 0.2 m/s against 0.5: the weight grows with the miss (x2.5)
  EXPECT_NE(all.find("increase kForwardWeight from 1 to 2.5"), std::string::npos) << all;
  EXPECT_EQ(all.find("kHealthyWeight"), std::string::npos) << all;

  rfg.suggestions = slow->suggestions;
  auto next = RunRfg(call_, rfg);
  ASSERT_TRUE(next.ok());
  EXPECT_NE(next->code.find("constexpr double kForwardWeight = 2.5;"), std::string::npos)
      << next->code;
  EXPECT_NE(next->code.find("constexpr double kHealthyWeight = 1;"), std::string::npos);
  EXPECT_NE(next->code.find("constexpr double kCtrlWeight = 0.0005;"), std::string::npos);
}

// After a regression (the history's last iteration below its best), the
// rules RFG goes back to the best iteration's constants instead of applying
// the suggestions made about the worse reward
TEST_F(RulesTest, AfterARegressionTheNextRewardStartsFromTheBestIteration) {
  std::vector<HistoryRow> rows(2);
  rows[0] = {0, 0, 0.83, true, false, "constexpr double kForwardWeight = 1.5;\nconstexpr double kHealthyWeight = 1;"};
  rows[1] = {1, 1, 0.41, true, false, "constexpr double kForwardWeight = 3;\nconstexpr double kHealthyWeight = 2;"};
  RfgInputs rfg;
  rfg.robot = "hopper";
  rfg.task = "Move forward";
  rfg.previous_code = rows[1].reward_code;
  rfg.suggestions = {"increase kForwardWeight from 3 to 4.5 (slow)"};
  rfg.history = FormatHistory(rows, 0);
  auto back = RunRfg(call_, rfg);
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_NE(back->code.find("constexpr double kForwardWeight = 1.5;"), std::string::npos) << back->code;
  EXPECT_NE(back->code.find("constexpr double kHealthyWeight = 1;"), std::string::npos) << back->code;
  // no regression (the last is the best): the suggestions apply to the last reward
  rfg.history = FormatHistory(rows, 1);
  auto on = RunRfg(call_, rfg);
  ASSERT_TRUE(on.ok());
  EXPECT_NE(on->code.find("constexpr double kForwardWeight = 4.5;"), std::string::npos) << on->code;
  EXPECT_NE(on->code.find("constexpr double kHealthyWeight = 2;"), std::string::npos) << on->code;
  EXPECT_FALSE(ReadRegression(FormatHistory(rows, 1)).regressed);
  EXPECT_TRUE(ReadRegression(FormatHistory(rows, 0)).regressed);
}

// The rules PE asks for a fresh start when the best task_score so far has
// not improved for two iterations (the judged one included), for any task
TEST_F(RulesTest, PeAsksForAFreshStartWhenTheBestStallsForTwoIterations) {
  const std::string reward = "constexpr double kForwardWeight = 1.5;";
  for (const auto& [robot, task] :
       std::vector<std::pair<std::string, std::string>>{{"hopper", "Move forward"},
                                                        {"hopper", "Stand still"},
                                                        {"half_cheetah", "Run backward"}}) {
    SCOPED_TRACE(task);
    PeInputs pe;
    pe.robot = robot;
    pe.task = task;
    pe.reward_code = reward;
    pe.evaluation_code = "(rules)";
    // the verdict on this iteration (its task_score) after `history`
    auto judge = [&](const std::string& history, double score, double fell) {
      pe.history = history;
      pe.performance = Perf({{"task_score", score}, {"fell", fell}});
      auto verdict = RunPe(call_, pe);
      EXPECT_TRUE(verdict.ok()) << verdict.error();
      return verdict;
    };
    // iterations 0, 1 and this one: 0.5 stays the best through 1 (0.4) and this (0.3)
    std::vector<HistoryRow> rows = {{0, 0, 0.5, true, false, reward},
                                    {1, 0, 0.4, true, false, reward}};
    auto stalled = judge(FormatHistory(rows, 0), 0.3, 0.5);
    ASSERT_TRUE(stalled.ok());
    EXPECT_FALSE(stalled->satisfied);
    EXPECT_TRUE(stalled->fresh_start) << stalled->analysis;
    EXPECT_NE(stalled->analysis.find("not improved for 2 iterations"), std::string::npos)
        << stalled->analysis;
    // iteration 1 raised the best (0.6): only this one did not, no fresh start
    rows[1].task_score = 0.6;
    auto improved = judge(FormatHistory(rows, 1), 0.3, 0.5);
    ASSERT_TRUE(improved.ok());
    EXPECT_FALSE(improved->fresh_start) << improved->analysis;
    // this one improves on a stalled history: no fresh start either
    rows[1].task_score = 0.4;
    auto better = judge(FormatHistory(rows, 0), 0.55, 0.5);
    ASSERT_TRUE(better.ok());
    EXPECT_FALSE(better->fresh_start) << better->analysis;
    // iteration 1 asked for a fresh start and this one was it: a flat
    // result does not ask for another at once
    rows[1].fresh_start = true;
    auto after_fresh = judge(FormatHistory(rows, 0), 0.3, 0.5);
    ASSERT_TRUE(after_fresh.ok());
    EXPECT_FALSE(after_fresh->fresh_start) << after_fresh->analysis;
    rows[1].fresh_start = false;
    // the first iteration has nothing to stall against
    auto first = judge("", 0.0, 1);
    ASSERT_TRUE(first.ok());
    EXPECT_FALSE(first->fresh_start);
  }
  EXPECT_EQ(IterationsWithoutImprovement(FormatHistory({{0, 0, 0.5, true, false, ""}}, 0), 0.5), 1);
  EXPECT_EQ(IterationsWithoutImprovement(FormatHistory({{0, -1, -1, true, false, ""}}, -1), -1), 1);
  EXPECT_EQ(IterationsWithoutImprovement("(none)", 0.2), 0);
  // a fresh start that did not help: iteration 2 asked for it, 3 trained
  // from scratch and stayed below 0.5; the stall counts after 3 only
  std::vector<HistoryRow> fresh = {{0, 0, 0.5, true, false, ""},
                                   {1, 0, 0.4, true, false, ""},
                                   {2, 0, 0.3, true, false, ""}};
  fresh[2].fresh_start = true;
  EXPECT_NE(FormatHistory(fresh, 0).find("| not satisfied, fresh start asked |"), std::string::npos);
  EXPECT_EQ(IterationsWithoutImprovement(FormatHistory(fresh, 0), 0.35), 0);  // judging 3
  fresh.push_back({3, 0, 0.35, true, false, ""});
  EXPECT_EQ(IterationsWithoutImprovement(FormatHistory(fresh, 0), 0.3), 1);   // judging 4
  fresh.push_back({4, 0, 0.3, true, false, ""});
  EXPECT_EQ(IterationsWithoutImprovement(FormatHistory(fresh, 0), 0.3), 2);   // judging 5
  fresh[2].fresh_start = false;  // without the fresh start: five flat ones
  EXPECT_EQ(IterationsWithoutImprovement(FormatHistory(fresh, 0), 0.3), 5);
}

TEST_F(RulesTest, PeForStandAndSpeedTargets) {
  PeInputs pe;
  pe.robot = "humanoid";
  pe.task = "Stand still and keep balance without falling";
  pe.reward_code = RulesRewardCode(InterpretTask(pe.task, "humanoid").value(), "humanoid", {}, 0);
  pe.performance = Perf({{"drift", 1.2}, {"fell", 0}, {"task_score", 0.1}});
  auto drift = RunPe(call_, pe);
  ASSERT_TRUE(drift.ok()) << drift.error();
  EXPECT_FALSE(drift->satisfied);
  ASSERT_FALSE(drift->suggestions.empty());
  EXPECT_NE(drift->suggestions[0].find("kStillWeight"), std::string::npos);
  // 1.2 m against at most 0.5 m: x2.4; a near miss still moves by half
  EXPECT_NE(drift->suggestions[0].find("from 1 to 2.4"), std::string::npos)
      << drift->suggestions[0];
  pe.performance = Perf({{"drift", 0.6}, {"fell", 0}, {"task_score", 0.3}});
  auto near = RunPe(call_, pe);
  ASSERT_TRUE(near.ok()) << near.error();
  ASSERT_FALSE(near->suggestions.empty());
  EXPECT_NE(near->suggestions[0].find("from 1 to 1.5"), std::string::npos) << near->suggestions[0];

  pe.robot = "half_cheetah";
  pe.task = "Run forward at 2 m/s";
  pe.reward_code = "";
  pe.performance = Perf({{"forward_velocity", 2.2}, {"task_score", 0.8}});
  auto speed = RunPe(call_, pe);
  ASSERT_TRUE(speed.ok()) << speed.error();
  EXPECT_TRUE(speed->satisfied) << speed->analysis;

  // someone else's evaluation code: task_score alone decides
  pe.performance = Perf({{"my_metric", 3}, {"task_score", 0.5}});
  auto other = RunPe(call_, pe);
  ASSERT_TRUE(other.ok()) << other.error();
  EXPECT_FALSE(other->satisfied);
}

// The physics facts decide where the metrics are blind: the issue's
// half_cheetah ran backward on its back (task_score 1, its own "fell" and
// "upright" metrics ignored) and was judged satisfied. Upside down most of
// the time, it is not, and the verdict names it; the same metrics with an
// upright torso pass; a task that asks to flip is not held to it; "upright"
// is a posture the verdict checks.
TEST_F(RulesTest, PeChecksEveryVerdictAgainstThePhysicsFacts) {
  PeInputs pe;
  pe.robot = "half_cheetah";
  pe.task = "Move backward";
  pe.performance = Perf({{"backward_velocity", 2.5}, {"task_score", 1.0}});
  PhysicsFacts facts;
  facts.episodes = 10;
  facts.root_body = "torso";
  facts.upside_down_fraction = 0.83;
  facts.upright_fraction = 0.1;
  facts.mean_tilt_deg = 150;
  facts.fallen_episodes = 10;
  facts.mean_fall_time_s = 1.2;
  pe.physics_facts = facts;
  auto on_back = RunPe(call_, pe);
  ASSERT_TRUE(on_back.ok()) << on_back.error();
  EXPECT_FALSE(on_back->satisfied) << on_back->analysis;
  EXPECT_NE(on_back->analysis.find("upside down 83% of the time"), std::string::npos)
      << on_back->analysis;
  ASSERT_FALSE(on_back->suggestions.empty());
  EXPECT_NE(on_back->suggestions[0].find("kUprightWeight from 0 to 1"), std::string::npos)
      << on_back->suggestions[0];
  // ... which the next hopper reward follows: it gains an upright term (the
  // half_cheetah's moving rewards have one from the start: its gaits can
  // turn it over and nothing ends a flipped episode)
  RfgInputs next;
  next.robot = "hopper";
  next.task = "Move backward";
  auto plain = RunRfg(call_, next);
  ASSERT_TRUE(plain.ok()) << plain.error();
  EXPECT_EQ(plain->code.find("kUprightWeight"), std::string::npos) << plain->code;
  next.suggestions = on_back->suggestions;
  auto reward = RunRfg(call_, next);
  ASSERT_TRUE(reward.ok()) << reward.error();
  EXPECT_NE(reward->code.find("constexpr double kUprightWeight = 1;"), std::string::npos)
      << reward->code;
  EXPECT_NE(reward->code.find("r.add(\"upright\", kUprightWeight * upright);"), std::string::npos)
      << reward->code;
  next.robot = "half_cheetah";
  next.suggestions.clear();
  auto cheetah = RunRfg(call_, next);
  ASSERT_TRUE(cheetah.ok()) << cheetah.error();
  EXPECT_NE(cheetah->code.find("r.add(\"upright\""), std::string::npos) << cheetah->code;
  // the facts reach an LLM too: their own section of the PE prompt
  auto messages = BuildPeMessages(PromptLibrary(), pe);
  ASSERT_TRUE(messages.ok()) << messages.error();
  EXPECT_NE(messages->back().text.find("upside down (over 120 deg) 83%"), std::string::npos);
  EXPECT_NE(messages->back().text.find("neither the reward code nor the evaluation code"),
            std::string::npos);

  facts.upside_down_fraction = 0;
  facts.upright_fraction = 0.95;
  facts.mean_tilt_deg = 12;
  facts.fallen_episodes = 0;
  pe.physics_facts = facts;
  auto upright = RunPe(call_, pe);
  ASSERT_TRUE(upright.ok()) << upright.error();
  EXPECT_TRUE(upright->satisfied) << upright->analysis;

  // the humanoid's "Walk upright backward" walked bent 54 degrees at the waist
  pe.robot = "humanoid";
  pe.task = "Walk upright backward";
  pe.performance = Perf({{"backward_velocity", 1.2}, {"fell", 0}, {"task_score", 1.0}});
  facts.root_body = "torso";
  facts.upright_fraction = 0.05;
  facts.mean_tilt_deg = 54;
  pe.physics_facts = facts;
  auto bent = RunPe(call_, pe);
  ASSERT_TRUE(bent.ok()) << bent.error();
  EXPECT_FALSE(bent->satisfied) << bent->analysis;
  EXPECT_NE(bent->analysis.find("keeping the torso upright"), std::string::npos) << bent->analysis;
  EXPECT_NE(bent->analysis.find("mean tilt 54 deg"), std::string::npos) << bent->analysis;
}

// The Humanoid benchmark swung between falling and drifting when a larger
// alive bonus diluted the penalties on motion; they now grow with it.
TEST_F(RulesTest, StandPenaltiesGrowWithTheAliveBonus) {
  PeInputs pe;
  pe.robot = "humanoid";
  pe.task = "Stand still and keep balance without falling";
  pe.reward_code = RulesRewardCode(InterpretTask(pe.task, "humanoid").value(), "humanoid",
                                   {{"kHealthyWeight", 5}, {"kStillWeight", 4},
                                    {"kDriftWeight", 0.8}}, 0);
  // stood in place but fell once in three
  pe.performance = Perf({{"drift", 0.28}, {"fell", 0.33}, {"task_score", 0.33}});
  auto fell = RunPe(call_, pe);
  ASSERT_TRUE(fell.ok()) << fell.error();
  EXPECT_FALSE(fell->satisfied);
  std::string all = Suggestions(*fell);
  EXPECT_NE(all.find("increase kHealthyWeight from 5 to 7.5"), std::string::npos) << all;
  EXPECT_NE(all.find("increase kStillWeight from 4 to 6"), std::string::npos) << all;
  EXPECT_NE(all.find("increase kDriftWeight from 0.8 to 1.2"), std::string::npos) << all;

  // fell and drifted 1 m (x2): the penalties grow by both factors
  pe.performance = Perf({{"drift", 1.0}, {"fell", 0.33}, {"task_score", 0.1}});
  auto both = RunPe(call_, pe);
  ASSERT_TRUE(both.ok()) << both.error();
  all = Suggestions(*both);
  EXPECT_NE(all.find("increase kStillWeight from 4 to 12"), std::string::npos) << all;
  EXPECT_NE(all.find("increase kDriftWeight from 0.8 to 2.4"), std::string::npos) << all;

  // no fall and no drift: nothing to change
  pe.performance = Perf({{"drift", 0.2}, {"fell", 0}, {"task_score", 0.67}});
  auto good = RunPe(call_, pe);
  ASSERT_TRUE(good.ok()) << good.error();
  EXPECT_TRUE(good->satisfied) << good->analysis;
  EXPECT_TRUE(good->suggestions.empty()) << Suggestions(*good);
}

TEST_F(RulesTest, FastButFallingLowersTheSpeedCapOfTheNextReward) {
  RfgInputs rfg;
  rfg.robot = "hopper";
  rfg.task = "Move forward";
  auto reward = RunRfg(call_, rfg);
  ASSERT_TRUE(reward.ok()) << reward.error();
  ASSERT_NE(reward->code.find("constexpr double kSpeedCap = 1.5;"), std::string::npos)
      << reward->code;
  PeInputs pe;
  pe.robot = rfg.robot;
  pe.task = rfg.task;
  pe.reward_code = reward->code;
  pe.performance = Perf({{"forward_velocity", 1.4}, {"fell", 1.0}, {"task_score", 0.1}});
  auto verdict = RunPe(call_, pe);
  ASSERT_TRUE(verdict.ok()) << verdict.error();
  EXPECT_FALSE(verdict->satisfied);
  std::string all = Suggestions(*verdict);
  EXPECT_NE(all.find("decrease kSpeedCap from 1.5 to 1.05"), std::string::npos) << all;

  rfg.suggestions = verdict->suggestions;
  auto next = RunRfg(call_, rfg);
  ASSERT_TRUE(next.ok()) << next.error();
  EXPECT_NE(
      next->code.find(
          "constexpr double kSpeedCap = 1.05;  // m/s, where the velocity reward stops growing"),
      std::string::npos)
      << next->code;

  // the next iteration starts from the judged reward: a change asked for now
  // applies on top of the earlier ones instead of reverting them
  rfg.previous_code = next->code;
  rfg.suggestions = {"increase kHealthyWeight from 1 to 1.5 (stay healthy)"};
  auto third = RunRfg(call_, rfg);
  ASSERT_TRUE(third.ok()) << third.error();
  EXPECT_NE(third->code.find("constexpr double kSpeedCap = 1.05;"), std::string::npos)
      << third->code;
  EXPECT_NE(third->code.find("constexpr double kHealthyWeight = 1.5;"), std::string::npos)
      << third->code;

  // too slow and falling: the cap stays
  pe.performance = Perf({{"forward_velocity", 0.2}, {"fell", 1.0}, {"task_score", 0.1}});
  auto slow = RunPe(call_, pe);
  ASSERT_TRUE(slow.ok()) << slow.error();
  all = Suggestions(*slow);
  EXPECT_EQ(all.find("kSpeedCap"), std::string::npos) << all;
}

// Walk forward on the Humanoid (0.3 m/s) fell while fast enough three times
// in a row; each time the cap dropped by 0.7 until the next suggestion was
// 0.31 m/s, a cap that pays nothing for the margin a mean velocity needs.
TEST_F(RulesTest, TheSpeedCapStaysAboveTheTasksSpeed) {
  const TaskSpec task = InterpretTask("Walk forward", "humanoid").value();
  const double floor = SpeedCapFloor(0.3);
  ASSERT_DOUBLE_EQ(floor, 0.45);
  PeInputs pe;
  pe.robot = "humanoid";
  pe.task = "Walk forward";
  // 0.63 x 0.7 = 0.441 would go below the floor: the suggestion stops at it
  pe.reward_code = RulesRewardCode(task, "humanoid", {{"kSpeedCap", 0.63}}, 0);
  pe.performance = Perf({{"forward_velocity", 0.39}, {"fell", 0.33}, {"task_score", 0.88}});
  auto verdict = RunPe(call_, pe);
  ASSERT_TRUE(verdict.ok()) << verdict.error();
  EXPECT_FALSE(verdict->satisfied);
  std::string all = Suggestions(*verdict);
  EXPECT_NE(all.find("decrease kSpeedCap from 0.63 to 0.45 "), std::string::npos) << all;
  EXPECT_NE(all.find("increase kHealthyWeight from 5 to 7.5"), std::string::npos) << all;

  // at the floor: the alive bonus still grows, the cap is left alone
  pe.reward_code = RulesRewardCode(task, "humanoid", {{"kSpeedCap", 0.45}}, 0);
  verdict = RunPe(call_, pe);
  ASSERT_TRUE(verdict.ok()) << verdict.error();
  all = Suggestions(*verdict);
  EXPECT_EQ(all.find("kSpeedCap"), std::string::npos) << all;
  EXPECT_NE(all.find("increase kHealthyWeight"), std::string::npos) << all;

  // a cap asked for below the floor (by an earlier verdict or another PE) is
  // raised to it, and the code says so
  RfgInputs rfg;
  rfg.robot = "humanoid";
  rfg.task = "Walk forward";
  rfg.previous_code = RulesRewardCode(task, "humanoid", {{"kSpeedCap", 0.441}}, 0);
  rfg.suggestions = {"decrease kSpeedCap from 0.441 to 0.3087 (steadier)"};
  auto reward = RunRfg(call_, rfg);
  ASSERT_TRUE(reward.ok()) << reward.error();
  EXPECT_NE(reward->code.find("constexpr double kSpeedCap = 0.45;  // m/s, the lowest cap for "
                              "the task's 0.3 m/s (asked: 0.3087)"),
            std::string::npos)
      << reward->code;
  // above the floor, the asked cap is kept
  rfg.suggestions = {"decrease kSpeedCap from 0.63 to 0.5"};
  reward = RunRfg(call_, rfg);
  ASSERT_TRUE(reward.ok()) << reward.error();
  EXPECT_NE(reward->code.find("constexpr double kSpeedCap = 0.5;"), std::string::npos)
      << reward->code;
}

TEST(WeightChanges, ParsesLlmStyleSuggestions) {
  WeightMap w = WeightChangesFromSuggestions(
      "- increase kForwardWeight from 1.0 to 2.5 because it is slow\n"
      "- Set kCtrlWeight to 1e-4.\n- make the robot happier\n"
      "- decrease kSpeedCap from 1.5 to 1.05 (steadier)\n- keep kTargetSpeed to 2\n");
  EXPECT_DOUBLE_EQ(w["kForwardWeight"], 2.5);
  EXPECT_DOUBLE_EQ(w["kCtrlWeight"], 1e-4);
  EXPECT_DOUBLE_EQ(w["kSpeedCap"], 1.05);
  EXPECT_EQ(w.size(), 3u);
}

// Sentences it used to read as something else ("hop in place" as move
// forward, "-1 m/s" as 1 m/s, "don't move forward" as move forward): each is
// refused now, with the reason.
TEST(InterpretTask, RefusesWhatItWouldMisread) {
  const std::vector<std::pair<std::string, std::string>> kRefused = {
      {"hop", "'hop' alone does not say where to"},
      {"Hop", "say \"hop in place\" or \"hop forward\""},
      {"don't move forward", "negations such as 'don't move'"},
      {"Do not walk", "negations such as 'not walk'"},
      {"Stand still without moving", "negations such as 'without moving'"},
      {"Move forward at -1 m/s", "the speed -1 m/s is negative: say \"backward at 1 m/s\""},
      {"Move forward at 100 m/s", "100 m/s is far beyond what the hopper can do"},
      {"Walk in place", "moving in place is not in its library"},
      {"Run forward in place", "to stay in place and to move forward"},
      {"Stand still and walk", "both to stand still and to move"},
      {"Move in the negative x direction", "say \"backward\" for the negative x direction"},
      {"Walk forward and turn left", "no turning or sideways motion"},
      {"Move sideways", "no turning or sideways motion"},
      {"Move forward slowly at 1 m/s", "both a speed and \"slowly\""},
      {"Walk slowly and quickly", "both slowly and quickly"},
      {"Stand still slowly", "standing still has no speed"},
      {"Hop in place quickly", "staying in place has no speed"},
      {"Stay upright at a height of 10 m", "a height of 10 m is far beyond"},
      {"Move forward and then stop", "the word 'stop'"},
  };
  for (const auto& [sentence, why] : kRefused) {
    auto task = InterpretTask(sentence, "hopper");
    ASSERT_FALSE(task.ok()) << sentence << " read as: " << task->understood;
    EXPECT_NE(task.error().find(why), std::string::npos) << task.error();
    EXPECT_NE(task.error().find("cannot interpret"), std::string::npos) << task.error();
    // written for people: no names of our code ("RulesDefaults::max_speed")
    EXPECT_EQ(task.error().find("::"), std::string::npos) << task.error();
  }
  // still read: negations of falling, fillers around "in place"
  for (const char* sentence : {"Move forward and never fall", "Don\u2019t fall and hop in place",
                               "Walk forward without falling over", "Stand in place"})
    EXPECT_TRUE(InterpretTask(sentence, "hopper").ok()) << sentence;
}

// The speed ceiling is each robot's own (RulesDefaults::max_speed)
TEST(InterpretTask, SpeedCeilingIsTheRobotsOwn) {
  for (const RobotSpec& robot : RegisteredRobots()) {
    SCOPED_TRACE(robot.name);
    const double ceiling = robot.rules.max_speed;
    ASSERT_GT(ceiling, robot.rules.fast_target);
    auto at = InterpretTask(fmt::format("Move forward at {:g} m/s", ceiling), robot.name);
    EXPECT_TRUE(at.ok()) << at.error();
    auto above = InterpretTask(fmt::format("Move forward at {:g} m/s", 2 * ceiling), robot.name);
    ASSERT_FALSE(above.ok());
    EXPECT_NE(above.error().find(fmt::format("ceiling at {:g} m/s", ceiling)), std::string::npos)
        << above.error();
  }
  // 10 m/s: a sprint for the cheetah, beyond the hopper
  EXPECT_TRUE(InterpretTask("Run forward at 10 m/s", "half_cheetah").ok());
  EXPECT_FALSE(InterpretTask("Run forward at 10 m/s", "hopper").ok());
  EXPECT_FALSE(InterpretTask("Run forward at 100 m/s", "/some/robot.xml").ok());
}

TEST(InterpretTask, ReadsHoppingAndSpeedWords) {
  for (const char* sentence : {"Hop in place", "make the Hopper hop in place", "Hop on the spot",
                               "Hop up and down in the same place"}) {
    auto hop = InterpretTask(sentence, "hopper");
    ASSERT_TRUE(hop.ok()) << sentence << ": " << hop.error();
    EXPECT_EQ(hop->skill, Skill::kHop) << sentence;
    EXPECT_EQ(hop->understood, "hop in place");
    TaskTargets t = TargetsFor(*hop, "hopper");
    EXPECT_EQ(t.hop_rate, kMinHopRate);
    EXPECT_GT(t.hop_height, 0);
    EXPECT_GT(t.max_drift, 0);
  }
  // the hopper moves by hopping: "hop forward" is its forward motion, said so
  auto hopper = InterpretTask("Make the Hopper hop forward", "hopper");
  ASSERT_TRUE(hopper.ok()) << hopper.error();
  EXPECT_EQ(hopper->skill, Skill::kForward);
  EXPECT_FALSE(hopper->hop);
  EXPECT_NE(hopper->note.find("moves by hopping"), std::string::npos) << hopper->note;
  // the humanoid walks: hopping forward is a skill of its own
  auto humanoid = InterpretTask("Hop forward", "humanoid");
  ASSERT_TRUE(humanoid.ok()) << humanoid.error();
  EXPECT_EQ(humanoid->skill, Skill::kForward);
  EXPECT_TRUE(humanoid->hop);
  EXPECT_EQ(humanoid->understood, "hop forward");
  EXPECT_EQ(TargetsFor(*humanoid, "humanoid").hop_rate, kMinHopRate);
  // a robot without a hop height in the registry cannot hop
  for (const char* sentence : {"Hop in place", "Hop forward"}) {
    auto generic = InterpretTask(sentence, "/some/robot.xml");
    ASSERT_FALSE(generic.ok()) << sentence;
    EXPECT_NE(generic.error().find("no hop height"), std::string::npos) << generic.error();
  }

  // slowly and quickly scale the robot's default speed for the direction
  for (const RobotSpec& robot : RegisteredRobots()) {
    SCOPED_TRACE(robot.name);
    auto slow = InterpretTask("Move forward slowly", robot.name);
    ASSERT_TRUE(slow.ok()) << slow.error();
    EXPECT_EQ(slow->skill, Skill::kForward);
    EXPECT_DOUBLE_EQ(slow->target_speed.value_or(0), kSlowFactor * robot.rules.forward_target);
    EXPECT_NE(slow->understood.find("slowly"), std::string::npos) << slow->understood;
    auto quick = InterpretTask("Walk backward quickly", robot.name);
    ASSERT_TRUE(quick.ok()) << quick.error();
    EXPECT_EQ(quick->skill, Skill::kBackward);
    EXPECT_DOUBLE_EQ(quick->target_speed.value_or(0), kQuickFactor * robot.rules.backward_target);
    EXPECT_GT(TargetsFor(*quick, robot.name).speed_tolerance, 0);
  }
  // "as quickly as possible" stays "as fast as possible"
  auto fastest = InterpretTask("Run forward as quickly as possible", "half_cheetah");
  ASSERT_TRUE(fastest.ok()) << fastest.error();
  EXPECT_TRUE(fastest->fast);
}

// the new skills' code compiles and measures what PE judges
TEST_F(RulesTest, HoppingAndSpeedWordCodeCompiles) {
  const std::pair<std::string, std::string> kTasks[] = {
      {"hopper", "Hop in place"},          {"humanoid", "Hop in place"},
      {"half_cheetah", "Hop in place"},    {"humanoid", "Hop forward"},
      {"half_cheetah", "Hop backward"},    {"humanoid", "Hop forward at 0.5 m/s"},
      {"humanoid", "Hop forward as fast as possible"},
      {"hopper", "Move forward slowly"},   {"humanoid", "Walk backward quickly"}};
  std::string dir = testing::MakeTempDir("aro_rules_new");
  std::string files;
  int n = 0;
  for (const auto& [robot, task] : kTasks) {
    SCOPED_TRACE(robot + ": " + task);
    RfgInputs rfg;
    rfg.robot = robot;
    rfg.task = task;
    auto reward = RunRfg(call_, rfg);
    ASSERT_TRUE(reward.ok()) << reward.error();
    EfgInputs efg;
    efg.robot = robot;
    efg.task = task;
    auto eval = RunEfg(call_, efg);
    ASSERT_TRUE(eval.ok()) << eval.error();
    const bool hops = task.rfind("Hop", 0) == 0;
    EXPECT_EQ(reward->code.find("r.add(\"hop\", kHopWeight") != std::string::npos, hops)
        << reward->code;
    EXPECT_EQ(eval->code.find("m.set(\"hop_rate\"") != std::string::npos, hops) << eval->code;
    for (const std::string& code : {reward->code, eval->code}) {
      std::string path = dir + "/code" + std::to_string(n++) + ".cc";
      ASSERT_TRUE(WriteFileAtomic(path, code).ok());
      files += " " + path;
    }
  }
  EXPECT_TRUE(CompilesAgainstTheApi(dir, files));
  std::filesystem::remove_all(dir);
}

TEST_F(RulesTest, PeJudgesHopsAndItsSuggestionFeedsTheNextReward) {
  RfgInputs rfg;
  rfg.robot = "hopper";
  rfg.task = "Hop in place";
  auto reward = RunRfg(call_, rfg);
  ASSERT_TRUE(reward.ok()) << reward.error();
  EXPECT_NE(reward->code.find("constexpr double kHopWeight = 1;"), std::string::npos)
      << reward->code;
  PeInputs pe;
  pe.robot = "hopper";
  pe.task = "Hop in place";
  pe.reward_code = reward->code;
  pe.performance = Perf({{"hop_rate", 1.5}, {"drift", 0.2}, {"fell", 0}, {"task_score", 0.8}});
  auto good = RunPe(call_, pe);
  ASSERT_TRUE(good.ok()) << good.error();
  EXPECT_TRUE(good->satisfied) << good->analysis;

  // too few hops: the hop weight grows with the miss (1 per s against 0.25)
  pe.performance = Perf({{"hop_rate", 0.25}, {"drift", 0.2}, {"fell", 0}, {"task_score", 0.2}});
  auto rare = RunPe(call_, pe);
  ASSERT_TRUE(rare.ok()) << rare.error();
  EXPECT_FALSE(rare->satisfied);
  std::string all = Suggestions(*rare);
  EXPECT_NE(all.find("increase kHopWeight from 1 to 4"), std::string::npos) << all;
  rfg.suggestions = rare->suggestions;
  auto next = RunRfg(call_, rfg);
  ASSERT_TRUE(next.ok()) << next.error();
  EXPECT_NE(next->code.find("constexpr double kHopWeight = 4;"), std::string::npos) << next->code;

  // hopping forward: speed and hops both count
  pe.robot = "humanoid";
  pe.task = "Hop forward";
  pe.reward_code = RulesRewardCode(InterpretTask(pe.task, "humanoid").value(), "humanoid", {}, 0);
  pe.performance = Perf({{"forward_velocity", 0.5}, {"hop_rate", 0.1}, {"fell", 0},
                         {"task_score", 0.1}});
  auto walking = RunPe(call_, pe);
  ASSERT_TRUE(walking.ok()) << walking.error();
  EXPECT_FALSE(walking->satisfied) << walking->analysis;
  EXPECT_NE(Suggestions(*walking).find("kHopWeight"), std::string::npos) << Suggestions(*walking);
}

// CheckTask: the refusal a run would meet in its first RFG, before any run
// folder exists, in full and without a module's prefix
TEST(CheckTask, GivesTheRulesRefusalBeforeAnyModuleRuns) {
  RulesProvider rules;
  EXPECT_TRUE(rules.CheckTask("hopper", "Move forward").ok());
  EXPECT_TRUE(rules.CheckTask("hopper", "Hop in place").ok());
  Status refused = rules.CheckTask("hopper", "hop");
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.code(), ErrorCode::kInvalidInput);
  EXPECT_EQ(refused.error(), InterpretTask("hop", "hopper").error());
  EXPECT_EQ(refused.error().rfind("the offline rules provider cannot interpret the task", 0), 0u)
      << refused.error();
  const std::string end = "(--llm openai --base-url URL --model NAME).";
  ASSERT_GE(refused.error().size(), end.size());
  EXPECT_EQ(refused.error().substr(refused.error().size() - end.size()), end) << refused.error();
  EXPECT_FALSE(rules.CheckTask("humanoid", "Turn left and wave").ok());

  // a recording wrapper asks the provider it wraps
  std::string dir = testing::MakeTempDir("aro_check_task");
  TranscriptWriter transcript(dir + "/transcript.jsonl");
  UsageMeter meter;
  RecordingProvider recording(&rules, &transcript, &meter);
  EXPECT_EQ(recording.CheckTask("hopper", "hop").error(), refused.error());
  std::filesystem::remove_all(dir);
}

// a language model reads any sentence: the interface's default is Ok
TEST(CheckTask, DefaultsToOk) {
  struct Echo : LlmProvider {
    std::string name() const override { return "echo"; }
    std::string model() const override { return "echo"; }
    Result<ChatReply> Chat(const std::vector<ChatMessage>&, const ChatOptions&) override {
      return ChatReply{};
    }
  } echo;
  EXPECT_TRUE(echo.CheckTask("hopper", "hop").ok());
}

}  // namespace
}  // namespace aro
