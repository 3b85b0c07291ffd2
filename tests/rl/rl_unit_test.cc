// Unit tests of the SAC pieces: config, replay buffer, log-prob, Polyak,
// entropy coefficient, checkpoints and the rollout policy.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <random>
#include <set>
#include <sstream>
#include <vector>

#include "core/rl/bf16_matmul.h"
#include "core/rl/policy.h"
#include "core/protocol/training_records.h"
#include "core/rl/replay_buffer.h"
#include "core/rl/sac_agent.h"
#include "core/rl/sac_config.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

TEST(SacConfigTest, DefaultsAreSb3WithZooLearningStarts) {
  SacConfig c;
  EXPECT_DOUBLE_EQ(c.learning_rate, 3e-4);
  EXPECT_EQ(c.buffer_size, 1000000);
  EXPECT_EQ(c.learning_starts, 10000);
  EXPECT_EQ(c.batch_size, 256);
  EXPECT_DOUBLE_EQ(c.tau, 0.005);
  EXPECT_DOUBLE_EQ(c.gamma, 0.99);
  EXPECT_EQ(c.hidden_size, 256);
  EXPECT_DOUBLE_EQ(c.EffectiveTargetEntropy(3), -3.0);
  EXPECT_EQ(c.threads, 1);
  // not SB3's: bf16 products where the CPU has AMX or AVX-512 BF16
  // (docs/bench/bf16.md)
  EXPECT_EQ(c.matmul, "auto");
  EXPECT_EQ(c.UsesBf16Matmul(), CpuHasFastBf16Matmul());
}

TEST(SacConfigTest, SetAndJsonRoundTrip) {
  SacConfig c;
  ASSERT_TRUE(c.SetAll({"batch_size=64", "tau=0.01", "learning_starts=1e3", "ent_coef=auto_0.5",
                        "auto_ent_coef=true", "matmul=bf16"})
                  .ok());
  EXPECT_EQ(c.batch_size, 64);
  EXPECT_EQ(c.matmul, "bf16");
  EXPECT_TRUE(c.UsesBf16Matmul());
  EXPECT_DOUBLE_EQ(c.tau, 0.01);
  EXPECT_EQ(c.learning_starts, 1000);
  EXPECT_DOUBLE_EQ(c.init_ent_coef, 0.5);
  auto back = SacConfig::FromJson(c.ToJson());
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_EQ(back->ToJson(), c.ToJson());
  EXPECT_FALSE(c.Set("no_such_key=1").ok());
  EXPECT_FALSE(c.Set("batch_size=abc").ok());
  EXPECT_FALSE(c.Set("batch_size=1.5").ok());
  EXPECT_FALSE(c.Set("tau").ok());
  EXPECT_FALSE(c.Set("matmul=fp16").ok());  // fp32, bf16 or auto only
  ASSERT_TRUE(c.Set("matmul=fp32").ok());
  EXPECT_FALSE(c.UsesBf16Matmul());
  EXPECT_FALSE(c.SetAll({"tau=2"}).ok());  // out of range
  // a warm start's step size: its own, or 0 for learning_rate
  EXPECT_DOUBLE_EQ(c.EffectiveWarmLearningRate(), 1e-4);
  ASSERT_TRUE(c.Set("warm_learning_rate=0").ok());
  EXPECT_DOUBLE_EQ(c.EffectiveWarmLearningRate(), c.learning_rate);
  EXPECT_FALSE(c.SetAll({"warm_learning_rate=-1"}).ok());
}

TEST(ReplayBufferTest, WrapsAroundAndKeepsRows) {
  ReplayBuffer rb(5, 2, 1);
  for (int i = 0; i < 7; ++i) {
    double o[2] = {double(i), -double(i)}, n[2] = {i + 0.5, 0};
    float a = i * 0.1f;
    rb.Add(o, n, &a, i, i % 2 == 0);
  }
  EXPECT_TRUE(rb.full());
  EXPECT_EQ(rb.size(), 5);
  EXPECT_EQ(rb.position(), 2);
  // rows 0 and 1 were overwritten by transitions 5 and 6
  EXPECT_FLOAT_EQ(rb.obs(0)[0], 5);
  EXPECT_FLOAT_EQ(rb.obs(1)[1], -6);
  EXPECT_FLOAT_EQ(rb.next_obs(1)[0], 6.5);
  EXPECT_FLOAT_EQ(rb.obs(2)[0], 2);
  EXPECT_FLOAT_EQ(rb.reward(0), 5);
  EXPECT_FLOAT_EQ(rb.done(1), 1);  // transition 6
  EXPECT_FLOAT_EQ(rb.done(0), 0);
  EXPECT_FLOAT_EQ(rb.action(4)[0], 0.4f);
}

