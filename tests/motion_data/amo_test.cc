// AMO's double-support problem (motion_data/amo/double_support.h): a reachable command is solved with the
// feet in place and the centre of mass over the support, and the pose holds in MuJoCo; an unreachable one
// is reported unsolved.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "envs/common/error.h"
#include "envs/mujoco/quat.h"
#include "motion_data/amo/amo_dataset.h"
#include "motion_data/amo/amo_dataset_build.h"
#include "motion_data/amo/double_support.h"
#include "motion_data/motion_dataset.h"
#include "test_util.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::DefaultRobotConfig;
using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::ReadFile;
using ::mimicpool::testing::TempDir;

std::shared_ptr<const Robot> G1() { return Robot::Load(LoadRobotConfig(kDefaultRobotConfig)); }

DoubleSupportCommand Standing(const Robot& r) {
  DoubleSupportCommand c;
  c.arm_q.assign(r.config().default_pose.begin() + kAmoLowerJoints, r.config().default_pose.end());
  return c;
}

TEST(Quat, FromRollPitchYawInvertsToRollPitchYaw) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.4, 1.4);
  for (int i = 0; i < 100; ++i) {
    const double rpy[3] = {u(rng), u(rng), 2 * u(rng)};
    double q[4], back[3];
    quat::FromRollPitchYaw(rpy, q);
    quat::ToRollPitchYaw(q, back);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(back[k], rpy[k], 1e-9);
  }
}

TEST(ConvexPolygon, SignedDistanceInsideAndOutside) {
  const std::vector<double> square = {0, 0, 1, 0, 1, 1, 0, 1};
  EXPECT_NEAR(InsideConvexPolygon(square, 0.5, 0.5), 0.5, 1e-12);
  EXPECT_NEAR(InsideConvexPolygon(square, 0.9, 0.5), 0.1, 1e-12);
  EXPECT_NEAR(InsideConvexPolygon(square, 1.2, 0.5), -0.2, 1e-12);
}

TEST(DoubleSupport, AReachableCommandIsSolvedFeetStayAndThePoseHolds) {
  const auto robot = G1();
  DoubleSupportSolver solver(robot, DoubleSupportOptions());
  DoubleSupportCommand c = Standing(*robot);
  c.height_m = 0.68;
  c.torso_rpy[1] = 0.4;   // bend forward
  c.torso_rpy[2] = 0.3;   // and turn
  c.arm_q[3] = 0.3;       // left elbow
  const DoubleSupportResult r = solver.Solve(c);
  EXPECT_TRUE(r.solved) << "feet " << r.foot_error_m << " m / " << r.foot_rot_error_rad << " rad, torso "
                        << r.torso_error_rad << " rad, height " << r.height_error_m << " m, CoM margin "
                        << r.com_margin_m << " m, " << r.iterations << " iterations";
  EXPECT_LT(r.foot_error_m, 0.003);
  EXPECT_LT(r.torso_error_rad, 0.05);
  EXPECT_LT(r.height_error_m, 0.01);
  EXPECT_GT(r.com_margin_m, 0.01);
  ASSERT_EQ(r.lower.size(), 15u);
  for (int j = 0; j < kAmoLowerJoints; ++j) {
    EXPECT_GE(r.lower[j], robot->range_low()[j] - 1e-9);
    EXPECT_LE(r.lower[j], robot->range_high()[j] + 1e-9);
  }
  const HoldResult h = HoldPose(*robot, r.qpos, 2.0);
  EXPECT_TRUE(h.held) << "drift " << h.root_drift_m << " m, height " << h.height_drift_m << " m, torso "
                      << h.torso_drift_rad << " rad, foot lift " << h.foot_lift_m << " m";
}

TEST(DoubleSupport, AnUnreachableCommandIsReportedUnsolved) {
  const auto robot = G1();
  DoubleSupportSolver solver(robot, DoubleSupportOptions());
  DoubleSupportCommand c = Standing(*robot);
  c.height_m = 1.2;  // above the legs' length
  const DoubleSupportResult r = solver.Solve(c);
  EXPECT_FALSE(r.solved);
  EXPECT_GT(r.height_error_m, 0.2);
  c = Standing(*robot);
  c.arm_q.pop_back();
  EXPECT_NE(ErrorOf([&] { solver.Solve(c); }).find("13 arm joint angles, the robot has 14"), std::string::npos);
}

// A small arm-motion dataset: the default pose with the arms swinging, 40 frames.
std::string ArmMotions(const TempDir& dir, const Robot& r, int frames = 40) {
  MotionDataset ds;
  ds.robot = r.config().name;
  ds.joint_names = r.config().joint_names;
  MotionClip c;
  c.name = "arms";
  c.fps = 30;
  for (int f = 0; f < frames; ++f) {
    c.root_pos.insert(c.root_pos.end(), {0, 0, 0.79});
    c.root_quat.insert(c.root_quat.end(), {1, 0, 0, 0});
    std::vector<double> q = r.config().default_pose;
    q[15] += 0.6 * std::sin(0.2 * f);   // left shoulder pitch
    q[18] += 0.4 * std::sin(0.13 * f);  // left elbow
    q[22] -= 0.5 * std::sin(0.17 * f);  // right shoulder pitch
    c.joint_pos.insert(c.joint_pos.end(), q.begin(), q.end());
  }
  if (frames > 0) ds.clips.push_back(c);
  const std::string path = dir.Path(frames > 0 ? "arms.h5" : "empty.h5");
  WriteDataset(path, ds);
  return path;
}

