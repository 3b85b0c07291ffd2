// Rollout and EpisodeStepper: the seeding rule, what the recorder keeps, and
// how an episode ends.
#include "core/sim/rollout.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>

#include "core/sim/env.h"
#include "core/sim/robot.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

// "x" on every step; "far" only once the mass is past x = 0.05, so the
// recorder must pad it with zeros before
void PointMassReward(const StepView& s, RewardTerms& r) {
  r.add("x", s.qpos(0));
  if (s.qpos(0) > 0.05) r.add("far", 1.0);
}

std::unique_ptr<Env> MakePointMass(int max_steps) {
  std::string dir = testing::MakeTempDir("aro_rollout");
  std::ofstream(dir + "/point_mass.xml") << testing::kPointMassXml;
  auto spec = GenericRobot(dir + "/point_mass.xml");
  EXPECT_TRUE(spec.ok()) << spec.error();
  spec->max_episode_steps = max_steps;
  // reset noise, so that seeds matter
  spec->reset_noise = [](const mjModel*, mjData* d, Rng& rng) {
    d->qpos[0] += std::uniform_real_distribution<double>(-0.01, 0.01)(rng);
  };
  auto env = Env::Create(*spec);
  std::filesystem::remove_all(dir);
  EXPECT_TRUE(env.ok()) << env.error();
  if (!env.ok()) return nullptr;
  (*env)->SetReward(PointMassReward);
  return std::move(*env);
}

ActionSource Push(double u) {
  return [u](const double*, double* action) { action[0] = u; };
}

TEST(EpisodeSeedTest, IsTheDocumentedMix) {
  EXPECT_EQ(EpisodeSeed(3, 7), SplitMix64(SplitMix64(3) ^ 7));
  EXPECT_NE(EpisodeSeed(3, 0), EpisodeSeed(3, 1));
  EXPECT_NE(EpisodeSeed(3, 0), EpisodeSeed(4, 0));
  // pinned: recorded runs and checkpoints depend on these values
  EXPECT_EQ(SplitMix64(0), 0xE220A8397B1DCDAFull);
}

TEST(ActionSourceTest, UniformRandomActionsStayInTheBoxAndFollowTheGenerator) {
  auto env = MakePointMass(30);
  ASSERT_TRUE(env);
  Rng rng_a(4), rng_b(4);
  ActionSource a = UniformRandomActions(*env, &rng_a), b = UniformRandomActions(*env, &rng_b);
  for (int i = 0; i < 50; ++i) {
    double x = 0, y = 0;
    a(env->observation(), &x);
    b(env->observation(), &y);
    EXPECT_EQ(x, y);
    EXPECT_GE(x, env->action_low()[0]);
    EXPECT_LE(x, env->action_high()[0]);
  }
  double zero = 1;
  ZeroActions(1)(env->observation(), &zero);
  EXPECT_EQ(zero, 0.0);
}

TEST(RolloutTest, AnEpisodeDependsOnItsSeedAlone) {
  auto env = MakePointMass(30);
  ASSERT_TRUE(env);
  EpisodeRecorder a, b, c;
  Rollout(*env, Push(0.3), 5, &a);
  Rollout(*env, Push(0.3), 9, &c);  // an episode in between changes nothing
  Rollout(*env, Push(0.3), 5, &b);
  EXPECT_EQ(a.episode().qpos, b.episode().qpos);
  EXPECT_EQ(a.episode().reward, b.episode().reward);
  EXPECT_NE(a.episode().qpos[0], c.episode().qpos[0]);
  // a fresh env with the same seed gives the same episode
  auto other = MakePointMass(30);
  ASSERT_TRUE(other);
  EpisodeRecorder d;
  Rollout(*other, Push(0.3), 5, &d);
  EXPECT_EQ(a.episode().qvel, d.episode().qvel);
}