TEST(ReplayBufferTest, SamplesOnlyTheFilledPartUniformly) {
  ReplayBuffer rb(100, 1, 1);
  for (int i = 0; i < 10; ++i) {
    double o = i, n = i + 100;
    float a = 0;
    rb.Add(&o, &n, &a, i, false);
  }
  std::mt19937_64 rng(3);
  const int kBatch = 1000;
  std::vector<float> obs(kBatch), next(kBatch), act(kBatch), rew(kBatch), done(kBatch);
  rb.Sample(rng, kBatch, obs.data(), next.data(), act.data(), rew.data(), done.data());
  std::vector<int> count(10, 0);
  for (int b = 0; b < kBatch; ++b) {
    ASSERT_GE(obs[b], 0);
    ASSERT_LE(obs[b], 9);
    EXPECT_FLOAT_EQ(next[b], obs[b] + 100);  // rows stay together
    EXPECT_FLOAT_EQ(rew[b], obs[b]);
    ++count[static_cast<int>(obs[b])];
  }
  // uniform with replacement: each of 10 rows about 100 times
  for (int c : count) {
    EXPECT_GT(c, 60);
    EXPECT_LT(c, 140);
  }
  // same generator state, same batch
  std::mt19937_64 a(9), b(9);
  std::vector<float> o1(16), o2(16), x(16), y(16), z(16);
  rb.Sample(a, 16, o1.data(), x.data(), y.data(), z.data(), z.data());
  rb.Sample(b, 16, o2.data(), x.data(), y.data(), z.data(), z.data());
  EXPECT_EQ(o1, o2);
}

TEST(ReplayBufferTest, SaveLoadAndGrow) {
  ReplayBuffer rb(4, 1, 1);
  for (int i = 0; i < 4; ++i) {
    double o = i, n = i;
    float a = 0;
    rb.Add(&o, &n, &a, i, false);
  }
  std::stringstream ss;
  rb.Save(ss);
  // filled exactly to capacity and never wrapped: grows on load
  auto back = ReplayBuffer::Load(ss, 10);
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_EQ(back->capacity(), 10);
  EXPECT_EQ(back->size(), 4);
  EXPECT_EQ(back->position(), 4);
  EXPECT_FLOAT_EQ(back->obs(3)[0], 3);
  std::stringstream bad("garbage");
  EXPECT_FALSE(ReplayBuffer::Load(bad, 1).ok());
}

// density of a = tanh(u), u ~ N(mu, sd): N(atanh(a); mu, sd) / (1 - a^2)
TEST(SquashedGaussianTest, LogProbMatchesNumericalDensity) {
  for (auto [mu, ls] : std::vector<std::pair<float, float>>{{0.f, 0.f}, {0.7f, -1.f}, {-1.2f, 0.5f}}) {
    float sd = std::exp(ls);
    // (1) the density integrates to 1 over (-1, 1)
    const int kN = 200000;
    double integral = 0;
    for (int i = 0; i < kN; ++i) {
      double a = -1 + (i + 0.5) * 2.0 / kN;
      float eps = static_cast<float>((std::atanh(a) - mu) / sd);
      float act, s;
      double lp = SquashedGaussianSample(mu, ls, eps, &act, &s);
      integral += std::exp(lp) * 2.0 / kN;
      // (2) pointwise: the change-of-variables formula with a numerical
      // derivative of atanh
      if (i % 20000 == 0 && std::fabs(a) < 0.99) {
        double h = 1e-5;
        double dudx = (std::atanh(a + h) - std::atanh(a - h)) / (2 * h);
        double u = std::atanh(a);
        double ref = -0.5 * std::pow((u - mu) / sd, 2) - std::log(sd) -
                     0.5 * std::log(2 * M_PI) + std::log(dudx);
        EXPECT_NEAR(lp, ref, 2e-3) << "a=" << a;
        EXPECT_NEAR(act, a, 1e-5);
      }
    }
    EXPECT_NEAR(integral, 1.0, 2e-3) << "mu=" << mu << " log_std=" << ls;
    // (3) samples land in a bin as often as the density says
    std::mt19937_64 rng(1);
    std::normal_distribution<float> normal;
    int in_bin = 0;
    const int kSamples = 200000;
    for (int i = 0; i < kSamples; ++i) {
      float a, s;
      SquashedGaussianSample(mu, ls, normal(rng), &a, &s);
      in_bin += (a > 0.1f && a < 0.4f);
    }
    double p_bin = 0;
    for (int i = 0; i < 1000; ++i) {
      double a = 0.1 + (i + 0.5) * 0.3 / 1000;
      float eps = static_cast<float>((std::atanh(a) - mu) / sd);
      float act, s;
      p_bin += std::exp(SquashedGaussianSample(mu, ls, eps, &act, &s)) * 0.3 / 1000;
    }
    EXPECT_NEAR(static_cast<double>(in_bin) / kSamples, p_bin, 0.005);
  }
}

