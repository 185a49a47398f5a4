#include "envs/robot/robot_checks.h"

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
  EXPECT_GT(s.time_up, 0.5) << "it should stand for a moment before tipping over";
}

TEST(RobotChecks, PhysicsBenchProducesRates) {
  auto robot = Robot::Load(LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig()));
  const auto rows = BenchPhysics(*robot, 2, 0.1);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_GT(rows[0].steps_per_second, 0);
  EXPECT_DOUBLE_EQ(rows[0].efficiency, 1.0);
}

}  // namespace
}  // namespace mimicpool
