// Checks of a robot model together with its gains and control settings (`mimicpool robot hold`).
#pragma once

#include <string>
#include <vector>

#include "envs/robot/robot.h"

namespace mimicpool {

struct JointSettling {
  std::string name;
  double start_error = 0;     // rad, initial offset from the target
  double settle_time = -1;    // s after which |error| stays below the tolerance; -1: never
  double error_at_1s = 0;     // rad
  double max_error_late = 0;  // rad, largest |error| from 1 s to the end
};

struct HoldResult {
  std::vector<JointSettling> joints;
  double tolerance = 0.05;
  bool passed = false;
  double wall_ms_per_policy_step = 0;  // cost of one 50 Hz control step (all substeps)
};

// Check (1): pelvis held fixed in the air, every joint started `offset` rad away from the default pose
// (towards the inside of its range), PD targets = default pose at the control rate. Passes when every
// joint is within `tolerance` of its target from 1 s to `duration` (which also rules out a growing
// oscillation).
HoldResult RunFixedBaseHold(const Robot& robot, double offset = 0.3, double duration = 2.0,
                            double tolerance = 0.05);

struct StandSample {
  double time = 0;      // s
  double height = 0;    // m, pelvis z
  double drift = 0;     // m, horizontal pelvis displacement
  double tilt = 0;      // rad, angle between pelvis z axis and world z
};

struct StandResult {
  double time_up = 0;  // s until the pelvis drops below half its height or tilts past 0.8 rad
  bool fell = false;
  std::vector<StandSample> samples;
};

// Check (2), informational: standing on the floor from the default pose under joint PD alone.
StandResult RunStanding(const Robot& robot, double duration = 5.0, double sample_every = 0.25);

// Puts the robot in its default pose with the feet resting on the floor (lowest foot point at z = 0).
void PlaceOnFloor(const Robot& robot, mjData* d);

}  // namespace mimicpool