SacConfig SmallConfig() {
  SacConfig c;
  c.batch_size = 32;
  c.hidden_size = 32;
  c.seed = 7;
  return c;
}

void FillBatch(SacAgent& agent, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n;
  std::uniform_real_distribution<float> u(-1, 1);
  int B = agent.batch_size(), O = agent.obs_dim(), A = agent.act_dim();
  for (int i = 0; i < B * O; ++i) agent.batch_obs()[i] = n(rng), agent.batch_next_obs()[i] = n(rng);
  for (int i = 0; i < B * A; ++i) agent.batch_action()[i] = u(rng);
  for (int i = 0; i < B; ++i) agent.batch_reward()[i] = n(rng), agent.batch_done()[i] = (i % 7 == 0);
}

TEST(SacAgentTest, PolyakArithmetic) {
  SacConfig c = SmallConfig();
  c.tau = 0.1;
  c.target_update_interval = 2;
  SacAgent agent(c, 3, 2);
  const size_t n = agent.critic_layout().size;
  for (int step = 0; step < 3; ++step) {
    FillBatch(agent, step);
    std::vector<float> target0(agent.target_params(), agent.target_params() + n);
    agent.Update();
    const float* online = agent.critic_params();
    const float* target = agent.target_params();
    double max_err = 0;
    for (size_t i = 0; i < n; ++i) {
      // updates 0 and 2 move the targets, update 1 leaves them alone
      double want = step % 2 == 0 ? 0.9 * target0[i] + 0.1 * online[i] : target0[i];
      max_err = std::max(max_err, std::fabs(want - target[i]));
    }
    EXPECT_LT(max_err, 1e-6) << "update " << step;
  }
}

TEST(SacAgentTest, EntropyCoefficientMovesTowardTarget) {
  for (double target : {-20.0, 20.0}) {
    SacConfig c = SmallConfig();
    c.target_entropy = target;  // far below / above any reachable entropy
    SacAgent agent(c, 3, 2);
    double first_entropy = 0;
    for (int i = 0; i < 50; ++i) {
      FillBatch(agent, i);
      auto st = agent.Update();
      if (i == 0) first_entropy = st.entropy;
    }
    // entropy above target: alpha falls; below: alpha rises
    if (first_entropy > target)
      EXPECT_LT(agent.log_ent_coef(), -0.01);
    else
      EXPECT_GT(agent.log_ent_coef(), 0.01);
    EXPECT_GT(first_entropy, -20.0);
    EXPECT_LT(first_entropy, 20.0);
  }
}

TEST(SacAgentTest, SameSeedSameUpdates) {
  SacAgent a(SmallConfig(), 3, 2), b(SmallConfig(), 3, 2);
  for (int i = 0; i < 5; ++i) {
    FillBatch(a, i);
    FillBatch(b, i);
    auto sa = a.Update();
    auto sb = b.Update();
    EXPECT_EQ(sa.critic_loss, sb.critic_loss);
    EXPECT_EQ(sa.actor_loss, sb.actor_loss);
  }
  size_t n = a.actor_layout().size;
  EXPECT_TRUE(std::equal(a.actor_params(), a.actor_params() + n, b.actor_params()));
}

// A warm start's smaller step: the same gradient and moments, a step of
// exactly the given fraction (Adam's step is proportional to its rate)
TEST(SacAgentTest, SetLearningRateScalesTheNextAdamSteps) {
  SacAgent a(SmallConfig(), 3, 2), b(SmallConfig(), 3, 2);
  const double lr = SmallConfig().learning_rate;
  b.set_learning_rate(lr / 10);
  EXPECT_EQ(b.config().learning_rate, lr / 10);
  const size_t n = a.critic_layout().size;
  const std::vector<float> start(a.critic_params(), a.critic_params() + n);
  FillBatch(a, 3);
  FillBatch(b, 3);
  a.UpdateCritics();
  b.UpdateCritics();
  double moved_a = 0, moved_b = 0;
  for (size_t i = 0; i < n; ++i) {
    moved_a += std::fabs(a.critic_params()[i] - start[i]);
    moved_b += std::fabs(b.critic_params()[i] - start[i]);
  }
  ASSERT_GT(moved_a, 0);
  EXPECT_NEAR(moved_b / moved_a, 0.1, 0.002);
}

