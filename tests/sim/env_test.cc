// Environment semantics against Gymnasium v4 (docs/spec-facts.md, sections 1-4).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

#include "core/sim/describe.h"
#include "core/sim/env.h"
#include "core/sim/episode.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

std::unique_ptr<Env> MakeEnv(const std::string& name) {
  auto env = Env::Create(name);
  EXPECT_TRUE(env.ok()) << env.error();
  return env.ok() ? std::move(env).value() : nullptr;
}

std::vector<double> RandomAction(const Env& e, std::mt19937_64& rng) {
  std::vector<double> a(e.act_dim());
  for (int i = 0; i < e.act_dim(); ++i) {
    std::uniform_real_distribution<double> u(e.action_low()[i], e.action_high()[i]);
    a[i] = u(rng);
  }
  return a;
}

TEST(RegistryTest, ListsTheThreeRobots) {
  EXPECT_EQ(RobotNames(), (std::vector<std::string>{"hopper", "half_cheetah", "humanoid"}));
}

TEST(RegistryTest, UnknownRobotNamesTheKnownOnes) {
  auto r = FindRobot("walker");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("unknown robot 'walker'"), std::string::npos);
  EXPECT_NE(r.error().find("hopper"), std::string::npos);
}

struct DimCase {
  const char* robot;
  int obs;
  int act;
  double dt;
  double low;
  double high;
};

class DimensionsTest : public ::testing::TestWithParam<DimCase> {};

TEST_P(DimensionsTest, ObservationActionAndTiming) {
  const DimCase& c = GetParam();
  auto env = MakeEnv(c.robot);
  ASSERT_TRUE(env);
  EXPECT_EQ(env->obs_dim(), c.obs);
  EXPECT_EQ(static_cast<int>(env->spec().obs_labels.size()), c.obs);
  EXPECT_EQ(env->act_dim(), c.act);
  EXPECT_NEAR(env->dt(), c.dt, 1e-12);
  for (int i = 0; i < c.act; ++i) {
    EXPECT_DOUBLE_EQ(env->action_low()[i], c.low);
    EXPECT_DOUBLE_EQ(env->action_high()[i], c.high);
  }
  EXPECT_EQ(env->max_episode_steps(), 1000);
}

INSTANTIATE_TEST_SUITE_P(Robots, DimensionsTest,
                         ::testing::Values(DimCase{"hopper", 11, 3, 0.008, -1, 1},
                                           DimCase{"half_cheetah", 17, 6, 0.05, -1, 1},
                                           DimCase{"humanoid", 376, 17, 0.015, -0.4, 0.4}),
                         [](const ::testing::TestParamInfo<DimCase>& info) {
                           return std::string(info.param.robot);
                         });

TEST(ObservationTest, HopperIndicesMeanWhatGymnasiumSays) {
  auto env = MakeEnv("hopper");
  ASSERT_TRUE(env);
  env->Reset();
  const mjData* d = env->data();
  const double* obs = env->observation();
  EXPECT_DOUBLE_EQ(obs[0], d->qpos[1]);  // torso height, not x
  EXPECT_NEAR(obs[0], 1.25, 0.006);
  EXPECT_DOUBLE_EQ(obs[4], d->qpos[5]);
  // velocities are clipped to [-10, 10]
  std::vector<double> qpos(d->qpos, d->qpos + 6), qvel(6, 0.0);
  qvel[0] = 25.0;
  env->SetState(qpos.data(), qvel.data());
  EXPECT_DOUBLE_EQ(env->observation()[5], 10.0);
}

TEST(ObservationTest, HumanoidBlocksInGymnasiumOrder) {
  auto env = MakeEnv("humanoid");
  ASSERT_TRUE(env);
  env->Reset();
  const mjModel* m = env->model();
  const mjData* d = env->data();
  const double* obs = env->observation();
  EXPECT_DOUBLE_EQ(obs[0], d->qpos[2]);            // torso z
  EXPECT_NEAR(obs[1] * obs[1] + obs[2] * obs[2] + obs[3] * obs[3] + obs[4] * obs[4], 1.0, 1e-12);  // unit quaternion after mj_forward
  EXPECT_DOUBLE_EQ(obs[22], d->qvel[0]);           // qvel block starts at 22
  EXPECT_DOUBLE_EQ(obs[45 + 10 * 1 + 9], m->body_mass[1]);  // cinert torso mass
  EXPECT_EQ(obs[45], 0.0);                          // world rows are zero
}

