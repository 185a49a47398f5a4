#include "envs/robot/robot.h"

#include <gtest/gtest.h>

#include <random>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/robot/pd_controller.h"
#include "envs/robot/robot_checks.h"
#include "envs/robot/robot_mirror.h"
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
  // Every geom colliding with the floor: the most contacts any config can have.
  auto robot = Robot::Load(LoadRobotConfig(DefaultRobotConfig(), {"physics.floor_contacts=all"}));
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

// [physics] solver settings reach the model; unset keys keep the MJCF's <option>.
TEST(Robot, SolverSettingsOfTheConfigReachTheModel) {
  auto plain = Robot::Load(LoadRobotConfig(DefaultRobotConfig(), {"physics.jacobian=auto"}));
  EXPECT_EQ(plain->model()->opt.solver, mjSOL_NEWTON) << "the MJCF's default";
  EXPECT_EQ(plain->model()->opt.jacobian, mjJAC_AUTO);
  auto robot = Robot::Load(LoadRobotConfig(
      DefaultRobotConfig(), {"physics.solver=cg", "physics.cone=elliptic", "physics.jacobian=dense",
                             "physics.solver_iterations=7", "physics.solver_tolerance=1e-6"}));
  const mjOption& o = robot->model()->opt;
  EXPECT_EQ(o.solver, mjSOL_CG);
  EXPECT_EQ(o.cone, mjCONE_ELLIPTIC);
  EXPECT_EQ(o.jacobian, mjJAC_DENSE);
  EXPECT_EQ(o.iterations, 7);
  EXPECT_DOUBLE_EQ(o.tolerance, 1e-6);
  const std::string msg = ErrorOf([] { LoadRobotConfig(DefaultRobotConfig(), {"physics.solver=lcp"}); });
  EXPECT_NE(msg.find("physics.solver: expected one of \"newton\", \"cg\", \"pgs\", got \"lcp\""), std::string::npos)
      << msg;
  const std::string msg2 = ErrorOf([] { LoadRobotConfig(DefaultRobotConfig(), {"physics.floor_contacts=hands"}); });
  EXPECT_NE(msg2.find("physics.floor_contacts: expected one of \"all\", \"feet\""), std::string::npos) << msg2;
}

