#include "envs/robot/robot.h"

#include <gtest/gtest.h>

#include <random>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/robot/pd_controller.h"
#include "envs/robot/robot_checks.h"
#include "test_util.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::DefaultRobotConfig;
using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::TempDir;
using ::mimicpool::testing::WriteFile;

// The published G1 facts the shipped model and config must carry.
const std::vector<std::string> kG1Joints = {
    "left_hip_pitch_joint",     "left_hip_roll_joint",     "left_hip_yaw_joint",         "left_knee_joint",
    "left_ankle_pitch_joint",   "left_ankle_roll_joint",   "right_hip_pitch_joint",      "right_hip_roll_joint",
    "right_hip_yaw_joint",      "right_knee_joint",        "right_ankle_pitch_joint",    "right_ankle_roll_joint",
    "waist_yaw_joint",          "waist_roll_joint",        "waist_pitch_joint",          "left_shoulder_pitch_joint",
    "left_shoulder_roll_joint", "left_shoulder_yaw_joint", "left_elbow_joint",           "left_wrist_roll_joint",
    "left_wrist_pitch_joint",   "left_wrist_yaw_joint",    "right_shoulder_pitch_joint", "right_shoulder_roll_joint",
    "right_shoulder_yaw_joint", "right_elbow_joint",       "right_wrist_roll_joint",     "right_wrist_pitch_joint",
    "right_wrist_yaw_joint"};

TEST(Robot, ShippedModelLoadsWithTheG1Structure) {
  auto robot = Robot::Load(LoadRobotConfig(DefaultRobotConfig()));
  const mjModel* m = robot->model();
  EXPECT_EQ(m->nq, 36);
  EXPECT_EQ(m->nv, 35);
  EXPECT_EQ(m->nu, 29);
  EXPECT_EQ(m->nbody - 1, 30);
  EXPECT_EQ(m->nmesh, 0) << "the shipped model is primitive geometry only";
  ASSERT_EQ(robot->config().joint_names, kG1Joints);
  // The config's order is the model's qpos order: real G1 motion files replay unchanged.
  for (int i = 0; i < 29; ++i) {
    EXPECT_EQ(robot->qpos_adr()[i], 7 + i) << kG1Joints[i];
    EXPECT_EQ(std::string(mj_id2name(m, mjOBJ_JOINT, m->dof_jntid[robot->dof_adr()[i]])), kG1Joints[i]);
  }
}

TEST(Robot, TorqueLimitsMassAndRangesMatchConfigAndFacts) {
  auto robot = Robot::Load(LoadRobotConfig(DefaultRobotConfig()));
  const mjModel* m = robot->model();
  const RobotConfig& c = robot->config();
  for (int i = 0; i < 29; ++i) {
    const int a = robot->actuator()[i];
    EXPECT_DOUBLE_EQ(m->actuator_ctrlrange[2 * a + 1], c.torque_limit[i]) << c.joint_names[i];
    EXPECT_DOUBLE_EQ(m->actuator_ctrlrange[2 * a], -c.torque_limit[i]) << c.joint_names[i];
    EXPECT_TRUE(m->jnt_limited[m->dof_jntid[robot->dof_adr()[i]]]) << c.joint_names[i];
    EXPECT_GE(c.default_pose[i], robot->range_low()[i]);
    EXPECT_LE(c.default_pose[i], robot->range_high()[i]);
  }
  // Published limits (N m): hips 88/139/88, knee 139, ankles 50, waist 88/50/50, arms 25, wrist pitch/yaw 5.
  EXPECT_EQ(c.torque_limit[1], 139);
  EXPECT_EQ(c.torque_limit[3], 139);
  EXPECT_EQ(c.torque_limit[4], 50);
  EXPECT_EQ(c.torque_limit[12], 88);
  EXPECT_EQ(c.torque_limit[20], 5);
  // Sum of the published link masses.
  EXPECT_NEAR(robot->total_mass(), 33.34, 0.01);
  EXPECT_NEAR(robot->range_low()[3], -0.087267, 1e-6);  // knee
  EXPECT_NEAR(robot->range_high()[3], 2.8798, 1e-6);
  // Physics settings of the config are applied to the model.
  EXPECT_DOUBLE_EQ(m->opt.timestep, c.timestep);
}