TEST(RewardTest, HopperStandardRewardMatchesHandComputation) {
  auto env = MakeEnv("hopper");
  ASSERT_TRUE(env);
  env->Seed(3);
  env->Reset();
  double x_before = env->data()->qpos[0];
  std::vector<double> a = {0.5, -0.25, 0.1};
  StepOutcome o = env->Step(a.data());
  double x_after = env->data()->qpos[0];
  double expected = (x_after - x_before) / 0.008 + 1.0 - 1e-3 * (0.25 + 0.0625 + 0.01);
  EXPECT_NEAR(o.reward, expected, 1e-12);
  ASSERT_EQ(env->last_terms().count(), 3);
  EXPECT_STREQ(env->last_terms().name(0), "forward");
  EXPECT_NEAR(env->last_terms().value(2), -1e-3 * 0.3225, 1e-15);
}

TEST(RewardTest, HalfCheetahStandardReward) {
  auto env = MakeEnv("half_cheetah");
  ASSERT_TRUE(env);
  env->Reset();
  double x_before = env->data()->qpos[0];
  std::vector<double> a = {1, -1, 0.5, 0, 0, 0.2};
  StepOutcome o = env->Step(a.data());
  double expected = (env->data()->qpos[0] - x_before) / 0.05 - 0.1 * (1 + 1 + 0.25 + 0.04);
  EXPECT_NEAR(o.reward, expected, 1e-12);
  EXPECT_FALSE(o.terminated);
}

TEST(RewardTest, HumanoidStandardRewardUsesMassCenterOfXipos) {
  auto env = MakeEnv("humanoid");
  ASSERT_TRUE(env);
  env->Reset();
  const mjModel* m = env->model();
  auto mass_center_x = [&](const mjData* d) {
    double sx = 0, sm = 0;
    for (int b = 0; b < m->nbody; ++b) {
      sx += m->body_mass[b] * d->xipos[3 * b];
      sm += m->body_mass[b];
    }
    return sx / sm;
  };
  double before = mass_center_x(env->data());
  std::vector<double> a(17, 0.2);
  StepOutcome o = env->Step(a.data());
  double after = mass_center_x(env->data());
  double expected = 1.25 * (after - before) / 0.015 + 5.0 - 0.1 * 17 * 0.04;
  EXPECT_NEAR(o.reward, expected, 1e-9);
}

TEST(TerminationTest, HopperTerminatesWhenUnhealthyAndNotBefore) {
  auto env = MakeEnv("hopper");
  ASSERT_TRUE(env);
  env->Reset();
  std::vector<double> zero(3, 0.0);
  // healthy at rest
  EXPECT_FALSE(env->Step(zero.data()).terminated);
  // tilt the torso past 0.2 rad: unhealthy on the next step
  std::vector<double> qpos(env->data()->qpos, env->data()->qpos + 6), qvel(6, 0.0);
  qpos[2] = 0.19;
  env->SetState(qpos.data(), qvel.data());
  EXPECT_FALSE(env->Step(zero.data()).terminated);
  qpos[2] = 0.25;
  env->SetState(qpos.data(), qvel.data());
  StepOutcome o = env->Step(zero.data());
  EXPECT_TRUE(o.terminated);
  // v4 quirk: the terminating step still pays healthy = 1
  EXPECT_DOUBLE_EQ(env->last_terms().value(1), 1.0);
  // the health rule itself: too low, and a joint speed beyond 100 (unclipped)
  qpos[2] = 0;
  qpos[1] = 0.69;
  env->SetState(qpos.data(), qvel.data());
  EXPECT_FALSE(env->spec().is_healthy(env->model(), env->data()));
  qpos[1] = 1.25;
  qvel[4] = 150;
  env->SetState(qpos.data(), qvel.data());
  EXPECT_FALSE(env->spec().is_healthy(env->model(), env->data()));
  qvel[4] = 50;
  env->SetState(qpos.data(), qvel.data());
  EXPECT_TRUE(env->spec().is_healthy(env->model(), env->data()));
}

