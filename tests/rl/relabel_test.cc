#include "core/rl/relabel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <vector>

#include "core/rl/policy.h"
#include "core/rl/replay_buffer.h"
#include "core/rl/trainer.h"
#include "core/sim/env.h"
#include "core/sim/rollout.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

// A reward that reads what goes stale or is derived after mj_step: the
// whole-body centre of mass before and after (xipos), contacts, angular
// velocity (cvel), the step index and the time.
void ProbingReward(const StepView& s, RewardTerms& r) {
  r.add("com_vel", s.com_velocity().x);
  r.add("contacts", 0.1 * s.floor_contacts());
  r.add("spin", -0.01 * s.root().angvel().squared_norm());
  r.add("clock", 1e-3 * s.step() + 1e-4 * s.time());
  r.add("ctrl", -0.001 * s.action_squared_norm());
}

// stricter than the hopper's own health rule, so it fires on other steps
bool LowTorso(const StepView& s) { return s.qpos(1) < 1.15; }

// Random actions from a seeded generator, episodes ending by the hopper's
// own rule; `label` (if set) is an env with other reward and termination
// that takes the same steps in lockstep and labels them.
ReplayBuffer Collect(Env& env, int64_t steps, Env* label, ReplayBuffer* labeled) {
  ReplayBuffer buffer(steps, env.obs_dim(), env.act_dim(), env.replay_state_size());
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<float> uniform(-1.f, 1.f);
  std::vector<float> a(env.act_dim());
  std::vector<double> a_env(env.act_dim()), obs(env.obs_dim());
  uint64_t episode = 0;
  auto reset = [&] {
    env.Seed(episode);
    const double* o = env.Reset();
    std::copy(o, o + env.obs_dim(), obs.begin());
    if (label) {
      label->Seed(episode);
      label->Reset();
    }
    ++episode;
  };
  reset();
  for (int64_t i = 0; i < steps; ++i) {
    for (float& x : a) x = uniform(rng);
    UnscaleAction(a.data(), env.action_low().data(), env.action_high().data(), env.act_dim(),
                  a_env.data());
    StepOutcome out = env.Step(a_env.data());
    buffer.Add(obs.data(), env.observation(), a.data(), out.reward, out.terminated,
               env.replay_state());
    if (label) {
      StepOutcome l = label->Step(a_env.data());
      labeled->Add(obs.data(), label->observation(), a.data(), l.reward, l.terminated,
                   label->replay_state());
    }
    if (out.terminated || out.truncated) reset();
    else std::copy(env.observation(), env.observation() + env.obs_dim(), obs.begin());
  }
  return buffer;
}

TEST(RelabelTest, ARelabeledBufferEqualsOneCollectedUnderTheNewRewardOnTheSameStates) {
  auto env = Env::Create("hopper");
  auto labeler = Env::Create("hopper");
  ASSERT_TRUE(env && labeler);
  (*labeler)->SetReward(ProbingReward);
  (*labeler)->SetTermination(LowTorso);
  const int64_t n = 3000;
  ReplayBuffer expected(n, (*env)->obs_dim(), (*env)->act_dim(), (*env)->replay_state_size());
  ReplayBuffer buffer = Collect(**env, n, labeler->get(), &expected);
  ASSERT_EQ(buffer.size(), n);

  auto relabel_env = Env::Create("hopper");
  ASSERT_TRUE(relabel_env);
  (*relabel_env)->SetReward(ProbingReward);
  (*relabel_env)->SetTermination(LowTorso);
  auto stats = RelabelBuffer(**relabel_env, &buffer);
  ASSERT_TRUE(stats) << stats.error();
  EXPECT_EQ(stats->transitions, n);
  EXPECT_EQ(stats->mismatched_obs, 0);
  EXPECT_GT(stats->changed_done, 0);  // the new termination fired where the old one did not
  int differing_before = 0;
  for (int64_t i = 0; i < n; ++i) {
    ASSERT_EQ(buffer.reward(i), expected.reward(i)) << "transition " << i;
    ASSERT_EQ(buffer.done(i), expected.done(i)) << "transition " << i;
    differing_before += buffer.reward(i) != 0;
  }
  EXPECT_GT(differing_before, n / 2);
}