// The robot facts the tasks read from robot data (not code) agree with the model and with each other.
TEST(Robot, ConfigFactsAgreeWithTheModel) {
  auto robot = Robot::Load(LoadRobotConfig(DefaultRobotConfig()));
  const mjModel* m = robot->model();
  const RobotConfig& c = robot->config();
  // Hands: the two wrist-yaw links, the last bodies of each arm chain.
  ASSERT_EQ(robot->hands().size(), 2u);
  for (int h : robot->hands()) {
    const std::string name = mj_id2name(m, mjOBJ_BODY, h);
    EXPECT_NE(name.find("wrist_yaw_link"), std::string::npos) << name;
    for (int b = 1; b < m->nbody; ++b) EXPECT_NE(m->body_parentid[b], h) << name << " is not an end effector";
  }
  // Feet: the ankle-roll links, with collision geoms.
  ASSERT_EQ(robot->feet().size(), 2u);
  EXPECT_FALSE(robot->foot_geoms().empty());
  // Joint weights of the tracking rewards: one per joint, left and right alike.
  ASSERT_EQ(c.tracking_joint_weights.size(), 29u);
  for (int j = 0; j < 6; ++j)
    EXPECT_EQ(c.tracking_joint_weights[j], c.tracking_joint_weights[6 + j]) << c.joint_names[j];
  for (int j = 15; j < 22; ++j)
    EXPECT_EQ(c.tracking_joint_weights[j], c.tracking_joint_weights[7 + j]) << c.joint_names[j];
  // The nominal root height is the pelvis height of the default pose standing on the floor.
  DataPtr d = MakeData(m);
  PlaceOnFloor(*robot, d.get());
  EXPECT_NEAR(d->qpos[m->jnt_qposadr[m->body_jntadr[robot->root_body()]] + 2], c.root_height, 0.01);
}

TEST(Robot, DataIsSmallAndStackSuffices) {
  auto robot = Robot::Load(LoadRobotConfig(DefaultRobotConfig()));
  const mjModel* m = robot->model();
  EXPECT_LT(DataBytes(m), 1u << 20) << "each mjData must stay well under 1 MB";
  // The worst case for the stack is the most contacts: the robot falls from standing (PD only) and lies on
  // the floor with many body parts touching it. MuJoCo 2.2 stops with an error (caught as a failed step) when
  // the stack runs out.
  DataPtr d = MakeData(m);
  PlaceOnFloor(*robot, d.get());
  const PdGains gains = NominalGains(robot->config());
  std::string err;
  int max_contacts = 0;
  for (int s = 0; s < static_cast<int>(4.0 / m->opt.timestep); ++s) {
    ApplyPd(*robot, gains, robot->config().default_pose.data(), nullptr, d.get());
    ASSERT_TRUE(Guarded([&] { mj_step(m, d.get()); }, &err)) << "step " << s << ": " << err;
    max_contacts = std::max(max_contacts, d->ncon);
  }
  EXPECT_LT(d->xpos[3 * robot->root_body() + 2], 0.4) << "the robot should have fallen over";
  EXPECT_GE(max_contacts, 6);
  EXPECT_EQ(d->warning[mjWARN_CNSTRFULL].number, 0);
  EXPECT_EQ(d->warning[mjWARN_CONTACTFULL].number, 0);
  EXPECT_LT(d->maxuse_stack, m->nstack / 2) << "stack use " << d->maxuse_stack << " of " << m->nstack << " mjtNums";
}

TEST(Robot, MatchesTheReferenceModelsMassesAndRanges) {
  REQUIRE_REFERENCE(ref_xml, "robots/g1_mjlab/g1.xml");
  auto robot = Robot::Load(LoadRobotConfig(DefaultRobotConfig()));
  ModelPtr ref = LoadModel(ref_xml);
  const mjModel* m = robot->model();
  for (int b = 1; b < m->nbody; ++b) {
    const char* name = mj_id2name(m, mjOBJ_BODY, b);
    const int rb = mj_name2id(ref.get(), mjOBJ_BODY, name);
    ASSERT_GE(rb, 0) << name;
    EXPECT_NEAR(m->body_mass[b], ref->body_mass[rb], 1e-6) << name;
  }
  for (int i = 0; i < 29; ++i) {
    const int rj = mj_name2id(ref.get(), mjOBJ_JOINT, kG1Joints[i].c_str());
    ASSERT_GE(rj, 0);
    EXPECT_NEAR(robot->range_low()[i], ref->jnt_range[2 * rj], 1e-9);
    EXPECT_NEAR(robot->range_high()[i], ref->jnt_range[2 * rj + 1], 1e-9);
  }
}

