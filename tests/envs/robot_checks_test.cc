#include "envs/robot/robot_checks.h"

#include <gtest/gtest.h>

#include <cmath>

#include "envs/mujoco/mj_util.h"
#include "envs/robot/pd_controller.h"
#include "envs/robot/physics_bench.h"
#include "test_util.h"

namespace mimicpool {
namespace {

TEST(RobotChecks, FixedBaseHoldPassesOnTheShippedModel) {
  auto robot = Robot::Load(LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig()));
  const HoldResult h = RunFixedBaseHold(*robot);
  EXPECT_TRUE(h.passed);
  for (const auto& j : h.joints) {
    EXPECT_LT(j.max_error_late, 0.05) << j.name;
    EXPECT_GE(j.settle_time, 0) << j.name;
  }
}

TEST(RobotChecks, HoldFailsWhenTheControlIsUnstable) {
  // Explicit PD at 5 ms with these gains rings: the check must be able to fail.
  auto robot =
      Robot::Load(LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig(),
                                  {"physics.timestep=0.005", "physics.decimation=4", "physics.pd_damping=explicit"}));
  EXPECT_FALSE(RunFixedBaseHold(*robot).passed);
}

TEST(RobotChecks, HoldPassesAt5msWithKdAsJointDamping) {
  // The same gains and step with the damping integrated implicitly by the Euler integrator settle.
  auto robot = Robot::Load(
      LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig(),
                      {"physics.timestep=0.005", "physics.decimation=4", "physics.pd_damping=euler_damping"}));
  EXPECT_EQ(robot->model()->opt.integrator, mjINT_EULER);
  EXPECT_TRUE(RunFixedBaseHold(*robot).passed);
}

TEST(RobotChecks, KdAsJointDampingAppliesTheSameBoundedPdTorqueAsExplicitPd) {
  const std::string cfg = ::mimicpool::testing::DefaultRobotConfig();
  auto expl = Robot::Load(LoadRobotConfig(cfg, {"physics.pd_damping=explicit"}));
  auto damp = Robot::Load(LoadRobotConfig(cfg, {"physics.pd_damping=euler_damping"}));
  const mjModel* m = damp->model();
  DataPtr de = MakeData(expl->model()), dd = MakeData(m);
  const int n = damp->num_joints();
  // Joints 0.2 rad off their default pose and moving at up to +-15 rad/s: some torques saturate.
  for (int j = 0; j < n; ++j) {
    for (mjData* d : {de.get(), dd.get()}) {
      d->qpos[damp->qpos_adr()[j]] = damp->config().default_pose[j] + (j % 2 ? 0.2 : -0.2);
      d->qvel[damp->dof_adr()[j]] = 15.0 * std::sin(1.7 * j);
    }
  }
  const PdGains gains = NominalGains(damp->config());
  const std::vector<double>& target = damp->config().default_pose;
  ApplyPd(*expl, gains, target.data(), nullptr, de.get());
  ApplyPd(*damp, gains, target.data(), nullptr, dd.get());
  mj_forward(m, dd.get());
  int saturated = 0;
  for (int j = 0; j < n; ++j) {
    const int a = damp->actuator()[j], v = damp->dof_adr()[j];
    EXPECT_DOUBLE_EQ(m->dof_damping[v], gains.kd[j]) << damp->config().joint_names[j];
    EXPECT_EQ(m->actuator_ctrllimited[a], 0) << "ApplyPd bounds the torque, not the ctrlrange";
    // The motor command plus MuJoCo's damping force is explicit PD's clipped torque.
    EXPECT_NEAR(dd->ctrl[a] + dd->qfrc_passive[v], de->ctrl[a], 1e-9) << damp->config().joint_names[j];
    EXPECT_LE(std::abs(dd->ctrl[a] + dd->qfrc_passive[v]), gains.torque_limit[j] + 1e-9);
    saturated += std::abs(de->ctrl[a]) >= gains.torque_limit[j] - 1e-9;
  }
  EXPECT_GT(saturated, 0) << "the case must exercise the torque limit";
}

TEST(RobotChecks, StandingStartsOnTheFloorAndFallsWithoutAPolicy) {
  auto robot = Robot::Load(LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig()));
  DataPtr d = MakeData(robot->model());
  PlaceOnFloor(*robot, d.get());
  EXPECT_NEAR(robot->LowestFootZ(d.get()), 0.0, 1e-9);
  const StandResult s = RunStanding(*robot, 4.0);
  ASSERT_FALSE(s.samples.empty());
  EXPECT_NEAR(s.samples.front().tilt, 0.0, 0.05) << "it starts upright";
  EXPECT_GT(s.time_up, 0.5) << "it should stand for a moment before tipping over";
  EXPECT_TRUE(s.fell) << "joint PD alone cannot balance the G1";
  EXPECT_LT(s.time_up, 4.0);
  EXPECT_LT(s.samples.back().height, 0.5 * s.samples.front().height) << "it ends on the floor";
}

TEST(RobotChecks, PhysicsBenchHasARowPerThreadCountWithItsEfficiency) {
  auto robot = Robot::Load(LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig()));
  const auto rows = BenchPhysics(*robot, 2, 0.1);
  ASSERT_EQ(rows.size(), 2u);
  for (int t = 0; t < 2; ++t) {
    EXPECT_EQ(rows[t].threads, t + 1);
    EXPECT_GE(rows[t].steps, 1000) << "each point runs at least 1000 steps per thread";
    EXPECT_TRUE(std::isfinite(rows[t].steps_per_second) && rows[t].steps_per_second > 0);
  }
  // Efficiency is the rate over threads x the one-thread rate (the values themselves are timings: not tested).
  EXPECT_DOUBLE_EQ(rows[1].efficiency, rows[1].steps_per_second / (2 * rows[0].steps_per_second));
}

}  // namespace
}  // namespace mimicpool
