// Physics facts come from the recorded states alone: a half_cheetah turned
// on its back is upside down and lying (a fall, though it never
// terminates), motion is the centre of mass's, and an episode that ended
// unhealthy is a fall at its end.
#include "core/sim/physics_facts.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/sim/robot.h"

namespace aro {
namespace {

constexpr double kPi = 3.14159265358979323846;

// `steps` steps of the model's rest pose, its root pitched by `pitch`
// (the planar robots' third joint, rooty) and carried along x at `speed`
RecordedEpisode SlidingEpisode(const mjModel* m, int steps, double dt, double pitch, double speed) {
  RecordedEpisode ep;
  ep.dt = dt;
  ep.nq = m->nq;
  ep.nv = m->nv;
  ep.nu = m->nu;
  for (int s = 0; s <= steps; ++s) {
    std::vector<double> q(m->qpos0, m->qpos0 + m->nq);
    q[0] += speed * dt * s;
    q[2] += pitch;
    ep.qpos.push_back(q);
    ep.qvel.push_back(std::vector<double>(m->nv, 0.0));
    if (s < steps) {
      ep.action.push_back(std::vector<double>(m->nu, 0.0));
      ep.reward.push_back(0);
    }
  }
  return ep;
}

ModelPtr ModelOf(const std::string& robot) {
  auto spec = FindRobot(robot);
  EXPECT_TRUE(spec.ok()) << spec.error();
  auto model = LoadModel(spec->mjcf_path);
  EXPECT_TRUE(model.ok()) << model.error();
  return std::move(model).value();
}

TEST(PhysicsFactsTest, AFlippedCheetahIsUpsideDownFallenAndItsMotionIsMeasured) {
  ModelPtr m = ModelOf("half_cheetah");
  const double dt = 0.05;
  const RecordedEpisode upright = SlidingEpisode(m.get(), 100, dt, 0, 0.5);
  const RecordedEpisode flipped = SlidingEpisode(m.get(), 100, dt, kPi, -0.5);
  auto on_back = MeasurePhysicsFacts(m.get(), {flipped});
  ASSERT_TRUE(on_back.ok()) << on_back.error();
  EXPECT_EQ(on_back->root_body, "torso");
  EXPECT_DOUBLE_EQ(on_back->upside_down_fraction, 1.0);
  EXPECT_DOUBLE_EQ(on_back->upright_fraction, 0.0);
  EXPECT_NEAR(on_back->mean_tilt_deg, 180, 1e-6);
  EXPECT_EQ(on_back->fallen_episodes, 1);
  EXPECT_NEAR(on_back->mean_fall_time_s, 0, 1e-9);
  EXPECT_NEAR(on_back->displacement_m[0], -2.5, 1e-6);
  EXPECT_NEAR(on_back->mean_velocity[0], -0.5, 1e-6);
  EXPECT_NEAR(on_back->mean_duration_s, 5.0, 1e-9);
  EXPECT_EQ(on_back->foot_contact_fraction.size(), 2u);  // bfoot and ffoot
  EXPECT_TRUE(on_back->foot_contact_fraction.count("bfoot"));

  auto both = MeasurePhysicsFacts(m.get(), {upright, flipped});
  ASSERT_TRUE(both.ok()) << both.error();
  EXPECT_DOUBLE_EQ(both->upside_down_fraction, 0.5);
  EXPECT_DOUBLE_EQ(both->upright_fraction, 0.5);
  EXPECT_EQ(both->fallen_episodes, 1);
  EXPECT_NEAR(both->mean_velocity[0], 0, 1e-6);
  EXPECT_NEAR(both->heading_change_deg, 0, 1e-6);
  // the record keeps every fact
  const PhysicsFacts back = PhysicsFacts::FromJson(both->ToJson());
  EXPECT_EQ(back.ToJson(), both->ToJson());
  EXPECT_NE(both->Describe().find("upside down (over 120 deg) 50%"), std::string::npos)
      << both->Describe();
}

TEST(PhysicsFactsTest, AnEpisodeThatEndedUnhealthyIsAFallAtItsEnd) {
  ModelPtr m = ModelOf("hopper");
  RecordedEpisode ep = SlidingEpisode(m.get(), 40, 0.008, 0, 0);
  ep.terminated = true;
  // the rest pose holds the foot 4 cm above the floor: lowered into it, the
  // foot touches the ground in every state of this episode only
  for (std::vector<double>& q : ep.qpos) q[1] -= 0.05;
  auto facts = MeasurePhysicsFacts(m.get(), {ep, SlidingEpisode(m.get(), 40, 0.008, 0, 0)});
  ASSERT_TRUE(facts.ok()) << facts.error();
  EXPECT_EQ(facts->fallen_episodes, 1);
  EXPECT_NEAR(facts->mean_fall_time_s, 40 * 0.008, 1e-9);
  EXPECT_DOUBLE_EQ(facts->upright_fraction, 1.0);
  EXPECT_GT(facts->root_height_mean, 1.0);  // the hopper's torso stands at about 1.25 m
  ASSERT_TRUE(facts->foot_contact_fraction.count("foot"));
  EXPECT_DOUBLE_EQ(facts->foot_contact_fraction.at("foot"), 0.5);
}

TEST(PhysicsFactsTest, StatesOfAnotherModelAreAnError) {
  ModelPtr hopper = ModelOf("hopper"), cheetah = ModelOf("half_cheetah");
  auto facts = MeasurePhysicsFacts(cheetah.get(), {SlidingEpisode(hopper.get(), 5, 0.008, 0, 0)});
  EXPECT_FALSE(facts.ok());
  EXPECT_FALSE(MeasurePhysicsFacts(cheetah.get(), {}).ok());
}

}  // namespace
}  // namespace aro