TEST(RelabelTest, RelabelingTheSameRewardChangesNothingAndOldBuffersAreRefused) {
  auto env = Env::Create("hopper");
  ASSERT_TRUE(env);
  ReplayBuffer buffer = Collect(**env, 1500, nullptr, nullptr);
  std::vector<float> before;
  for (int64_t i = 0; i < buffer.size(); ++i) before.push_back(buffer.reward(i));
  auto stats = RelabelBuffer(**env, &buffer);
  ASSERT_TRUE(stats) << stats.error();
  EXPECT_EQ(stats->changed_done, 0);
  EXPECT_EQ(stats->mismatched_obs, 0);
  for (int64_t i = 0; i < buffer.size(); ++i) ASSERT_EQ(buffer.reward(i), before[i]) << i;

  // a buffer saved without physics states cannot be relabeled
  ReplayBuffer stateless(10, (*env)->obs_dim(), (*env)->act_dim());
  std::vector<double> o((*env)->obs_dim(), 0);
  std::vector<float> a((*env)->act_dim(), 0);
  stateless.Add(o.data(), o.data(), a.data(), 1, false);
  auto refused = RelabelBuffer(**env, &stateless);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().find("no physics states"), std::string::npos);
  EXPECT_EQ(stateless.reward(0), 1);
}

// The replay state aro wrote before 2026-12-22: the physics state at the
// start of the step (time, episode step, qpos, qvel, act, qacc_warmstart,
// xipos), read off the env before it steps.
std::vector<double> LegacyState(const Env& env) {
  const mjModel* m = env.model();
  const mjData* d = env.data();
  std::vector<double> state = {d->time, static_cast<double>(env.episode_step())};
  for (auto [field, n] : {std::pair<const double*, int>{d->qpos, m->nq},
                          {d->qvel, m->nv},
                          {d->act, m->na},
                          {d->qacc_warmstart, m->nv},
                          {d->xipos, 3 * m->nbody}})
    state.insert(state.end(), field, field + n);
  return state;
}

TEST(RelabelTest, ReplayTakesOnlyTheLastSubstepAndLegacyStatesAreUpgraded) {
  for (const char* robot : {"hopper", "humanoid"}) {
    SCOPED_TRACE(robot);
    auto env = Env::Create(robot);
    ASSERT_TRUE(env);
    Env& e = **env;
    ASSERT_EQ(LegacyReplayStateSize(e.model()),
              2 + e.model()->nq + 2 * e.model()->nv + e.model()->na + 3 * e.model()->nbody);
    const int64_t n = 400;
    ReplayBuffer native(n, e.obs_dim(), e.act_dim(), e.replay_state_size());
    ReplayBuffer legacy(n, e.obs_dim(), e.act_dim(), LegacyReplayStateSize(e.model()));
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<float> uniform(-1.f, 1.f);
    std::vector<float> a(e.act_dim());
    std::vector<double> a_env(e.act_dim());
    const double* first = e.Reset();
    std::vector<double> obs(first, first + e.obs_dim());
    for (int64_t i = 0; i < n; ++i) {
      for (float& x : a) x = uniform(rng);
      UnscaleAction(a.data(), e.action_low().data(), e.action_high().data(), e.act_dim(),
                    a_env.data());
      const std::vector<double> old = LegacyState(e);
      StepOutcome out = e.Step(a_env.data());
      native.Add(obs.data(), e.observation(), a.data(), out.reward, out.terminated,
                 e.replay_state());
      legacy.Add(obs.data(), e.observation(), a.data(), out.reward, out.terminated, old.data());
      const double* next = (out.terminated || out.truncated) ? e.Reset() : e.observation();
      obs.assign(next, next + e.obs_dim());
    }
    // a replay takes one mj_step, not frame_skip: the time it starts from
    // is the step's last substep
    const double substep = e.model()->opt.timestep;
    EXPECT_NEAR(native.state(5)[0], legacy.state(5)[0] + (e.spec().frame_skip - 1) * substep,
                1e-12);

    auto upgrade_env = Env::Create(robot);
    ASSERT_TRUE(upgrade_env);
    EXPECT_FALSE(UpgradeLegacyReplayStates(**upgrade_env, &native));  // already current
    ASSERT_TRUE(UpgradeLegacyReplayStates(**upgrade_env, &legacy));
    ASSERT_EQ(legacy.state_dim(), native.state_dim());
    for (int64_t i = 0; i < n; ++i)
      for (int k = 0; k < native.state_dim(); ++k)
        ASSERT_EQ(legacy.state(i)[k], native.state(i)[k]) << "transition " << i << ", value " << k;
    (*upgrade_env)->Reset();
    auto stats = RelabelBuffer(**upgrade_env, &legacy);
    ASSERT_TRUE(stats) << stats.error();
    EXPECT_EQ(stats->mismatched_obs, 0);
    EXPECT_EQ(stats->changed_done, 0);
    for (int64_t i = 0; i < n; ++i) ASSERT_EQ(legacy.reward(i), native.reward(i)) << i;
  }
}