// floor_contacts = "feet": only the foot bodies' geoms collide. A robot standing on its feet moves exactly as
// with every geom colliding; once it has fallen, nothing but its feet touches the floor.
TEST(Robot, FloorContactsOfTheFeetOnly) {
  auto all = Robot::Load(LoadRobotConfig(DefaultRobotConfig(), {"physics.floor_contacts=all"}));
  auto feet = Robot::Load(LoadRobotConfig(DefaultRobotConfig(), {"physics.floor_contacts=feet"}));
  const mjModel* ma = all->model();
  const mjModel* mf = feet->model();
  auto collides = [](const mjModel* m, int g) { return m->geom_contype[g] != 0 || m->geom_conaffinity[g] != 0; };
  auto on_foot = [&](int g) {
    for (int b : feet->feet())
      if (mf->geom_bodyid[g] == b) return true;
    return false;
  };
  int dropped = 0;
  for (int g = 0; g < mf->ngeom; ++g) {
    if (mf->geom_bodyid[g] == 0 || on_foot(g)) {
      EXPECT_EQ(collides(mf, g), collides(ma, g)) << "geom " << g << ": the floor and the feet are unchanged";
    } else {
      EXPECT_FALSE(collides(mf, g)) << mj_id2name(mf, mjOBJ_GEOM, g);
      dropped += collides(ma, g);
    }
  }
  EXPECT_GT(dropped, 10) << "the shipped model's legs, torso, arms and head collide with the floor by default";
  // PD to the default pose: the robot stands on its feet for a while (the same trajectory to the last bit),
  // then falls over (DataIsSmallAndStackSuffices), and lies with nothing but its feet touching the floor.
  const PdGains gains = NominalGains(all->config());
  DataPtr da = MakeData(ma), df = MakeData(mf);
  PlaceOnFloor(*all, da.get());
  PlaceOnFloor(*feet, df.get());
  const int standing = static_cast<int>(0.3 / ma->opt.timestep);
  for (int s = 0; s < static_cast<int>(4.0 / ma->opt.timestep); ++s) {
    ApplyPd(*feet, gains, feet->config().default_pose.data(), nullptr, df.get());
    mj_step(mf, df.get());
    for (int c = 0; c < df->ncon; ++c) {
      const int g = df->contact[c].geom1 == 0 ? df->contact[c].geom2 : df->contact[c].geom1;
      ASSERT_TRUE(on_foot(g)) << "step " << s << ": " << mj_id2name(mf, mjOBJ_GEOM, g) << " touches the floor";
    }
    if (s >= standing) continue;
    ApplyPd(*all, gains, all->config().default_pose.data(), nullptr, da.get());
    mj_step(ma, da.get());
    for (int i = 0; i < ma->nq; ++i) ASSERT_EQ(da->qpos[i], df->qpos[i]) << "step " << s << ", qpos " << i;
  }
  EXPECT_LT(df->xpos[3 * feet->root_body() + 2], 0.4) << "the robot should have fallen over";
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

// The shipped mirror is a mirror of the shipped model: the mirrored pose puts every body where the mirror
// image of its other-side body is (forward kinematics, random joint angles), and joint ranges mirror too.
// Not to the last bit: the published G1 numbers the model carries are slightly asymmetric (the shoulders sit
// at y = +0.10022 and -0.10021 m; the waist and torso centres of mass lie up to 0.34 mm off the middle),
// measured here as 1e-5 m on body origins and 0.4 mm on centres of mass.
TEST(Robot, MirroredPoseIsTheMirrorImageOfThePose) {
  auto robot = Robot::Load(LoadRobotConfig(DefaultRobotConfig()));
  const RobotMirror mirror = MakeRobotMirror(robot->config());
  ASSERT_FALSE(mirror.empty());
  EXPECT_TRUE(mirror.joints.IsInvolution());
  const mjModel* m = robot->model();
  const int nj = robot->num_joints();
  for (int j = 0; j < nj; ++j) {
    const int jid = m->dof_jntid[robot->dof_adr()[j]], kid = m->dof_jntid[robot->dof_adr()[mirror.joints.index[j]]];
    const double s = mirror.joints.sign[j];
    const double lo = s > 0 ? m->jnt_range[2 * kid] : -m->jnt_range[2 * kid + 1];
    const double hi = s > 0 ? m->jnt_range[2 * kid + 1] : -m->jnt_range[2 * kid];
    EXPECT_NEAR(m->jnt_range[2 * jid], lo, 1e-9) << robot->config().joint_names[j];
    EXPECT_NEAR(m->jnt_range[2 * jid + 1], hi, 1e-9) << robot->config().joint_names[j];
  }
  auto other_side = [&](int b) {
    std::string n = mj_id2name(m, mjOBJ_BODY, b);
    for (auto [from, to] : {std::pair<std::string, std::string>{"left_", "right_"}, {"right_", "left_"}})
      if (n.rfind(from, 0) == 0) return mj_name2id(m, mjOBJ_BODY, (to + n.substr(from.size())).c_str());
    return b;
  };
  DataPtr d = MakeData(m), e = MakeData(m);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> angle(-0.6, 0.6);
  for (int trial = 0; trial < 5; ++trial) {
    double pos[3] = {0.3, 0.2, 0.8}, quat[4] = {0.9, 0.1, -0.2, 0.3};
    mju_normalize4(quat);
    std::vector<double> q(nj);
    for (double& v : q) v = angle(rng);
    auto place = [&](mjData* data, const double* p, const double* qt, const std::vector<double>& joints) {
      for (int k = 0; k < 3; ++k) data->qpos[k] = p[k];
      for (int k = 0; k < 4; ++k) data->qpos[3 + k] = qt[k];
      for (int j = 0; j < nj; ++j) data->qpos[robot->qpos_adr()[j]] = joints[j];
      mj_kinematics(m, data);
    };
    place(d.get(), pos, quat, q);
    MirrorPose(mirror, pos, quat, q.data());
    place(e.get(), pos, quat, q);
    for (int b = 1; b < m->nbody; ++b) {
      const int o = other_side(b);
      ASSERT_GE(o, 0) << mj_id2name(m, mjOBJ_BODY, b);
      EXPECT_DOUBLE_EQ(m->body_mass[b], m->body_mass[o]) << mj_id2name(m, mjOBJ_BODY, b);
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(e->xpos[3 * o + k], kMirrorVector[k] * d->xpos[3 * b + k], 2e-5)
            << mj_id2name(m, mjOBJ_BODY, b) << " axis " << k;
        EXPECT_NEAR(e->xipos[3 * o + k], kMirrorVector[k] * d->xipos[3 * b + k], 1e-3)
            << mj_id2name(m, mjOBJ_BODY, b) << " centre of mass, axis " << k;
      }
    }
  }
}

