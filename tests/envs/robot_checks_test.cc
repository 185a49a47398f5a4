#include "envs/robot/robot_checks.h"

#include <cmath>

#include <gtest/gtest.h>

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
  auto robot = Robot::Load(LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig(),
                                           {"physics.timestep=0.005", "physics.decimation=4"}));
  EXPECT_FALSE(RunFixedBaseHold(*robot).passed);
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