TEST(RelabelTest, StatesSurviveSaveAndLoad) {
  auto env = Env::Create("hopper");
  ASSERT_TRUE(env);
  ReplayBuffer buffer = Collect(**env, 200, nullptr, nullptr);
  std::stringstream io;
  buffer.Save(io);
  auto loaded = ReplayBuffer::Load(io, 0);
  ASSERT_TRUE(loaded) << loaded.error();
  ASSERT_EQ(loaded->state_dim(), buffer.state_dim());
  for (int64_t i = 0; i < buffer.size(); ++i)
    for (int k = 0; k < buffer.state_dim(); ++k)
      ASSERT_EQ(loaded->state(i)[k], buffer.state(i)[k]);
  loaded->Grow(500);
  EXPECT_EQ(loaded->capacity(), 500);
  EXPECT_EQ(loaded->size(), 200);
  EXPECT_EQ(loaded->state(199)[3], buffer.state(199)[3]);
}

// ---------------------------------------------------------------------------
// Warm start through the trainer

void Forward(const StepView& s, RewardTerms& r) { r.add("forward", s.qvel(0)); }
void Upright(const StepView& s, RewardTerms& r) { r.add("height", s.qpos(1)); }

SacConfig Tiny(int64_t steps) {
  SacConfig c;
  c.batch_size = 32;
  c.hidden_size = 32;
  c.learning_starts = 200;
  c.total_steps = steps;
  c.eval_interval = steps;
  c.eval_episodes = 1;
  c.log_interval = 100;
  c.checkpoint_interval = 0;
  c.seed = 5;
  return c;
}

