// What `serve` writes back to Redis each control step: mimicpool's own keys (state_<prefix> as a JSON
// object, targets_<prefix>, status_<prefix>) and the keys of the stack it serves, as their high levels read
// them (REFERENCE.md):
// - TWIST: `state_body_g1`, a flat list: root angular velocity in the root frame x 0.25 (3), roll, pitch, the
//   joint angles minus the default pose (J), the joint velocities x 0.05 with the ankles' zeroed (J), the last
//   action (J), for the policy's J joints in its order.
// - TWIST2: `state_body_<robot>` (root angular velocity in the root frame (3), roll, pitch, the 29 joint
//   angles in the G1's order: 34), `state_hand_left_<robot>`, `state_hand_right_<robot>` (7 each) and
//   `state_neck_<robot>` (2), `t_state` (ms since the epoch), and `motion_start_signal` "1" while serving,
//   `motion_exit_signal` "1" once stopped. mimicpool's G1 has no hand or neck joints: their state keys echo
//   the last command received (zeros before the first).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "envs/robot/robot_sim.h"

namespace mimicpool {

struct PublishedState {
  double t_s = 0;  // simulated time
  const char* status = "";
  const RobotState* robot = nullptr;
  const std::vector<double>* targets = nullptr;      // rad
  const std::vector<double>* last_action = nullptr;  // policy units
  const std::vector<double>* hands[3] = {nullptr, nullptr, nullptr};  // left, right, neck commands (may be empty)
};

class StatePublisher {
 public:
  // `stack`: "twist" or "twist2"; `joint_names` and `default_pose` in the policy's order.
  StatePublisher(std::string stack, std::string prefix, std::string robot_suffix,
                 const std::vector<std::string>& joint_names, std::vector<double> default_pose);
  // The keys and values of one step.
  std::vector<std::pair<std::string, std::string>> Step(const PublishedState& s) const;
  // Once at the start ("1" start) and at the end ("1" exit) of serving: TWIST2's motion signals.
  std::vector<std::pair<std::string, std::string>> Signals(bool serving) const;

 private:
  std::string stack_, prefix_, suffix_;
  std::vector<double> default_pose_;
  std::vector<char> ankle_;   // per joint: an ankle (TWIST zeroes their velocities)
  std::vector<int> g1_index_;  // per G1 body joint, the policy's index
};

}  // namespace mimicpool
