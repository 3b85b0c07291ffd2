// Every registered robot's entry is complete: what the env, the environment
// description, the rules provider and `aro bench basic` read from it.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "core/sim/describe.h"
#include "core/sim/robot.h"

namespace aro {
namespace {

void ExpectCompleteRules(const RulesDefaults& r) {
  EXPECT_FALSE(r.x.empty());
  EXPECT_FALSE(r.x_before.empty());
  EXPECT_FALSE(r.upright.empty());
  EXPECT_GT(r.ctrl_weight, 0);
  EXPECT_GT(r.forward_weight, 0);
  EXPECT_GT(r.forward_target, 0);
  EXPECT_GT(r.backward_target, 0);
  EXPECT_GT(r.fast_target, r.forward_target);
  EXPECT_GT(r.jump_target, 0);
  // the rules provider refuses speed targets above the ceiling
  EXPECT_GT(r.max_speed, r.fast_target);
  // a hop is measured from the standing height; hopping to move needs one
  EXPECT_GE(r.hop_height, 0);
  if (r.hop_height > 0) EXPECT_GT(r.stand_height, 0);
  if (r.moves_by_hopping) EXPECT_GT(r.hop_height, 0);
  // an alive bonus only makes sense where ill health ends the episode
  EXPECT_EQ(r.healthy_weight > 0, !r.healthy.empty());
}

TEST(RegistryEntryTest, EveryRegisteredRobotIsComplete) {
  ASSERT_FALSE(RegisteredRobots().empty());
  for (const RobotSpec& s : RegisteredRobots()) {
    SCOPED_TRACE(s.name);
    EXPECT_FALSE(s.generic);
    EXPECT_TRUE(std::filesystem::exists(s.mjcf_path)) << s.mjcf_path;
    EXPECT_GT(s.frame_skip, 0);
    EXPECT_GT(s.obs_dim, 0);
    EXPECT_TRUE(s.observe);
    EXPECT_TRUE(s.label_observation);
    EXPECT_TRUE(s.standard_reward);
    EXPECT_TRUE(s.reset_noise);
    // description facts
    EXPECT_FALSE(s.summary.empty());
    EXPECT_FALSE(s.gym_id.empty());
    EXPECT_FALSE(s.reward_text.empty());
    EXPECT_FALSE(s.termination_text.empty());
    EXPECT_FALSE(s.reset_text.empty());
    // rules defaults: the rules provider's health rule is the env's
    ExpectCompleteRules(s.rules);
    EXPECT_GT(s.rules.stand_height, 0);
    EXPECT_EQ(!s.rules.healthy.empty(), static_cast<bool>(s.is_healthy));
    // bench budget
    EXPECT_GT(s.bench_steps, 0);
  }
}

TEST(RegistryEntryTest, DescriptionCarriesTheEntrysFacts) {
  for (const std::string& name : RobotNames()) {
    SCOPED_TRACE(name);
    auto spec = FindRobot(name);
    ASSERT_TRUE(spec.ok()) << spec.error();
    ASSERT_EQ(static_cast<int>(spec->obs_labels.size()), spec->obs_dim);
    for (const std::string& label : spec->obs_labels) EXPECT_FALSE(label.empty());
    auto model = LoadModel(spec->mjcf_path);
    ASSERT_TRUE(model.ok()) << model.error();
    std::string text = DescribeEnvironment(*spec, model->get());
    for (const std::string* fact : {&spec->gym_id, &spec->reward_text, &spec->termination_text,
                                    &spec->reset_text, &spec->obs_labels.back()})
      EXPECT_NE(text.find(*fact), std::string::npos) << *fact;
  }
}

TEST(RegistryEntryTest, NamesAndAliasesAreUniqueAndFound) {
  std::set<std::string> seen;
  for (const RobotSpec& s : RegisteredRobots()) {
    EXPECT_TRUE(seen.insert(s.name).second) << s.name;
    for (const std::string& alias : s.aliases) {
      EXPECT_TRUE(seen.insert(alias).second) << alias;
      auto found = FindRobot(alias);
      ASSERT_TRUE(found.ok()) << found.error();
      EXPECT_EQ(found->name, s.name);
      // registry names only: the rules provider relies on it
      EXPECT_FALSE(FindRegisteredRobot(alias).ok()) << alias;
    }
    auto registered = FindRegisteredRobot(s.name);
    ASSERT_TRUE(registered.ok()) << registered.error();
    EXPECT_EQ(registered->mjcf_path, s.mjcf_path);
    EXPECT_TRUE(registered->obs_labels.empty());  // no model loaded
  }
  auto unknown = FindRegisteredRobot("walker");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.error().find("hopper"), std::string::npos) << unknown.error();
}

// the documented `aro bench basic` budgets (docs/benchmarks.md)
TEST(RegistryEntryTest, BenchBudgets) {
  auto steps = [](const std::string& name) {
    auto s = FindRegisteredRobot(name);
    return s.ok() ? s->bench_steps : -1;
  };
  EXPECT_EQ(steps("hopper"), 100000);
  EXPECT_EQ(steps("half_cheetah"), 60000);
  EXPECT_EQ(steps("humanoid"), 800000);
}

TEST(RegistryEntryTest, GenericRobotsHaveRulesDefaults) {
  const RulesDefaults generic = GenericRulesDefaults();
  ExpectCompleteRules(generic);
  EXPECT_TRUE(generic.healthy.empty());
  EXPECT_EQ(generic.stand_height, 0);  // unknown for an arbitrary model
  // a registered robot's file loaded as a generic robot gets these, not its own
  auto hopper = FindRegisteredRobot("hopper");
  ASSERT_TRUE(hopper.ok()) << hopper.error();
  auto spec = GenericRobot(hopper->mjcf_path);
  ASSERT_TRUE(spec.ok()) << spec.error();
  EXPECT_EQ(spec->rules.x, generic.x);
  EXPECT_EQ(spec->rules.ctrl_weight, generic.ctrl_weight);
  EXPECT_EQ(spec->bench_steps, 0);
}

}  // namespace
}  // namespace aro