TEST(SacAgentTest, CheckpointRoundTripGivesIdenticalActionsAndUpdates) {
  SacAgent a(SmallConfig(), 3, 2);
  for (int i = 0; i < 5; ++i) FillBatch(a, i), a.Update();
  std::stringstream ss;
  a.Save(ss);
  SacConfig other = SmallConfig();
  other.seed = 99;  // different init, overwritten by Load
  SacAgent b(other, 3, 2);
  ASSERT_TRUE(b.Load(ss).ok());
  EXPECT_EQ(b.num_updates(), 5);
  double obs[3] = {0.3, -0.2, 1.0};
  float xa[2], xb[2];
  a.Act(obs, true, xa);
  b.Act(obs, true, xb);
  EXPECT_EQ(xa[0], xb[0]);
  EXPECT_EQ(xa[1], xb[1]);
  a.Act(obs, false, xa);  // stochastic: same generator state too
  b.Act(obs, false, xb);
  EXPECT_EQ(xa[0], xb[0]);
  FillBatch(a, 42);
  FillBatch(b, 42);
  EXPECT_EQ(a.Update().critic_loss, b.Update().critic_loss);
  // a file for another shape is refused with a message
  std::stringstream ss2;
  a.Save(ss2);
  SacAgent c(SmallConfig(), 4, 2);
  Status s = c.Load(ss2);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.error().find("obs 3"), std::string::npos);
}

TEST(PolicyTest, FileRoundTripGivesTheAgentsActions) {
  SacAgent agent(SmallConfig(), 3, 2);
  for (int i = 0; i < 3; ++i) FillBatch(agent, i), agent.Update();
  std::string dir = testing::MakeTempDir("aro_rl_policy");
  PolicyInfo info;
  info.obs_dim = 3;
  info.act_dim = 2;
  info.hidden = 32;
  info.action_low = {-1, 0};
  info.action_high = {1, 4};
  info.robot = "test";
  ASSERT_TRUE(Policy::Save(dir + "/policy.bin", info, agent.actor_params()).ok());
  auto policy = Policy::Load(dir + "/policy.bin");
  ASSERT_TRUE(policy.ok()) << policy.error();
  EXPECT_EQ(policy->info().robot, "test");
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n;
  for (int k = 0; k < 10; ++k) {
    double obs[3] = {n(rng), n(rng), n(rng)};
    float want[2], got[2];
    agent.Act(obs, true, want);
    policy->ActNormalized(obs, true, got);
    EXPECT_EQ(want[0], got[0]);
    EXPECT_EQ(want[1], got[1]);
    double env_action[2];
    policy->Act(obs, true, env_action);
    EXPECT_DOUBLE_EQ(env_action[1], 0 + 0.5 * (got[1] + 1.0) * 4);
  }
  // latency of one deterministic action, reported (the bench prints it too)
  double obs[3] = {0.1, 0.2, 0.3}, act[2];
  auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 2000; ++i) policy->Act(obs, false, act);
  double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / 2000;
  std::printf("policy act latency (hidden 32): %.1f us\n", us);
  EXPECT_LT(us, 1000);
  std::filesystem::resize_file(dir + "/policy.bin", 20);
  EXPECT_FALSE(Policy::Load(dir + "/policy.bin").ok());
  EXPECT_FALSE(Policy::Load(dir + "/missing.bin").ok());
  std::filesystem::remove_all(dir);
}

TEST(RecordsTest, JsonRoundTrip) {
  EpisodeRecord e;
  e.step = 10;
  e.ret = 1.5;
  e.length = 10;
  e.terms = {{"forward", 1.0}, {"ctrl", 0.5}};
  auto back = RecordFromJson(RecordToJson(e));
  ASSERT_TRUE(back.ok());
  auto* eb = std::get_if<EpisodeRecord>(&*back);
  ASSERT_NE(eb, nullptr);
  EXPECT_EQ(eb->step, 10);
  EXPECT_EQ(eb->terms.size(), 2u);
  LogRecord l;
  l.recent_return = std::nan("");  // becomes null in JSON, NaN again
  auto lb = RecordFromJson(RecordToJson(l));
  ASSERT_TRUE(lb.ok());
  EXPECT_TRUE(std::isnan(std::get<LogRecord>(*lb).recent_return));
  EXPECT_EQ(RecordToJson(EvalRecord{}).at("type"), "eval");
  EXPECT_FALSE(RecordFromJson(nlohmann::json{{"type", "nope"}}).ok());
}

}  // namespace
}  // namespace aro
