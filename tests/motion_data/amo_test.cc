// AMO's double-support problem (motion_data/amo/double_support.h): a reachable command is solved with the
// feet in place and the centre of mass over the support, and the pose holds in MuJoCo; an unreachable one
// is reported unsolved.
#include "motion_data/amo/double_support.h"

#include <gtest/gtest.h>

#include <random>

#include "envs/common/error.h"
#include "envs/mujoco/quat.h"
#include "test_util.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;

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

}  // namespace
}  // namespace mimicpool