TEST(RolloutTest, RecordingEqualsTheStepsTaken) {
  auto env = MakePointMass(40);
  ASSERT_TRUE(env);
  // random pushes, mostly forward, so that "far" appears midway
  Rng rng(11);
  ActionSource random = [&rng](const double*, double* action) {
    action[0] = std::uniform_real_distribution<double>(-0.2, 1.0)(rng);
  };
  EpisodeRecorder recorder;
  RolloutResult r = Rollout(*env, random, 21, &recorder);
  const RecordedEpisode& ep = recorder.episode();
  ASSERT_EQ(ep.length(), r.length);
  ASSERT_EQ(ep.qpos.size(), ep.action.size() + 1);
  EXPECT_EQ(ep.nq, 1);
  EXPECT_DOUBLE_EQ(ep.dt, env->dt());
  EXPECT_DOUBLE_EQ(ep.total_return(), r.ret);
  EXPECT_EQ(ep.terminated, r.terminated);
  // replaying the recorded actions from the same seed by hand visits the
  // same states and earns the same rewards and terms
  auto replay = MakePointMass(40);
  ASSERT_TRUE(replay);
  replay->Seed(21);
  replay->Reset();
  EXPECT_EQ(ep.qpos[0], std::vector<double>(replay->data()->qpos, replay->data()->qpos + 1));
  bool saw_far = false;
  for (int t = 0; t < ep.length(); ++t) {
    StepOutcome out = replay->Step(ep.action[t].data());
    EXPECT_EQ(out.reward, ep.reward[t]) << t;
    EXPECT_EQ(ep.qpos[t + 1][0], replay->data()->qpos[0]) << t;
    EXPECT_EQ(ep.qvel[t + 1][0], replay->data()->qvel[0]) << t;
    const RewardTerms& terms = replay->last_terms();
    EXPECT_EQ(ep.terms.at("x")[t], terms.value(0)) << t;
    bool far = terms.count() == 2;
    saw_far = saw_far || far;
    EXPECT_EQ(ep.terms.at("far")[t], far ? 1.0 : 0.0) << t;
  }
  EXPECT_TRUE(saw_far);
  for (const auto& [name, series] : ep.terms) EXPECT_EQ(series.size(), ep.reward.size()) << name;
}

TEST(RolloutTest, TruncatedAtTheTimeLimit) {
  auto env = MakePointMass(25);
  ASSERT_TRUE(env);
  EpisodeRecorder recorder;
  RolloutResult r = Rollout(*env, ZeroActions(env->act_dim()), 1, &recorder);
  EXPECT_EQ(r.length, 25);
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_FALSE(r.stopped);
  EXPECT_FALSE(recorder.episode().terminated);
}

TEST(RolloutTest, TerminatedByTheTerminationRule) {
  auto env = MakePointMass(1000);
  ASSERT_TRUE(env);
  env->SetTermination([](const StepView& s) { return s.qpos(0) > 0.2; });
  EpisodeRecorder recorder;
  RolloutResult r = Rollout(*env, Push(1.0), 2, &recorder);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_LT(r.length, 1000);
  EXPECT_TRUE(recorder.episode().terminated);
  EXPECT_GT(recorder.episode().qpos.back()[0], 0.2);
  EXPECT_LE(recorder.episode().qpos[r.length - 1][0], 0.2);
}

TEST(RolloutTest, LimitsStopEarly) {
  auto env = MakePointMass(100);
  ASSERT_TRUE(env);
  RolloutLimits limits;
  limits.max_steps = 7;
  EpisodeRecorder recorder;
  RolloutResult r = Rollout(*env, Push(0.1), 3, &recorder, limits);
  EXPECT_EQ(r.length, 7);
  EXPECT_TRUE(r.stopped);
  EXPECT_FALSE(r.terminated || r.truncated);
  EXPECT_EQ(recorder.episode().qpos.size(), 8u);
  // cancellation is polled after each step
  std::atomic<bool> cancel{true};
  RolloutLimits cancelled;
  cancelled.cancel = &cancel;
  r = Rollout(*env, Push(0.1), 3, nullptr, cancelled);
  EXPECT_EQ(r.length, 1);
  EXPECT_TRUE(r.stopped);
}

TEST(EpisodeStepperTest, TalliesLikeRolloutAndSumsTerms) {
  auto env = MakePointMass(30);
  ASSERT_TRUE(env);
  RolloutResult whole = Rollout(*env, Push(0.5), 8);
  TermTotals totals;
  EpisodeStepper stepper(*env, &totals);
  stepper.Begin(8);
  const double action = 0.5;
  double x_sum = 0;
  while (!stepper.done()) {
    stepper.Step(&action);
    x_sum += env->last_terms().value(0);
  }
  EXPECT_EQ(stepper.result().ret, whole.ret);
  EXPECT_EQ(stepper.result().length, whole.length);
  EXPECT_TRUE(stepper.result().truncated);
  ASSERT_EQ(totals.sums().size(), 2u);
  EXPECT_EQ(totals.sums()[0].first, "x");
  EXPECT_EQ(totals.sums()[0].second, x_sum);
  EXPECT_EQ(totals.sums()[1].first, "far");
  // a new episode starts the sums again
  stepper.Begin(8);
  EXPECT_TRUE(totals.sums().empty());
  EXPECT_EQ(stepper.result().length, 0);
}

}  // namespace
}  // namespace aro
