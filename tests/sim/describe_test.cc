// DescribeEnvironment's actuator lines: the actuator type and what it drives,
// for every transmission, on a small model.
#include "core/sim/describe.h"

#include <gtest/gtest.h>

#include <string>

#include "tests/support/test_support.h"

namespace aro {
namespace {

constexpr char kActuatorsXml[] = R"(
<mujoco>
  <worldbody>
    <site name="anchor" pos="0 0 0.5"/>
    <body name="arm" pos="0 0 0.3">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
      <site name="tip" pos="0.3 0 0"/>
      <body name="slider" pos="0.3 0 0">
        <joint name="slide" type="slide" axis="1 0 0"/>
        <geom type="box" size="0.02 0.02 0.02"/>
        <site name="crank" pos="0.02 0 0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="cable">
      <site site="anchor"/>
      <site site="tip"/>
    </spatial>
  </tendon>
  <actuator>
    <motor name="thrust" site="tip" gear="0 0 1 0 0 0"/>
    <position name="servo" joint="hinge" kp="10"/>
    <velocity name="spin" joint="hinge" kv="2"/>
    <motor name="crank" cranksite="crank" slidersite="tip" cranklength="0.1"/>
    <motor name="parent" jointinparent="slide"/>
    <!-- stateful actuators come last -->
    <muscle name="pull" tendon="cable"/>
    <general name="custom" joint="slide" dyntype="filter" dynprm="0.1"/>
  </actuator>
</mujoco>
)";

TEST(DescribeTest, ActuatorsNameTheirTypeAndTransmission) {
  mjModel* m = testing::LoadModelFromString(kActuatorsXml);
  ASSERT_NE(m, nullptr);
  RobotSpec spec;
  spec.name = "arm";
  std::string md = DescribeEnvironment(spec, m);
  mj_deleteModel(m);
  const char* expected[] = {
      "- action[0] `thrust` (motor) drives site `tip`, gear (0, 0, 1, 0, 0, 0)",
      "- action[1] `servo` (position servo, kp 10: the action is a target position) drives joint "
      "`hinge`",
      "- action[2] `spin` (velocity servo, kv 2: the action is a target velocity) drives joint "
      "`hinge`",
      "- action[3] `crank` (motor) drives a slider-crank (crank site `crank`, slider site `tip`)",
      "- action[4] `parent` (motor) drives joint `slide` (in the parent frame)",
      "- action[5] `pull` (muscle) drives tendon `cable`, gear 1,",
      "- action[6] `custom` (general) drives joint `slide`",
  };
  for (const char* line : expected) EXPECT_NE(md.find(line), std::string::npos) << line << "\n" << md;
  EXPECT_EQ(md.find("`?`"), std::string::npos) << md;
}

}  // namespace
}  // namespace aro
