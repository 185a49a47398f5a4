// What differs between the robot a policy was trained on and the robot it is run on (sim2sim): joint names
// and order must agree (else the policy's outputs drive the wrong joints), and every per-joint quantity that
// shapes the response to the same targets is compared and printed: PD gains, torque limits, armature,
// joint damping and friction loss, ranges, the default pose, action scale, control rate and mass. TWIST's
// users report that a mismatched armature alone breaks transfer.
#pragma once

#include <string>
#include <vector>

#include "envs/robot/robot.h"

namespace mimicpool {

struct RobotComparison {
  std::vector<std::string> mismatches;  // what makes the policy unusable on the target (joints, sizes)
  std::vector<std::string> rows;        // "quantity: what differs" lines, for the printout
  std::string Text(const std::string& trained_name, const std::string& target_name) const;
};

RobotComparison CompareRobots(const Robot& trained, const Robot& target);

// Throws an Error listing `c.mismatches` (naming the policy and the robot config) when there are any.
void CheckRobotsCompatible(const RobotComparison& c, const std::string& policy, const std::string& robot_config);

// Sim2sim: replaces `config`'s [robot] with the one of the robot config file `robot_config`, prints what
// differs between the robot `config` described and the new one, and throws the Error of
// CheckRobotsCompatible when the policy cannot drive it.
void SwitchRobot(Config* config, const std::string& robot_config, const std::string& policy);

}  // namespace mimicpool