AmoDatasetOptions SmallDataset(const std::string& arms, const std::string& out) {
  AmoDatasetOptions o;
  o.out = out;
  o.samples = 24;
  o.arm_motions = {arms};
  o.hold_s = 0.3;
  o.robot_config = DefaultRobotConfig();
  return o;
}

TEST(AmoDataset, WritesEveryRowAndReadsBack) {
  TempDir dir;
  const auto robot = G1();
  const AmoDatasetOptions o = SmallDataset(ArmMotions(dir, *robot), dir.Path("amo.h5"));
  ASSERT_EQ(BuildAmoDataset(o), 0);
  EXPECT_FALSE(std::filesystem::exists(o.out + ".journal"));
  EXPECT_TRUE(std::filesystem::exists(dir.Path("amo_report.txt")));
  const AmoDataset ds = ReadAmoDataset(o.out);
  ASSERT_EQ(ds.rows(), 24u);
  EXPECT_EQ(ds.joint_names, robot->config().joint_names);
  int solved = 0;
  for (size_t i = 0; i < ds.rows(); ++i) {
    const double* in = &ds.inputs[i * kAmoInputs];
    EXPECT_GE(in[0], 0.5);  // height within AMO's range
    EXPECT_LE(in[0], 0.8);
    EXPECT_GE(in[2], -0.52);  // pitch
    EXPECT_LE(in[2], 1.57);
    EXPECT_EQ(in[4], ds.arm_q[i * 14 + 0]);  // left shoulder pitch is arm joint 0
    EXPECT_EQ(in[7], ds.arm_q[i * 14 + 3]);  // left elbow
    EXPECT_EQ(in[8], ds.arm_q[i * 14 + 7]);  // right shoulder pitch
    solved += ds.solved[i];
    if (ds.solved[i]) {
      EXPECT_LT(ds.residuals[i * kAmoResiduals + 0], 0.003);  // feet in place
      EXPECT_GT(ds.residuals[i * kAmoResiduals + 4], 0.01);   // CoM inside the support
      EXPECT_NE(ds.held[i], -1);
    } else {
      EXPECT_EQ(ds.held[i], -1);
    }
  }
  EXPECT_GT(solved, 12);
  // The report's single-axis reach: the default stance turns and bends both ways.
  const std::string report = ReadFile(dir.Path("amo_report.txt"));
  EXPECT_NE(report.find("single-axis reach"), std::string::npos) << report;
}

TEST(AmoDataset, AnInterruptedRunResumesToTheSameFile) {
  TempDir dir;
  const auto robot = G1();
  const std::string arms = ArmMotions(dir, *robot);
  AmoDatasetOptions whole = SmallDataset(arms, dir.Path("whole.h5"));
  whole.reach_scan = false;
  ASSERT_EQ(BuildAmoDataset(whole), 0);
  AmoDatasetOptions part = SmallDataset(arms, dir.Path("part.h5"));
  part.reach_scan = false;
  part.stop_after = 10;
  EXPECT_EQ(BuildAmoDataset(part), 130);
  EXPECT_FALSE(std::filesystem::exists(part.out));
  ASSERT_TRUE(std::filesystem::exists(part.out + ".journal"));
  {  // a kill in the middle of a record leaves a torn tail
    std::ofstream j(part.out + ".journal", std::ios::app | std::ios::binary);
    j << "torn";
  }
  AmoDatasetOptions other = part;
  other.stop_after = 0;
  other.seed = 2;
  EXPECT_NE(ErrorOf([&] { BuildAmoDataset(other); }).find("the interrupted run had other options"), std::string::npos);
  part.stop_after = 0;
  ASSERT_EQ(BuildAmoDataset(part), 0);
  const AmoDataset a = ReadAmoDataset(whole.out), b = ReadAmoDataset(part.out);
  EXPECT_EQ(a.inputs, b.inputs);
  EXPECT_EQ(a.lower, b.lower);
  EXPECT_EQ(a.solved, b.solved);
  EXPECT_EQ(a.held, b.held);
}

TEST(AmoDataset, RefusesBadInputs) {
  TempDir dir;
  const auto robot = G1();
  AmoDatasetOptions o = SmallDataset(ArmMotions(dir, *robot, 0), dir.Path("amo.h5"));
  EXPECT_NE(ErrorOf([&] { BuildAmoDataset(o); }).find("empty.h5: no frames to take arm poses from"), std::string::npos);
  o = SmallDataset(ArmMotions(dir, *robot), dir.Path("amo.h5"));
  o.ranges.pitch = {1.0, -0.5};
  EXPECT_NE(ErrorOf([&] { BuildAmoDataset(o); }).find("--pitch: MIN 1.000000 is above MAX -0.500000"),
            std::string::npos);
  o.ranges = AmoCommandRanges();
  o.samples = 0;
  EXPECT_NE(ErrorOf([&] { BuildAmoDataset(o); }).find("--samples: expected at least 1"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadAmoDataset(o.arm_motions[0]); }).find("expected \"mimicpool-amo-dataset\""),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadAmoDataset(dir.Path("none.h5")); }).find("none.h5: no such file"), std::string::npos);
}

}  // namespace
}  // namespace mimicpool