TEST(Robot, ForwardKinematicsAgreeWithTheReferenceWithin1cm) {
  REQUIRE_REFERENCE(ref_xml, "robots/g1_mjlab/g1.xml");
  auto robot = Robot::Load(LoadRobotConfig(DefaultRobotConfig()));
  ModelPtr ref = LoadModel(ref_xml);
  const mjModel* m = robot->model();
  DataPtr d = MakeData(m), rd = MakeData(ref.get());
  std::mt19937 rng(42);
  double worst = 0;
  for (int trial = 0; trial < 100; ++trial) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    // A random root pose (w-first quaternion) and random joints within their limits.
    double quat[4] = {u(rng), u(rng), u(rng), u(rng)};
    mju_normalize4(quat);
    for (mjData* x : {d.get(), rd.get()}) {
      x->qpos[0] = 0.3;
      x->qpos[1] = -0.2;
      x->qpos[2] = 0.8;
      for (int k = 0; k < 4; ++k) x->qpos[3 + k] = quat[k];
    }
    for (int i = 0; i < 29; ++i) {
      std::uniform_real_distribution<double> r(robot->range_low()[i], robot->range_high()[i]);
      const double q = r(rng);
      d->qpos[robot->qpos_adr()[i]] = q;
      const int rj = mj_name2id(ref.get(), mjOBJ_JOINT, kG1Joints[i].c_str());
      rd->qpos[ref->jnt_qposadr[rj]] = q;
    }
    mj_kinematics(m, d.get());
    mj_kinematics(ref.get(), rd.get());
    for (int b = 1; b < m->nbody; ++b) {
      const int rb = mj_name2id(ref.get(), mjOBJ_BODY, mj_id2name(m, mjOBJ_BODY, b));
      ASSERT_GE(rb, 0);
      double diff[3];
      mju_sub3(diff, d->xpos + 3 * b, rd->xpos + 3 * rb);
      worst = std::max(worst, mju_norm3(diff));
    }
  }
  EXPECT_LT(worst, 0.01) << "largest body-position difference " << worst << " m";
}

TEST(Robot, ReferenceModelRunsWithAConfigOfItsOwn) {
  REQUIRE_REFERENCE(ref_xml, "robots/g1_mjlab/g1_mj222_motors.xml");
  auto robot = Robot::Load(LoadRobotConfig(ResolveDataPath("configs/robots/g1_reference.toml")));
  EXPECT_EQ(robot->model()->nu, 29);
}

// ---- bad input ----

class RobotBadInput : public ::testing::Test {
 protected:
  // Writes a copy of the shipped config with `replace` substituted for `find`.
  std::string VariantConfig(const std::string& find, const std::string& replace) {
    std::string text = ReadText(DefaultRobotConfig());
    const auto pos = text.find(find);
    EXPECT_NE(pos, std::string::npos) << find;
    text.replace(pos, find.size(), replace);
    const std::string path = dir_.Path("robot.toml");
    WriteFile(path, text);
    return path;
  }
  std::string LoadError(const std::string& config_path) {
    return ErrorOf([&] { Robot::Load(LoadRobotConfig(config_path)); });
  }
  TempDir dir_;
};

TEST_F(RobotBadInput, MissingMjcf) {
  const std::string msg =
      LoadError(VariantConfig("mjcf = \"envs/assets/g1/g1.xml\"", "mjcf = \"/nonexistent/g1.xml\""));
  EXPECT_NE(msg.find("/nonexistent/g1.xml: MJCF file not found"), std::string::npos) << msg;
}

TEST_F(RobotBadInput, MalformedMjcf) {
  WriteFile(dir_.Path("broken.xml"), "<mujoco><worldbody><body name=\"a\"><geom size=\"0.1\"/></worldbody></mujoco>");
  const std::string msg =
      LoadError(VariantConfig("mjcf = \"envs/assets/g1/g1.xml\"", "mjcf = \"" + dir_.Path("broken.xml") + "\""));
  EXPECT_NE(msg.find("broken.xml: cannot load MJCF"), std::string::npos) << msg;
}

TEST_F(RobotBadInput, UnknownKey) {
  const std::string msg = LoadError(VariantConfig("action_scale = 0.5", "action_scale = 0.5\nacton_scale = 0.25"));
  EXPECT_NE(msg.find("robot.toml: unknown key 'robot.acton_scale'"), std::string::npos) << msg;
}

TEST_F(RobotBadInput, JointTheModelLacks) {
  const std::string msg = LoadError(VariantConfig("\"waist_yaw_joint\",", "\"waist_twist_joint\","));
  EXPECT_NE(msg.find("robot.joints[12] = \"waist_twist_joint\": the model has no such joint"), std::string::npos)
      << msg;
}

TEST_F(RobotBadInput, WrongNumberOfGains) {
  const std::string msg = LoadError(VariantConfig("kp = [\n  100,", "kp = [\n"));
  EXPECT_NE(msg.find("robot.toml: robot.kp: expected 29 numbers (one per entry of robot.joints), got 28"),
            std::string::npos)
      << msg;
}

TEST_F(RobotBadInput, KeyPointTheModelLacks) {
  const std::string msg = LoadError(VariantConfig("\"head\",", "\"hat\","));
  EXPECT_NE(msg.find("\"hat\" is neither a body nor a site"), std::string::npos) << msg;
}

TEST_F(RobotBadInput, BinaryReportsErrorsOnStderrWithNonZeroExit) {
  const std::string cfg = VariantConfig("action_scale = 0.5", "action_scale = \"half\"");
  std::string out;
  const int status =
      ::mimicpool::testing::RunCommand(std::string(MIMICPOOL_BINARY) + " robot info --robot " + cfg, &out);
  EXPECT_EQ(status, 1);
  EXPECT_NE(out.find("robot.action_scale: expected a number, got a string"), std::string::npos) << out;
}

}  // namespace
}  // namespace mimicpool
