// Checks the shipped robot MJCF files against Gymnasium v4's compiled models
// (docs/spec-facts.md, sections 1-4; the per-element tables here are the
// record of those numbers): options, sizes, masses, inertias, joints,
// actuators, contacts and qpos0. Our files are rewrites, so these numbers
// are what makes them "the same robot".
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/common/paths.h"
#include "core/sim/robot.h"

namespace aro {
namespace {

constexpr double kMassTol = 1e-4;
// spec inertias are printed with 5 decimals
constexpr double kInertiaTol = 1e-5;
constexpr double kTight = 1e-9;
constexpr double kDeg = M_PI / 180.0;

ModelPtr LoadRobot(const std::string &name) {
  std::string path = AssetPath("robots/" + name + ".xml");
  char err[1000] = "";
  mjModel *m = mj_loadXML(path.c_str(), nullptr, err, sizeof(err));
  EXPECT_NE(m, nullptr) << path << ": " << err;
  // a compiler warning (e.g. about inertia) also counts as a failure
  EXPECT_STREQ(err, "") << path;
  return ModelPtr(m);
}

int Id(const mjModel *m, mjtObj type, const std::string &name) {
  int id = mj_name2id(m, type, name.c_str());
  EXPECT_GE(id, 0) << "missing object " << name;
  return id;
}

struct JointFact {
  std::string name;
  int type;
  bool limited;
  double lo, hi;  // radians (or metres), ignored when unlimited
  double damping, armature, stiffness;
  double axis[3];  // expected unit axis (ignored for free joints)
};

void ExpectJoints(const mjModel *m, const std::vector<JointFact> &facts) {
  ASSERT_EQ(m->njnt, static_cast<int>(facts.size()));
  for (int j = 0; j < m->njnt; ++j) {
    const JointFact &f = facts[j];
    SCOPED_TRACE("joint " + f.name);
    // joint order in the file is the qpos order the envs rely on
    EXPECT_EQ(Id(m, mjOBJ_JOINT, f.name), j);
    EXPECT_EQ(m->jnt_type[j], f.type);
    EXPECT_EQ(m->jnt_limited[j] != 0, f.limited);
    if (f.limited) {
      EXPECT_NEAR(m->jnt_range[2 * j], f.lo, 1e-12);
      EXPECT_NEAR(m->jnt_range[2 * j + 1], f.hi, 1e-12);
    }
    EXPECT_DOUBLE_EQ(m->jnt_stiffness[j], f.stiffness);
    int ndof = f.type == mjJNT_FREE ? 6 : (f.type == mjJNT_BALL ? 3 : 1);
    for (int k = 0; k < ndof; ++k) {
      int dof = m->jnt_dofadr[j] + k;
      EXPECT_DOUBLE_EQ(m->dof_damping[dof], f.damping);
      EXPECT_DOUBLE_EQ(m->dof_armature[dof], f.armature);
      EXPECT_DOUBLE_EQ(m->dof_frictionloss[dof], 0.0);
    }
    if (f.type != mjJNT_FREE) {
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(m->jnt_axis[3 * j + k], f.axis[k], 1e-12);
    }
  }
}

struct ActuatorFact {
  std::string joint;
  double gear;
  double lo, hi;
};

void ExpectActuators(const mjModel *m, const std::vector<ActuatorFact> &facts,
                     bool named) {
  ASSERT_EQ(m->nu, static_cast<int>(facts.size()));
  for (int a = 0; a < m->nu; ++a) {
    const ActuatorFact &f = facts[a];
    SCOPED_TRACE("actuator " + std::to_string(a) + " on " + f.joint);
    EXPECT_EQ(m->actuator_trntype[a], mjTRN_JOINT);
    EXPECT_EQ(m->actuator_trnid[2 * a], Id(m, mjOBJ_JOINT, f.joint));
    EXPECT_EQ(m->actuator_dyntype[a], mjDYN_NONE);
    EXPECT_EQ(m->actuator_gaintype[a], mjGAIN_FIXED);
    EXPECT_EQ(m->actuator_biastype[a], mjBIAS_NONE);
    EXPECT_DOUBLE_EQ(m->actuator_gear[6 * a], f.gear);
    for (int k = 1; k < 6; ++k) EXPECT_EQ(m->actuator_gear[6 * a + k], 0.0);
    EXPECT_TRUE(m->actuator_ctrllimited[a]);
    EXPECT_FALSE(m->actuator_forcelimited[a]);
    EXPECT_DOUBLE_EQ(m->actuator_ctrlrange[2 * a], f.lo);
    EXPECT_DOUBLE_EQ(m->actuator_ctrlrange[2 * a + 1], f.hi);
    const char *name = mj_id2name(m, mjOBJ_ACTUATOR, a);
    if (named) {
      ASSERT_NE(name, nullptr);
      EXPECT_EQ(std::string(name), f.joint);
    } else {
      EXPECT_EQ(name, nullptr);
    }
  }
}

void ExpectMass(const mjModel *m, const std::string &body, double mass) {
  EXPECT_NEAR(m->body_mass[Id(m, mjOBJ_BODY, body)], mass, kMassTol) << body;
}

void ExpectInertia(const mjModel *m, const std::string &body, double ixx,
                   double iyy, double izz, double tol = kInertiaTol) {
  int b = Id(m, mjOBJ_BODY, body);
  EXPECT_NEAR(m->body_inertia[3 * b], ixx, tol) << body;
  EXPECT_NEAR(m->body_inertia[3 * b + 1], iyy, tol) << body;
  EXPECT_NEAR(m->body_inertia[3 * b + 2], izz, tol) << body;
}

double TotalMass(const mjModel *m) {
  double total = 0;
  for (int b = 0; b < m->nbody; ++b) total += m->body_mass[b];
  return total;
}

void ExpectParent(const mjModel *m, const std::string &body,
                  const std::string &parent) {
  EXPECT_EQ(m->body_parentid[Id(m, mjOBJ_BODY, body)],
            Id(m, mjOBJ_BODY, parent))
      << body;
}

void ExpectFriction(const mjModel *m, int g, double slide, double spin,
                    double roll) {
  EXPECT_DOUBLE_EQ(m->geom_friction[3 * g], slide);
  EXPECT_DOUBLE_EQ(m->geom_friction[3 * g + 1], spin);
  EXPECT_DOUBLE_EQ(m->geom_friction[3 * g + 2], roll);
}

void ExpectSolimp(const mjModel *m, int g, const double (&v)[5]) {
  for (int k = 0; k < 5; ++k) EXPECT_DOUBLE_EQ(m->geom_solimp[5 * g + k], v[k]);
}

void ExpectSolref(const mjModel *m, int g, double a, double b) {
  EXPECT_DOUBLE_EQ(m->geom_solref[2 * g], a);
  EXPECT_DOUBLE_EQ(m->geom_solref[2 * g + 1], b);
}

void ExpectFloorPlane(const mjModel *m, double sx, double sy) {
  int floor = Id(m, mjOBJ_GEOM, "floor");
  EXPECT_EQ(m->geom_type[floor], mjGEOM_PLANE);
  EXPECT_EQ(m->geom_bodyid[floor], 0);
  EXPECT_EQ(m->geom_contype[floor], 1);
  EXPECT_EQ(m->geom_conaffinity[floor], 1);
  EXPECT_EQ(m->geom_condim[floor], 3);
  EXPECT_DOUBLE_EQ(m->geom_size[3 * floor], sx);
  EXPECT_DOUBLE_EQ(m->geom_size[3 * floor + 1], sy);
  for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(m->geom_pos[3 * floor + k], 0.0);
}

// dynamics-relevant global defaults shared by the three models
void ExpectCommonOptions(const mjModel *m) {
  EXPECT_DOUBLE_EQ(m->opt.tolerance, 1e-8);
  EXPECT_DOUBLE_EQ(m->opt.gravity[0], 0.0);
  EXPECT_DOUBLE_EQ(m->opt.gravity[1], 0.0);
  EXPECT_DOUBLE_EQ(m->opt.gravity[2], -9.81);
  EXPECT_EQ(m->opt.cone, mjCONE_PYRAMIDAL);
  EXPECT_EQ(m->opt.jacobian, mjJAC_AUTO);
  EXPECT_EQ(m->opt.disableflags, 0);
  EXPECT_EQ(m->opt.enableflags, 0);
  EXPECT_DOUBLE_EQ(m->opt.density, 0.0);
  EXPECT_DOUBLE_EQ(m->opt.viscosity, 0.0);
  EXPECT_EQ(m->nsensor, 0);
  EXPECT_EQ(m->neq, 0);
  EXPECT_EQ(m->nexclude, 0);
  EXPECT_EQ(m->npair, 0);
  EXPECT_EQ(m->nmocap, 0);
  EXPECT_EQ(m->na, 0);
  // videos are rendered from these files: a floor texture and a skybox
  bool has_skybox = false;
  for (int t = 0; t < m->ntex; ++t)
    has_skybox |= m->tex_type[t] == mjTEXTURE_SKYBOX;
  EXPECT_TRUE(has_skybox);
  EXPECT_GE(m->geom_matid[Id(m, mjOBJ_GEOM, "floor")], 0);
  // a light that follows the robot
  bool tracking_light = false;
  for (int l = 0; l < m->nlight; ++l) {
    tracking_light |= m->light_mode[l] == mjCAMLIGHT_TRACKCOM &&
                      m->light_bodyid[l] == Id(m, mjOBJ_BODY, "torso");
  }
  EXPECT_TRUE(tracking_light);
}

// steps like an env: hold a random action for frame_skip substeps, 1000 times;
// a MuJoCo warning (instability, contact buffer full) fails the test
void ExpectCleanRandomRollout(const mjModel *m, int frame_skip, uint32_t seed) {
  DataPtr d(mj_makeData(m));
  ASSERT_NE(d, nullptr);
  std::mt19937 rng(seed);
  for (int step = 0; step < 1000; ++step) {
    for (int a = 0; a < m->nu; ++a) {
      std::uniform_real_distribution<double> u(
          m->actuator_ctrlrange[2 * a], m->actuator_ctrlrange[2 * a + 1]);
      d->ctrl[a] = u(rng);
    }
    for (int k = 0; k < frame_skip; ++k) mj_step(m, d.get());
    mj_rnePostConstraint(m, d.get());
  }
  for (int i = 0; i < m->nq; ++i) EXPECT_TRUE(std::isfinite(d->qpos[i]));
  for (int i = 0; i < m->nv; ++i) EXPECT_TRUE(std::isfinite(d->qvel[i]));
  // the robot did move and time advanced as expected
  EXPECT_NEAR(d->time, 1000 * frame_skip * m->opt.timestep, 1e-9);
  double moved = 0;
  for (int i = 0; i < m->nq; ++i) moved += std::fabs(d->qpos[i] - m->qpos0[i]);
  EXPECT_GT(moved, 0.1);
}

// ---------------------------------------------------------------- Hopper-v4

TEST(ModelFactsTest, HopperOptionsAndSizes) {
  ModelPtr m = LoadRobot("hopper");
  ASSERT_TRUE(m);
  EXPECT_DOUBLE_EQ(m->opt.timestep, 0.002);
  EXPECT_EQ(m->opt.integrator, mjINT_RK4);
  EXPECT_EQ(m->opt.solver, mjSOL_NEWTON);
  EXPECT_EQ(m->opt.iterations, 100);
  ExpectCommonOptions(m.get());
  EXPECT_EQ(m->nq, 6);
  EXPECT_EQ(m->nv, 6);
  EXPECT_EQ(m->nu, 3);
  EXPECT_EQ(m->nbody, 5);
  EXPECT_EQ(m->njnt, 6);
  EXPECT_EQ(m->ngeom, 5);
  EXPECT_EQ(m->ntendon, 0);
  const double qpos0[6] = {0, 1.25, 0, 0, 0, 0};
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(m->qpos0[i], qpos0[i]) << i;
}

TEST(ModelFactsTest, HopperBodies) {
  ModelPtr m = LoadRobot("hopper");
  ASSERT_TRUE(m);
  ExpectParent(m.get(), "torso", "world");
  ExpectParent(m.get(), "thigh", "torso");
  ExpectParent(m.get(), "leg", "thigh");
  ExpectParent(m.get(), "foot", "leg");
  ExpectMass(m.get(), "torso", 3.665191);
  ExpectMass(m.get(), "thigh", 4.057891);
  ExpectMass(m.get(), "leg", 2.781357);
  ExpectMass(m.get(), "foot", 5.315575);
  EXPECT_NEAR(TotalMass(m.get()), 15.820013, kMassTol);
  ExpectInertia(m.get(), "torso", 0.06925, 0.06925, 0.00445);
  ExpectInertia(m.get(), "thigh", 0.09330, 0.09330, 0.00494);
  ExpectInertia(m.get(), "leg", 0.07230, 0.07230, 0.00218);
  ExpectInertia(m.get(), "foot", 0.10352, 0.10352, 0.00924);

  // global body origins in qpos0 (spec table)
  DataPtr d(mj_makeData(m.get()));
  mj_forward(m.get(), d.get());
  const double origin[4][3] = {
      {0, 0, 1.25}, {0, 0, 1.05}, {0, 0, 0.35}, {0.13, 0, 0}};
  for (int b = 1; b < 5; ++b) {
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(d->xpos[3 * b + k], origin[b - 1][k], kTight) << b;
  }
  // global joint anchors of the hinges (spec table)
  const char *hinge[4] = {"rooty", "thigh_joint", "leg_joint", "foot_joint"};
  const double anchor_z[4] = {1.25, 1.05, 0.6, 0.1};
  for (int i = 0; i < 4; ++i) {
    int j = Id(m.get(), mjOBJ_JOINT, hinge[i]);
    EXPECT_NEAR(d->xanchor[3 * j], 0.0, kTight) << hinge[i];
    EXPECT_NEAR(d->xanchor[3 * j + 2], anchor_z[i], kTight) << hinge[i];
  }
}

TEST(ModelFactsTest, HopperGeomsAndContacts) {
  ModelPtr m = LoadRobot("hopper");
  ASSERT_TRUE(m);
  ExpectFloorPlane(m.get(), 20, 20);
  int floor = Id(m.get(), mjOBJ_GEOM, "floor");
  EXPECT_DOUBLE_EQ(m->geom_size[3 * floor + 2], 0.125);
  ExpectFriction(m.get(), floor, 1, 0.005, 0.0001);

  const double solimp[5] = {0.8, 0.8, 0.01, 0.5, 2};
  struct G {
    const char *name;
    const char *body;
    double radius, half, slide;
  };
  const G geoms[4] = {{"torso_geom", "torso", 0.05, 0.2, 0.9},
                      {"thigh_geom", "thigh", 0.05, 0.225, 0.9},
                      {"leg_geom", "leg", 0.04, 0.25, 0.9},
                      {"foot_geom", "foot", 0.06, 0.195, 2.0}};
  for (const G &g : geoms) {
    SCOPED_TRACE(g.name);
    int id = Id(m.get(), mjOBJ_GEOM, g.name);
    EXPECT_EQ(m->geom_bodyid[id], Id(m.get(), mjOBJ_BODY, g.body));
    EXPECT_EQ(m->geom_type[id], mjGEOM_CAPSULE);
    EXPECT_NEAR(m->geom_size[3 * id], g.radius, kTight);
    EXPECT_NEAR(m->geom_size[3 * id + 1], g.half, kTight);
    ExpectFriction(m.get(), id, g.slide, 0.005, 0.0001);
    EXPECT_EQ(m->geom_condim[id], 1);
    EXPECT_EQ(m->geom_contype[id], 1);
    EXPECT_EQ(m->geom_conaffinity[id], 1);
  }
  for (int g = 0; g < m->ngeom; ++g) {
    EXPECT_DOUBLE_EQ(m->geom_margin[g], 0.001) << g;
    EXPECT_DOUBLE_EQ(m->geom_gap[g], 0.0) << g;
    ExpectSolimp(m.get(), g, solimp);
    ExpectSolref(m.get(), g, 0.02, 1);
  }
  // the foot capsule lies along x, centred at global (0.065, 0, 0.1)
  DataPtr d(mj_makeData(m.get()));
  mj_forward(m.get(), d.get());
  int foot = Id(m.get(), mjOBJ_GEOM, "foot_geom");
  EXPECT_NEAR(d->geom_xpos[3 * foot], 0.065, kTight);
  EXPECT_NEAR(d->geom_xpos[3 * foot + 2], 0.1, kTight);
  EXPECT_NEAR(std::fabs(d->geom_xmat[9 * foot + 2]), 1.0,
              kTight);  // local z along world x
}

TEST(ModelFactsTest, HopperJointsAndActuators) {
  ModelPtr m = LoadRobot("hopper");
  ASSERT_TRUE(m);
  ExpectJoints(
      m.get(),
      {
          {"rootx", mjJNT_SLIDE, false, 0, 0, 0, 0, 0, {1, 0, 0}},
          {"rootz", mjJNT_SLIDE, false, 0, 0, 0, 0, 0, {0, 0, 1}},
          {"rooty", mjJNT_HINGE, false, 0, 0, 0, 0, 0, {0, 1, 0}},
          {"thigh_joint",
           mjJNT_HINGE,
           true,
           -150 * kDeg,
           0,
           1,
           1,
           0,
           {0, -1, 0}},
          {"leg_joint", mjJNT_HINGE, true, -150 * kDeg, 0, 1, 1, 0, {0, -1, 0}},
          {"foot_joint",
           mjJNT_HINGE,
           true,
           -45 * kDeg,
           45 * kDeg,
           1,
           1,
           0,
           {0, -1, 0}},
      });
  // joint limits use MuJoCo's default solver parameters
  for (int j = 3; j < 6; ++j) {
    EXPECT_DOUBLE_EQ(m->jnt_solref[2 * j], 0.02);
    EXPECT_DOUBLE_EQ(m->jnt_solref[2 * j + 1], 1);
    const double solimp[5] = {0.9, 0.95, 0.001, 0.5, 2};
    for (int k = 0; k < 5; ++k)
      EXPECT_DOUBLE_EQ(m->jnt_solimp[5 * j + k], solimp[k]);
    EXPECT_DOUBLE_EQ(m->jnt_margin[j], 0.0);
  }
  ExpectActuators(m.get(),
                  {{"thigh_joint", 200, -1, 1},
                   {"leg_joint", 200, -1, 1},
                   {"foot_joint", 200, -1, 1}},
                  /*named=*/false);
}

// ----------------------------------------------------------- HalfCheetah-v4

TEST(ModelFactsTest, CheetahOptionsAndSizes) {
  ModelPtr m = LoadRobot("half_cheetah");
  ASSERT_TRUE(m);
  EXPECT_DOUBLE_EQ(m->opt.timestep, 0.01);
  EXPECT_EQ(m->opt.integrator, mjINT_EULER);
  EXPECT_EQ(m->opt.solver, mjSOL_NEWTON);
  EXPECT_EQ(m->opt.iterations, 100);
  ExpectCommonOptions(m.get());
  EXPECT_EQ(m->nq, 9);
  EXPECT_EQ(m->nv, 9);
  EXPECT_EQ(m->nu, 6);
  EXPECT_EQ(m->nbody, 8);
  EXPECT_EQ(m->njnt, 9);
  EXPECT_EQ(m->ngeom, 9);
  EXPECT_EQ(m->ntendon, 0);
  EXPECT_EQ(m->nstack, 300000);
  EXPECT_EQ(m->nuser_geom, 1);
  for (int i = 0; i < 9; ++i) EXPECT_DOUBLE_EQ(m->qpos0[i], 0.0) << i;
  for (int i = 0; i < 9; ++i) EXPECT_DOUBLE_EQ(m->qpos_spring[i], 0.0) << i;
}

TEST(ModelFactsTest, CheetahBodies) {
  ModelPtr m = LoadRobot("half_cheetah");
  ASSERT_TRUE(m);
  ExpectParent(m.get(), "torso", "world");
  ExpectParent(m.get(), "bthigh", "torso");
  ExpectParent(m.get(), "bshin", "bthigh");
  ExpectParent(m.get(), "bfoot", "bshin");
  ExpectParent(m.get(), "fthigh", "torso");
  ExpectParent(m.get(), "fshin", "fthigh");
  ExpectParent(m.get(), "ffoot", "fshin");
  ExpectMass(m.get(), "torso", 6.250209);
  ExpectMass(m.get(), "bthigh", 1.543515);
  ExpectMass(m.get(), "bshin", 1.587448);
  ExpectMass(m.get(), "bfoot", 1.095397);
  ExpectMass(m.get(), "fthigh", 1.438075);
  ExpectMass(m.get(), "fshin", 1.200837);
  ExpectMass(m.get(), "ffoot", 0.884519);
  // settotalmass rescales to exactly 14
  EXPECT_NEAR(TotalMass(m.get()), 14.0, 1e-9);
  // spec gives the torso inertia to 4 significant digits
  ExpectInertia(m.get(), "torso", 0.8971, 0.8857, 0.01796, 1e-4);
  int torso = Id(m.get(), mjOBJ_BODY, "torso");
  EXPECT_NEAR(m->body_ipos[3 * torso], 0.1524, 1e-4);
  EXPECT_NEAR(m->body_ipos[3 * torso + 1], 0.0, kTight);
  EXPECT_NEAR(m->body_ipos[3 * torso + 2], 0.0254, 1e-4);
  // torso sits at height 0.7 with rootz = 0
  EXPECT_DOUBLE_EQ(m->body_pos[3 * torso + 2], 0.7);
}

TEST(ModelFactsTest, CheetahGeomsAndContacts) {
  ModelPtr m = LoadRobot("half_cheetah");
  ASSERT_TRUE(m);
  ExpectFloorPlane(m.get(), 40, 40);
  const double solimp[5] = {0.0, 0.8, 0.01, 0.5, 2};
  for (int g = 0; g < m->ngeom; ++g) {
    SCOPED_TRACE(mj_id2name(m.get(), mjOBJ_GEOM, g));
    EXPECT_EQ(m->geom_contype[g], 1);
    // body geoms only collide with the floor
    EXPECT_EQ(m->geom_conaffinity[g], m->geom_bodyid[g] == 0 ? 1 : 0);
    EXPECT_EQ(m->geom_condim[g], 3);
    ExpectFriction(m.get(), g, 0.4, 0.1, 0.1);
    EXPECT_DOUBLE_EQ(m->geom_margin[g], 0.0);
    ExpectSolimp(m.get(), g, solimp);
    ExpectSolref(m.get(), g, 0.02, 1);
    if (g != Id(m.get(), mjOBJ_GEOM, "floor")) {
      EXPECT_EQ(m->geom_type[g], mjGEOM_CAPSULE);
      EXPECT_NEAR(m->geom_size[3 * g], 0.046, kTight);
    }
  }
  struct G {
    const char *name;
    double px, pz, half;
  };
  const G geoms[8] = {
      {"torso", 0, 0, 0.5},           {"head", 0.6, 0.1, 0.15},
      {"bthigh", 0.1, -0.13, 0.145},  {"bshin", -0.14, -0.07, 0.15},
      {"bfoot", 0.03, -0.097, 0.094}, {"fthigh", -0.07, -0.12, 0.133},
      {"fshin", 0.065, -0.09, 0.106}, {"ffoot", 0.045, -0.07, 0.07}};
  for (const G &g : geoms) {
    int id = Id(m.get(), mjOBJ_GEOM, g.name);
    EXPECT_NEAR(m->geom_pos[3 * id], g.px, kTight) << g.name;
    EXPECT_NEAR(m->geom_pos[3 * id + 2], g.pz, kTight) << g.name;
    EXPECT_NEAR(m->geom_size[3 * id + 1], g.half, kTight) << g.name;
  }
}

TEST(ModelFactsTest, CheetahJointsAndActuators) {
  ModelPtr m = LoadRobot("half_cheetah");
  ASSERT_TRUE(m);
  ExpectJoints(
      m.get(),
      {
          {"rootx", mjJNT_SLIDE, false, 0, 0, 0, 0, 0, {1, 0, 0}},
          {"rootz", mjJNT_SLIDE, false, 0, 0, 0, 0, 0, {0, 0, 1}},
          {"rooty", mjJNT_HINGE, false, 0, 0, 0, 0, 0, {0, 1, 0}},
          {"bthigh", mjJNT_HINGE, true, -0.52, 1.05, 6, 0.1, 240, {0, 1, 0}},
          {"bshin", mjJNT_HINGE, true, -0.785, 0.785, 4.5, 0.1, 180, {0, 1, 0}},
          {"bfoot", mjJNT_HINGE, true, -0.4, 0.785, 3, 0.1, 120, {0, 1, 0}},
          {"fthigh", mjJNT_HINGE, true, -1, 0.7, 4.5, 0.1, 180, {0, 1, 0}},
          {"fshin", mjJNT_HINGE, true, -1.2, 0.87, 3, 0.1, 120, {0, 1, 0}},
          {"ffoot", mjJNT_HINGE, true, -0.5, 0.5, 1.5, 0.1, 60, {0, 1, 0}},
      });
  for (int j = 3; j < 9; ++j) {
    EXPECT_DOUBLE_EQ(m->jnt_solref[2 * j], 0.02);
    EXPECT_DOUBLE_EQ(m->jnt_solref[2 * j + 1], 1);
    const double solimp[5] = {0.0, 0.8, 0.03, 0.5, 2};
    for (int k = 0; k < 5; ++k)
      EXPECT_DOUBLE_EQ(m->jnt_solimp[5 * j + k], solimp[k]);
    for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(m->jnt_pos[3 * j + k], 0.0);
  }
  ExpectActuators(m.get(),
                  {{"bthigh", 120, -1, 1},
                   {"bshin", 90, -1, 1},
                   {"bfoot", 60, -1, 1},
                   {"fthigh", 120, -1, 1},
                   {"fshin", 60, -1, 1},
                   {"ffoot", 30, -1, 1}},
                  /*named=*/true);
}

// -------------------------------------------------------------- Humanoid-v4

TEST(ModelFactsTest, HumanoidOptionsAndSizes) {
  ModelPtr m = LoadRobot("humanoid");
  ASSERT_TRUE(m);
  EXPECT_DOUBLE_EQ(m->opt.timestep, 0.003);
  EXPECT_EQ(m->opt.integrator, mjINT_RK4);
  EXPECT_EQ(m->opt.solver, mjSOL_PGS);
  EXPECT_EQ(m->opt.iterations, 50);
  ExpectCommonOptions(m.get());
  EXPECT_EQ(m->nq, 24);
  EXPECT_EQ(m->nv, 23);
  EXPECT_EQ(m->nu, 17);
  EXPECT_EQ(m->nbody, 14);
  EXPECT_EQ(m->njnt, 18);
  EXPECT_EQ(m->ngeom, 18);
  EXPECT_EQ(m->ntendon, 2);
  EXPECT_EQ(m->nkey, 5);
  EXPECT_EQ(m->nuser_geom, 1);
  std::vector<double> qpos0(24, 0.0);
  qpos0[2] = 1.4;
  qpos0[3] = 1.0;
  for (int i = 0; i < 24; ++i) EXPECT_DOUBLE_EQ(m->qpos0[i], qpos0[i]) << i;
}

TEST(ModelFactsTest, HumanoidBodies) {
  ModelPtr m = LoadRobot("humanoid");
  ASSERT_TRUE(m);
  struct B {
    const char *name;
    const char *parent;
    double mass;
  };
  const B bodies[13] = {
      {"torso", "world", 8.907462},
      {"lwaist", "torso", 2.261947},
      {"pelvis", "lwaist", 6.616194},
      {"right_thigh", "pelvis", 4.751751},
      {"right_shin", "right_thigh", 2.755696},
      {"right_foot", "right_shin", 1.767146},
      {"left_thigh", "pelvis", 4.751751},
      {"left_shin", "left_thigh", 2.755696},
      {"left_foot", "left_shin", 1.767146},
      {"right_upper_arm", "torso", 1.661080},
      {"right_lower_arm", "right_upper_arm", 1.229540},
      {"left_upper_arm", "torso", 1.661080},
      {"left_lower_arm", "left_upper_arm", 1.229540},
  };
  for (int i = 0; i < 13; ++i) {
    // body order is part of the observation layout (cinert, cvel, cfrc_ext)
    EXPECT_EQ(Id(m.get(), mjOBJ_BODY, bodies[i].name), i + 1);
    ExpectParent(m.get(), bodies[i].name, bodies[i].parent);
    ExpectMass(m.get(), bodies[i].name, bodies[i].mass);
  }
  EXPECT_NEAR(TotalMass(m.get()), 42.116030, kMassTol);
  // the two waist bodies carry the small pitch quat (1, 0, -0.002, 0),
  // normalized
  for (const char *name : {"lwaist", "pelvis"}) {
    int b = Id(m.get(), mjOBJ_BODY, name);
    double n = std::sqrt(1 + 0.002 * 0.002);
    EXPECT_NEAR(m->body_quat[4 * b], 1 / n, kTight) << name;
    EXPECT_NEAR(m->body_quat[4 * b + 2], -0.002 / n, kTight) << name;
  }
  int torso = Id(m.get(), mjOBJ_BODY, "torso");
  EXPECT_DOUBLE_EQ(m->body_pos[3 * torso + 2], 1.4);
}

TEST(ModelFactsTest, HumanoidGeomsAndContacts) {
  ModelPtr m = LoadRobot("humanoid");
  ASSERT_TRUE(m);
  ExpectFloorPlane(m.get(), 20, 20);
  int floor = Id(m.get(), mjOBJ_GEOM, "floor");
  EXPECT_DOUBLE_EQ(m->geom_size[3 * floor + 2], 0.125);
  ExpectFriction(m.get(), floor, 1, 0.1, 0.1);
  const double solimp[5] = {0.9, 0.95, 0.001, 0.5, 2};
  for (int g = 0; g < m->ngeom; ++g) {
    SCOPED_TRACE(mj_id2name(m.get(), mjOBJ_GEOM, g));
    EXPECT_EQ(m->geom_contype[g], 1);
    EXPECT_EQ(m->geom_conaffinity[g], 1);
    EXPECT_DOUBLE_EQ(m->geom_margin[g], 0.001);
    ExpectSolimp(m.get(), g, solimp);
    ExpectSolref(m.get(), g, 0.02, 1);
    if (g != floor) {
      EXPECT_EQ(m->geom_condim[g], 1);
      ExpectFriction(m.get(), g, 1, 0.005, 0.0001);
    }
  }
  struct G {
    const char *name;
    int type;
    double radius, half;  // half is 0 for spheres
  };
  const G geoms[17] = {
      {"torso1", mjGEOM_CAPSULE, 0.07, 0.07},
      {"head", mjGEOM_SPHERE, 0.09, 0},
      {"uwaist", mjGEOM_CAPSULE, 0.06, 0.06},
      {"lwaist", mjGEOM_CAPSULE, 0.06, 0.06},
      {"butt", mjGEOM_CAPSULE, 0.09, 0.07},
      {"right_thigh1", mjGEOM_CAPSULE, 0.06, 0},
      {"right_shin1", mjGEOM_CAPSULE, 0.049, 0.15},
      {"right_foot", mjGEOM_SPHERE, 0.075, 0},
      {"left_thigh1", mjGEOM_CAPSULE, 0.06, 0},
      {"left_shin1", mjGEOM_CAPSULE, 0.049, 0.15},
      {"left_foot", mjGEOM_SPHERE, 0.075, 0},
      {"right_uarm1", mjGEOM_CAPSULE, 0.04, 0},
      {"right_larm", mjGEOM_CAPSULE, 0.031, 0},
      {"right_hand", mjGEOM_SPHERE, 0.04, 0},
      {"left_uarm1", mjGEOM_CAPSULE, 0.04, 0},
      {"left_larm", mjGEOM_CAPSULE, 0.031, 0},
      {"left_hand", mjGEOM_SPHERE, 0.04, 0},
  };
  for (int i = 0; i < 17; ++i) {
    const G &g = geoms[i];
    int id = Id(m.get(), mjOBJ_GEOM, g.name);
    EXPECT_EQ(id, i + 1) << g.name;
    EXPECT_EQ(m->geom_type[id], g.type) << g.name;
    EXPECT_NEAR(m->geom_size[3 * id], g.radius, kTight) << g.name;
    if (g.half > 0) {
      EXPECT_NEAR(m->geom_size[3 * id + 1], g.half, kTight) << g.name;
    }
  }
  // fromto wins over size: arm capsules are 0.16*sqrt(3)/2 long, not 0.16
  const double arm_half = 0.08 * std::sqrt(3.0);
  for (const char *name : {"right_uarm1", "left_uarm1"}) {
    EXPECT_NEAR(m->geom_size[3 * Id(m.get(), mjOBJ_GEOM, name) + 1], arm_half,
                kTight);
  }
  EXPECT_NEAR(arm_half, 0.13856, 1e-5);
  const double thigh_half = 0.5 * std::sqrt(0.01 * 0.01 + 0.34 * 0.34);
  EXPECT_NEAR(m->geom_size[3 * Id(m.get(), mjOBJ_GEOM, "left_thigh1") + 1],
              thigh_half, kTight);
}

TEST(ModelFactsTest, HumanoidJoints) {
  ModelPtr m = LoadRobot("humanoid");
  ASSERT_TRUE(m);
  const double s6 = 1 / std::sqrt(6.0), s2 = 1 / std::sqrt(2.0);
  ExpectJoints(m.get(),
               {
                   {"root", mjJNT_FREE, false, 0, 0, 0, 0, 0, {0, 0, 0}},
                   {"abdomen_z",
                    mjJNT_HINGE,
                    true,
                    -45 * kDeg,
                    45 * kDeg,
                    5,
                    0.02,
                    20,
                    {0, 0, 1}},
                   {"abdomen_y",
                    mjJNT_HINGE,
                    true,
                    -75 * kDeg,
                    30 * kDeg,
                    5,
                    0.02,
                    10,
                    {0, 1, 0}},
                   {"abdomen_x",
                    mjJNT_HINGE,
                    true,
                    -35 * kDeg,
                    35 * kDeg,
                    5,
                    0.02,
                    10,
                    {1, 0, 0}},
                   {"right_hip_x",
                    mjJNT_HINGE,
                    true,
                    -25 * kDeg,
                    5 * kDeg,
                    5,
                    0.01,
                    10,
                    {1, 0, 0}},
                   {"right_hip_z",
                    mjJNT_HINGE,
                    true,
                    -60 * kDeg,
                    35 * kDeg,
                    5,
                    0.01,
                    10,
                    {0, 0, 1}},
                   {"right_hip_y",
                    mjJNT_HINGE,
                    true,
                    -110 * kDeg,
                    20 * kDeg,
                    5,
                    0.008,
                    20,
                    {0, 1, 0}},
                   {"right_knee",
                    mjJNT_HINGE,
                    true,
                    -160 * kDeg,
                    -2 * kDeg,
                    1,
                    0.006,
                    0,
                    {0, -1, 0}},
                   {"left_hip_x",
                    mjJNT_HINGE,
                    true,
                    -25 * kDeg,
                    5 * kDeg,
                    5,
                    0.01,
                    10,
                    {-1, 0, 0}},
                   {"left_hip_z",
                    mjJNT_HINGE,
                    true,
                    -60 * kDeg,
                    35 * kDeg,
                    5,
                    0.01,
                    10,
                    {0, 0, -1}},
                   {"left_hip_y",
                    mjJNT_HINGE,
                    true,
                    -110 * kDeg,
                    20 * kDeg,
                    5,
                    0.01,
                    20,
                    {0, 1, 0}},
                   {"left_knee",
                    mjJNT_HINGE,
                    true,
                    -160 * kDeg,
                    -2 * kDeg,
                    1,
                    0.006,
                    1,
                    {0, -1, 0}},
                   {"right_shoulder1",
                    mjJNT_HINGE,
                    true,
                    -85 * kDeg,
                    60 * kDeg,
                    1,
                    0.0068,
                    1,
                    {2 * s6, s6, s6}},
                   {"right_shoulder2",
                    mjJNT_HINGE,
                    true,
                    -85 * kDeg,
                    60 * kDeg,
                    1,
                    0.0051,
                    1,
                    {0, -s2, s2}},
                   {"right_elbow",
                    mjJNT_HINGE,
                    true,
                    -90 * kDeg,
                    50 * kDeg,
                    1,
                    0.0028,
                    0,
                    {0, -s2, s2}},
                   {"left_shoulder1",
                    mjJNT_HINGE,
                    true,
                    -60 * kDeg,
                    85 * kDeg,
                    1,
                    0.0068,
                    1,
                    {2 * s6, -s6, s6}},
                   {"left_shoulder2",
                    mjJNT_HINGE,
                    true,
                    -60 * kDeg,
                    85 * kDeg,
                    1,
                    0.0051,
                    1,
                    {0, s2, s2}},
                   {"left_elbow",
                    mjJNT_HINGE,
                    true,
                    -90 * kDeg,
                    50 * kDeg,
                    1,
                    0.0028,
                    0,
                    {0, -s2, -s2}},
               });
  // anchors in the body frame (spec table)
  struct A {
    const char *joint;
    const char *body;
    double z;
  };
  const A anchors[6] = {
      {"abdomen_z", "lwaist", 0.065},   {"abdomen_y", "lwaist", 0.065},
      {"abdomen_x", "pelvis", 0.1},     {"right_knee", "right_shin", 0.02},
      {"left_knee", "left_shin", 0.02}, {"right_hip_y", "right_thigh", 0}};
  for (const A &a : anchors) {
    int j = Id(m.get(), mjOBJ_JOINT, a.joint);
    EXPECT_EQ(m->jnt_bodyid[j], Id(m.get(), mjOBJ_BODY, a.body)) << a.joint;
    EXPECT_NEAR(m->jnt_pos[3 * j], 0, kTight) << a.joint;
    EXPECT_NEAR(m->jnt_pos[3 * j + 1], 0, kTight) << a.joint;
    EXPECT_NEAR(m->jnt_pos[3 * j + 2], a.z, kTight) << a.joint;
  }
  // limits use MuJoCo's default solver parameters
  const double solimp[5] = {0.9, 0.95, 0.001, 0.5, 2};
  for (int j = 1; j < m->njnt; ++j) {
    EXPECT_DOUBLE_EQ(m->jnt_solref[2 * j], 0.02);
    EXPECT_DOUBLE_EQ(m->jnt_solref[2 * j + 1], 1);
    for (int k = 0; k < 5; ++k)
      EXPECT_DOUBLE_EQ(m->jnt_solimp[5 * j + k], solimp[k]);
  }
}

TEST(ModelFactsTest, HumanoidTendonsAndActuators) {
  ModelPtr m = LoadRobot("humanoid");
  ASSERT_TRUE(m);
  const char *side[2] = {"left", "right"};
  for (int t = 0; t < 2; ++t) {
    std::string s = side[t];
    SCOPED_TRACE(s);
    EXPECT_EQ(Id(m.get(), mjOBJ_TENDON, s + "_hipknee"), t);
    EXPECT_EQ(m->tendon_num[t], 2);
    EXPECT_FALSE(m->tendon_limited[t]);
    EXPECT_DOUBLE_EQ(m->tendon_stiffness[t], 0.0);
    EXPECT_DOUBLE_EQ(m->tendon_damping[t], 0.0);
    EXPECT_DOUBLE_EQ(m->tendon_frictionloss[t], 0.0);
    int adr = m->tendon_adr[t];
    EXPECT_EQ(m->wrap_type[adr], mjWRAP_JOINT);
    EXPECT_EQ(m->wrap_objid[adr], Id(m.get(), mjOBJ_JOINT, s + "_hip_y"));
    EXPECT_DOUBLE_EQ(m->wrap_prm[adr], -1.0);
    EXPECT_EQ(m->wrap_type[adr + 1], mjWRAP_JOINT);
    EXPECT_EQ(m->wrap_objid[adr + 1], Id(m.get(), mjOBJ_JOINT, s + "_knee"));
    EXPECT_DOUBLE_EQ(m->wrap_prm[adr + 1], 1.0);
  }
  std::vector<ActuatorFact> acts;
  const std::pair<const char *, double> gears[17] = {
      {"abdomen_y", 100},      {"abdomen_z", 100},   {"abdomen_x", 100},
      {"right_hip_x", 100},    {"right_hip_z", 100}, {"right_hip_y", 300},
      {"right_knee", 200},     {"left_hip_x", 100},  {"left_hip_z", 100},
      {"left_hip_y", 300},     {"left_knee", 200},   {"right_shoulder1", 25},
      {"right_shoulder2", 25}, {"right_elbow", 25},  {"left_shoulder1", 25},
      {"left_shoulder2", 25},  {"left_elbow", 25}};
  for (const auto &[joint, gear] : gears)
    acts.push_back({joint, gear, -0.4, 0.4});
  ExpectActuators(m.get(), acts, /*named=*/true);
}

// --------------------------------------------------- every registered robot

// Random actions for a few episodes' worth of steps, at the robot's own
// frame skip: finite state, no MuJoCo warning.
class RandomRolloutTest : public ::testing::TestWithParam<std::string> {};

TEST_P(RandomRolloutTest, IsClean) {
  auto spec = FindRobot(GetParam());
  ASSERT_TRUE(spec.ok()) << spec.error();
  ModelPtr m = LoadRobot(GetParam());
  ASSERT_TRUE(m);
  ExpectCleanRandomRollout(m.get(), spec->frame_skip, /*seed=*/1);
}

INSTANTIATE_TEST_SUITE_P(Registry, RandomRolloutTest, ::testing::ValuesIn(RobotNames()),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

}  // namespace
}  // namespace aro