// ---- bad input ----

class RobotBadInput : public ::testing::Test {
 protected:
  // Writes a copy of the shipped config with `replace` substituted for every `find` (a joint renamed is
  // renamed in the mirror map too).
  std::string VariantConfig(const std::string& find, const std::string& replace) {
    std::string text = ReadText(DefaultRobotConfig());
    auto pos = text.find(find);
    EXPECT_NE(pos, std::string::npos) << find;
    for (; pos != std::string::npos; pos = text.find(find, pos + replace.size()))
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

TEST_F(RobotBadInput, MirrorDataThatIsNotAMirror) {
  std::string msg = LoadError(VariantConfig("mirror_feet = [\"right_ankle_roll_link\", \"left_ankle_roll_link\"]",
                                            "mirror_feet = [\"right_ankle_roll_link\", \"right_ankle_roll_link\"]"));
  EXPECT_NE(msg.find("robot.mirror_feet: left_ankle_roll_link becomes right_ankle_roll_link, which becomes "
                     "right_ankle_roll_link (mirroring twice must give left_ankle_roll_link back)"),
            std::string::npos)
      << msg;
  msg = LoadError(VariantConfig("mirror_signs = [\n  1, -1,", "mirror_signs = [\n  1, 1,"));
  EXPECT_NE(
      msg.find("robot.mirror_signs: left_hip_roll_joint and its mirror right_hip_roll_joint have different signs"),
      std::string::npos)
      << msg;
  // Values that differ between the sides (a one-sided gain experiment) load, without a mirror, and say why.
  const RobotConfig pose =
      LoadRobotConfig(VariantConfig("  0.0, -0.4, 0.0, 1.2, 0.0, 0.0, 0.0,", "  0.0, 0.4, 0.0, 1.2, 0.0, 0.0, 0.0,"));
  EXPECT_EQ(pose.mirror_unusable,
            "robot.default_pose is not mirror-symmetric at left_shoulder_roll_joint and right_shoulder_roll_joint");
  EXPECT_TRUE(MakeRobotMirror(pose).empty());
  const RobotConfig kd = LoadRobotConfig(DefaultRobotConfig(), {"robot.kd=[3,3,3,4,2,2, 3,3,3,4,2,3, 4,4,4, "
                                                                "5,5,5,5,1,1,1, 5,5,5,5,1,1,1]"});
  EXPECT_EQ(kd.mirror_unusable, "robot.kd differs between left_ankle_roll_joint and its mirror right_ankle_roll_joint");
  // A derived config that changes a list the mirror names (g1_reference.toml's key points) loads without a
  // mirror unless it gives its own map.
  const RobotConfig points =
      LoadRobotConfig(DefaultRobotConfig(),
                      {"robot.key_points=[\"left_palm\", \"right_palm\", \"left_elbow_link\", \"right_elbow_link\", "
                       "\"left_knee_link\", \"right_knee_link\", \"left_ankle_roll_link\", "
                       "\"right_ankle_roll_link\", \"torso_link\"]"});
  EXPECT_NE(points.mirror_unusable.find("robot.mirror_key_points: \"head\" is not in robot.key_points"),
            std::string::npos)
      << points.mirror_unusable;
  EXPECT_TRUE(MakeRobotMirror(points).empty());
  msg = LoadError(VariantConfig("mirror_signs = [\n  1, -1, -1, 1, 1, -1,", "mirror_signs = [\n  1, -1, -1, 1, 1, 2,"));
  EXPECT_NE(msg.find("robot.mirror_signs: expected 1 or -1 (joint left_ankle_roll_joint)"), std::string::npos) << msg;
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