TEST(TerminationTest, HumanoidHeightWindow) {
  auto env = MakeEnv("humanoid");
  ASSERT_TRUE(env);
  env->Reset();
  std::vector<double> zero(17, 0.0);
  EXPECT_FALSE(env->Step(zero.data()).terminated);
  std::vector<double> qpos(env->data()->qpos, env->data()->qpos + 24), qvel(23, 0.0);
  qpos[2] = 0.9;
  env->SetState(qpos.data(), qvel.data());
  EXPECT_TRUE(env->Step(zero.data()).terminated);
}

TEST(TerminationTest, HalfCheetahNeverTerminatesButTruncatesAt1000) {
  auto env = MakeEnv("half_cheetah");
  ASSERT_TRUE(env);
  env->Reset();
  std::mt19937_64 rng(1);
  StepOutcome o;
  int steps = 0;
  do {
    auto a = RandomAction(*env, rng);
    o = env->Step(a.data());
    ++steps;
    ASSERT_FALSE(o.terminated);
  } while (!o.truncated);
  EXPECT_EQ(steps, 1000);
}

TEST(TerminationTest, CustomTerminationReplacesTheDefault) {
  auto env = MakeEnv("half_cheetah");
  ASSERT_TRUE(env);
  env->SetTermination([](const StepView& s) { return s.step() >= 4; });
  env->Reset();
  std::vector<double> zero(6, 0.0);
  for (int i = 0; i < 4; ++i) EXPECT_FALSE(env->Step(zero.data()).terminated);
  EXPECT_TRUE(env->Step(zero.data()).terminated);
}

// reset noise: bounds and family (uniform: flat histogram, bounded; Gaussian:
// excess kurtosis near 0 and values beyond 2 sigma)
TEST(ResetTest, NoiseBoundsAndDistributionFamily) {
  struct Case {
    const char* robot;
    double qpos_scale;
    double qvel_scale;
    bool qvel_gaussian;
  };
  for (Case c : {Case{"hopper", 5e-3, 5e-3, false}, Case{"half_cheetah", 0.1, 0.1, true},
                 Case{"humanoid", 1e-2, 1e-2, false}}) {
    SCOPED_TRACE(c.robot);
    auto env = MakeEnv(c.robot);
    ASSERT_TRUE(env);
    const mjModel* m = env->model();
    env->Seed(42);
    std::vector<double> qpos_noise, qvel_noise;
    for (int ep = 0; ep < 400; ++ep) {
      env->Reset();
      for (int i = 0; i < m->nq; ++i) {
        // skip the humanoid quaternion, which mj_forward renormalizes
        if (std::string(c.robot) == "humanoid" && i >= 3 && i < 7) continue;
        qpos_noise.push_back(env->data()->qpos[i] - m->qpos0[i]);
      }
      for (int i = 0; i < m->nv; ++i) qvel_noise.push_back(env->data()->qvel[i]);
    }
    auto moments = [](const std::vector<double>& x, double* var, double* kurt) {
      double mean = 0;
      for (double v : x) mean += v;
      mean /= x.size();
      double m2 = 0, m4 = 0;
      for (double v : x) {
        m2 += (v - mean) * (v - mean);
        m4 += std::pow(v - mean, 4);
      }
      m2 /= x.size();
      m4 /= x.size();
      *var = m2;
      *kurt = m4 / (m2 * m2) - 3.0;
    };
    double var, kurt;
    for (double v : qpos_noise) ASSERT_LE(std::fabs(v), c.qpos_scale + 1e-12);
    moments(qpos_noise, &var, &kurt);
    EXPECT_NEAR(var, c.qpos_scale * c.qpos_scale / 3.0, 0.15 * c.qpos_scale * c.qpos_scale / 3.0);
    EXPECT_NEAR(kurt, -1.2, 0.15);  // uniform
    moments(qvel_noise, &var, &kurt);
    if (c.qvel_gaussian) {
      EXPECT_NEAR(var, c.qvel_scale * c.qvel_scale, 0.15 * c.qvel_scale * c.qvel_scale);
      EXPECT_NEAR(kurt, 0.0, 0.3);  // Gaussian
      double max_abs = 0;
      for (double v : qvel_noise) max_abs = std::max(max_abs, std::fabs(v));
      EXPECT_GT(max_abs, 2.5 * c.qvel_scale);
    } else {
      for (double v : qvel_noise) ASSERT_LE(std::fabs(v), c.qvel_scale + 1e-12);
      EXPECT_NEAR(kurt, -1.2, 0.15);
    }
  }
}

