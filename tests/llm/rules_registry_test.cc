// The rules provider holds no per-robot data: its targets, weights and
// expressions are the robot registry's RulesDefaults (core/sim/robot.h).
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "core/llm/rules_provider.h"
#include "core/sim/robot.h"

namespace aro {
namespace {

// the rules provider prints its numbers as fmt's {:g}
std::string G(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

TaskSpec Task(const std::string& sentence, const std::string& robot) {
  auto task = InterpretTask(sentence, robot);
  EXPECT_TRUE(task.ok()) << task.error();
  return task.ok() ? *task : TaskSpec{};
}

// Targets, reward and evaluation code of `robot` against `r`.
void ExpectRulesFrom(const std::string& robot, const RulesDefaults& r) {
  const bool can_fall = !r.healthy.empty() || !r.not_fallen.empty();
  TaskTargets forward = TargetsFor(Task("Move forward", robot), robot);
  EXPECT_EQ(forward.speed, r.forward_target);
  EXPECT_EQ(forward.must_not_fall, can_fall && !r.may_move_flipped);
  EXPECT_EQ(TargetsFor(Task("Move backward", robot), robot).speed, r.backward_target);
  EXPECT_EQ(TargetsFor(Task("Run forward as fast as possible", robot), robot).speed,
            r.fast_target);
  EXPECT_EQ(TargetsFor(Task("Hop high", robot), robot).height_gain, r.jump_target);
  EXPECT_EQ(TargetsFor(Task("Stand still", robot), robot).must_not_fall, can_fall);

  std::string reward = RulesRewardCode(Task("Move forward", robot), robot, {}, 0);
  EXPECT_NE(reward.find("kCtrlWeight = " + G(r.ctrl_weight) + ";"), std::string::npos) << reward;
  EXPECT_NE(reward.find("kForwardWeight = " + G(r.forward_weight) + ";"), std::string::npos)
      << reward;
  EXPECT_NE(reward.find("vx = (" + r.x + " - " + r.x_before + ") / s.dt();"), std::string::npos)
      << reward;
  const bool alive_bonus = !r.healthy.empty() && r.healthy_weight > 0;
  EXPECT_EQ(reward.find("kHealthyWeight = " + G(r.healthy_weight) + ";") != std::string::npos,
            alive_bonus)
      << reward;
  // the speed cap is the task's default speed, tripled
  if (alive_bonus)
    EXPECT_NE(reward.find("kSpeedCap = " + G(3.0 * r.forward_target) + ";"), std::string::npos)
        << reward;
  std::string jump = RulesRewardCode(Task("Hop high", robot), robot, {}, 0);
  EXPECT_EQ(jump.find("kStandHeight = " + G(r.stand_height) + ";") != std::string::npos,
            r.stand_height > 0)
      << jump;
  std::string stand = RulesRewardCode(Task("Stand still", robot), robot, {}, 0);
  EXPECT_NE(stand.find("upright = " + r.upright + ";"), std::string::npos) << stand;

  std::string eval = RulesEvaluationCode(Task("Stand still", robot), robot);
  std::string healthy = !r.healthy.empty()      ? r.healthy
                        : !r.not_fallen.empty() ? r.not_fallen
                                                : "true";
  EXPECT_NE(eval.find("Healthy(const aro::StepView& s) { return " + healthy + "; }"),
            std::string::npos)
      << eval;
  EXPECT_NE(eval.find("X(const aro::StepView& s) { return " + r.x + "; }"), std::string::npos)
      << eval;
}

TEST(RulesRegistryTest, RegisteredRobotsUseTheirEntry) {
  for (const RobotSpec& spec : RegisteredRobots()) {
    SCOPED_TRACE(spec.name);
    ExpectRulesFrom(spec.name, spec.rules);
  }
}

TEST(RulesRegistryTest, OtherNamesUseTheGenericDefaults) {
  ExpectRulesFrom("point_mass", GenericRulesDefaults());
}

// the sentence may name the robot, "half cheetah" in two words too
TEST(RulesRegistryTest, SentencesMayNameAnyRegisteredRobot) {
  for (const std::string& name : RobotNames()) {
    std::string spaced = name;
    for (char& c : spaced)
      if (c == '_') c = ' ';
    for (const std::string& sentence :
         {"Make the " + name + " move forward", "The " + spaced + " moves forward"}) {
      auto task = InterpretTask(sentence, name);
      ASSERT_TRUE(task.ok()) << task.error();
      EXPECT_EQ(task->skill, Skill::kForward) << sentence;
    }
  }
}

}  // namespace
}  // namespace aro