TEST(WarmStartTest, ContinuesTheAgentOnARelabeledBufferWithoutRandomSteps) {
  const std::string dir = testing::MakeTempDir("aro_warm");
  auto env = Env::Create("hopper");
  ASSERT_TRUE(env);
  TrainOptions first;
  first.out_dir = dir + "/a";
  first.reward = Forward;
  auto a = Train(Tiny(600), **env, first);
  ASSERT_TRUE(a) << a.error();
  ASSERT_TRUE(std::filesystem::exists(dir + "/a/" + std::string(kBestAgentFile)));

  auto env_b = Env::Create("hopper");
  ASSERT_TRUE(env_b);
  TrainOptions second;
  second.out_dir = dir + "/b";
  second.reward = Upright;
  second.warm_start_from = dir + "/a/" + std::string(kAgentFile);
  second.warm_start_agent = dir + "/a/" + std::string(kBestAgentFile);
  std::vector<TrainingRecord> records;
  second.listener = [&](const TrainingRecord& r) { records.push_back(r); };
  auto b = Train(Tiny(300), **env_b, second);
  ASSERT_TRUE(b) << b.error();
  ASSERT_TRUE(b->warm_start.has_value());
  EXPECT_TRUE(b->warm_start->error.empty()) << b->warm_start->error;
  EXPECT_EQ(b->warm_start->relabel.transitions, 600);
  EXPECT_EQ(b->warm_start->relabel.mismatched_obs, 0);
  EXPECT_EQ(b->warm_start->source_step, 600);
  EXPECT_TRUE(b->warm_start->best_agent);
  EXPECT_EQ(b->steps, 300);
  // refined with the smaller step, the source with the usual one
  EXPECT_DOUBLE_EQ(a->learning_rate, Tiny(300).learning_rate);
  EXPECT_DOUBLE_EQ(b->warm_start->learning_rate, Tiny(300).warm_learning_rate);
  EXPECT_DOUBLE_EQ(b->learning_rate, Tiny(300).warm_learning_rate);
  // gradient steps from the first step: no random warm-up on a warm buffer
  const LogRecord* first_log = nullptr;
  for (const TrainingRecord& r : records)
    if (auto* l = std::get_if<LogRecord>(&r); l && !first_log) first_log = l;
  ASSERT_NE(first_log, nullptr);
  EXPECT_EQ(first_log->step, 100);
  // the inherited policy is evaluated before any training step
  std::vector<int64_t> eval_steps;
  for (const TrainingRecord& r : records)
    if (auto* e = std::get_if<EvalRecord>(&r)) eval_steps.push_back(e->step);
  EXPECT_EQ(eval_steps, (std::vector<int64_t>{0, 300}));
  EXPECT_GE(first_log->updates, 99 + 400);  // the source's 400 updates continue

  // stopped and resumed, a warm start still takes no random steps: one
  // gradient step per env step, on top of the source's 400
  auto env_r = Env::Create("hopper");
  std::atomic<bool> cancel{false};
  TrainOptions stopped = second;
  stopped.out_dir = dir + "/resumed";
  stopped.cancel = &cancel;
  stopped.listener = [&](const TrainingRecord& r) {
    if (auto* e = std::get_if<EpisodeRecord>(&r); e && e->step >= 100) cancel = true;
  };
  auto first_part = Train(Tiny(300), **env_r, stopped);
  ASSERT_TRUE(first_part && first_part->cancelled);
  TrainOptions resumed = stopped;
  resumed.cancel = nullptr;
  resumed.listener = nullptr;
  resumed.resume = true;
  auto env_r2 = Env::Create("hopper");
  auto rest = Train(Tiny(300), **env_r2, resumed);
  ASSERT_TRUE(rest) << rest.error();
  EXPECT_FALSE(rest->warm_start.has_value());  // it resumed its own checkpoint
  EXPECT_EQ(rest->steps, 300);
  EXPECT_EQ(rest->updates, 400 + 300);  // critic-only updates are not counted
  EXPECT_DOUBLE_EQ(rest->learning_rate, Tiny(300).warm_learning_rate);  // from the checkpoint

  // a source that cannot be read gives a fresh start that says why
  auto env_c = Env::Create("hopper");
  TrainOptions third;
  third.out_dir = dir + "/c";
  third.reward = Upright;
  third.warm_start_from = dir + "/missing/agent.ckpt";
  auto c = Train(Tiny(300), **env_c, third);
  ASSERT_TRUE(c) << c.error();
  ASSERT_TRUE(c->warm_start.has_value());
  EXPECT_FALSE(c->warm_start->error.empty());
  EXPECT_EQ(c->updates, 300 - 200);
  EXPECT_DOUBLE_EQ(c->learning_rate, Tiny(300).learning_rate);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace aro