TEST(DeterminismTest, SameSeedSameTrajectory) {
  for (const auto& name : RobotNames()) {
    SCOPED_TRACE(name);
    auto run = [&](uint64_t seed) {
      auto env = MakeEnv(name);
      env->Seed(seed);
      env->Reset();
      std::mt19937_64 rng(seed);
      std::vector<double> trace;
      for (int t = 0; t < 200; ++t) {
        auto a = RandomAction(*env, rng);
        StepOutcome o = env->Step(a.data());
        trace.push_back(o.reward);
        for (int i = 0; i < env->obs_dim(); ++i) trace.push_back(env->observation()[i]);
        if (o.terminated || o.truncated) env->Reset();
      }
      return trace;
    };
    EXPECT_EQ(run(7), run(7));
    EXPECT_NE(run(7), run(8));
  }
}

// the MJPC-style smoke test: every registered robot steps headless, with no
// MuJoCo warning
TEST(SmokeTest, EveryRobotSteps1000RandomActionsFinite) {
  for (const auto& name : RobotNames()) {
    SCOPED_TRACE(name);
    auto env = MakeEnv(name);
    ASSERT_TRUE(env);
    std::mt19937_64 rng(0);
    env->Reset();
    for (int t = 0; t < 1000; ++t) {
      auto a = RandomAction(*env, rng);
      StepOutcome o = env->Step(a.data());
      ASSERT_TRUE(std::isfinite(o.reward));
      for (int i = 0; i < env->obs_dim(); ++i) ASSERT_TRUE(std::isfinite(env->observation()[i]));
      if (o.terminated || o.truncated) env->Reset();
    }
  }
}

TEST(GenericRobotTest, ModelWrittenInTheTest) {
  std::string dir = testing::MakeTempDir();
  std::string path = dir + "/slider.xml";
  std::ofstream(path) << R"(<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="cart" pos="0 0 0.1">
      <joint name="slide" type="slide" axis="1 0 0" limited="true" range="-2 2"/>
      <geom type="box" size="0.1 0.1 0.1" mass="1"/>
    </body>
  </worldbody>
  <actuator><motor joint="slide" ctrllimited="true" ctrlrange="-3 3"/></actuator>
</mujoco>)";
  auto env = Env::Create(path);
  ASSERT_TRUE(env.ok()) << env.error();
  Env& e = **env;
  EXPECT_TRUE(e.spec().generic);
  EXPECT_EQ(e.spec().name, "slider");
  EXPECT_EQ(e.obs_dim(), 2);
  EXPECT_EQ(e.act_dim(), 1);
  EXPECT_DOUBLE_EQ(e.action_low()[0], -3);
  EXPECT_DOUBLE_EQ(e.action_high()[0], 3);
  double a = 3;
  StepOutcome o = e.Step(&a);
  EXPECT_EQ(o.reward, 0.0);  // no default reward
  EXPECT_FALSE(o.terminated);
  EXPECT_GT(e.observation()[1], 0.0);  // pushed forward
  std::string md = DescribeEnvironment(e.spec(), e.model());
  EXPECT_NE(md.find("`slide`"), std::string::npos);
  // the box of half-size 0.1 centred at z 0.1: extent and centre of mass
  EXPECT_NE(md.find("z [0.000, 0.200]"), std::string::npos) << md;
  EXPECT_NE(md.find("centre of mass: (0.000, 0.000, 0.100)"), std::string::npos) << md;
}

TEST(GenericRobotTest, DebianSampleHumanoid) {
  const std::string path = "/usr/share/mujoco/model/humanoid/humanoid.xml";
  if (!std::ifstream(path)) GTEST_SKIP() << "libmujoco-samples is not installed";
  auto env = Env::Create(path);
  ASSERT_TRUE(env.ok()) << env.error();
  EXPECT_EQ((*env)->obs_dim(), (*env)->model()->nq + (*env)->model()->nv);
  std::vector<double> zero((*env)->act_dim(), 0.0);
  for (int i = 0; i < 50; ++i) (*env)->Step(zero.data());
  EXPECT_TRUE(std::isfinite((*env)->observation()[0]));
}

TEST(GenericRobotTest, BrokenMjcfGivesMujocosMessage) {
  std::string dir = testing::MakeTempDir();
  std::string path = dir + "/broken.xml";
  std::ofstream(path) << "<mujoco><worldbody><body><geom size=\"0.1\"/></bod></worldbody></mujoco>";
  auto env = Env::Create(path);
  ASSERT_FALSE(env.ok());
  EXPECT_NE(env.error().find("MuJoCo could not load"), std::string::npos);
  EXPECT_NE(env.error().find("XML"), std::string::npos) << env.error();
}

TEST(StepViewTest, BodiesJointsAndContactsByName) {
  auto env = MakeEnv("hopper");
  ASSERT_TRUE(env);
  env->Reset();
  std::vector<double> zero(3, 0.0);
  for (int i = 0; i < 100; ++i) env->Step(zero.data());
  const StepView& v = env->view();
  Body torso = v.body("torso");
  ASSERT_TRUE(torso.valid());
  EXPECT_DOUBLE_EQ(torso.pos().z, env->data()->xpos[3 * torso.id() + 2]);
  EXPECT_NEAR(v.joint("rootz").pos(), env->data()->qpos[1], 0);
  EXPECT_TRUE(v.body("foot").touches_floor());  // standing on its foot after settling
  EXPECT_FALSE(v.body("torso").touches_floor());
  EXPECT_FALSE(v.body("no_such_body").valid());
  EXPECT_TRUE(std::isnan(v.body("no_such_body").pos().x));
  EXPECT_EQ(v.step(), 99);
  EXPECT_NEAR(v.dt(), 0.008, 1e-15);
  // linear velocity from cvel agrees with finite differences of the com
  Vec3 fd = (torso.com() - torso.com_before()) / v.dt();
  EXPECT_NEAR(torso.linvel().x, fd.x, 0.05);
}

TEST(EpisodeTest, SaveLoadRoundTrip) {
  RecordedEpisode e;
  e.robot = "hopper";
  e.dt = 0.008;
  e.nq = 2;
  e.nv = 1;
  e.nu = 1;
  e.qpos = {{0, 1}, {0.1, 1.1}};
  e.qvel = {{0}, {0.5}};
  e.action = {{0.3}};
  e.reward = {1.5};
  e.terms["forward"] = {0.5};
  std::string path = testing::MakeTempDir() + "/ep.json";
  ASSERT_TRUE(SaveEpisode(path, e).ok());
  auto back = LoadEpisode(path);
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_EQ(back->qpos, e.qpos);
  EXPECT_EQ(back->terms.at("forward"), e.terms.at("forward"));
  EXPECT_DOUBLE_EQ(back->total_return(), 1.5);
  std::ofstream(path) << "{\"robot\": 1}";
  EXPECT_FALSE(LoadEpisode(path).ok());
}

}  // namespace
}  // namespace aro
