// What a deployment refuses from the network: anyone who can write the Redis key commands the robot, so a
// reference frame whose values leave the robot's ranges, or that jumps farther than a joint or the root can
// move between two frames, is refused with the reason (the caller keeps its last good frame), and the joint
// targets sent to the motors change by at most a bounded step per control step.
#pragma once

#include <string>
#include <vector>

#include "envs/tasks/tracking/reference_frame.h"

namespace mimicpool {

struct ReferenceLimits {
  std::vector<std::string> joint_names;
  std::vector<double> q_low, q_high;  // rad: the robot's joint ranges
  double joint_margin = 0.1;          // rad a joint may lie outside its range (retargeting noise)
  double root_height_min = 0.2, root_height_max = 1.5;  // m
  double max_tilt = 1.2;                                // rad, |roll| and |pitch|
  double max_lin_vel = 5.0;                             // m/s, each root velocity component
  double max_yaw_rate = 12.0;                           // rad/s
  double max_joint_speed = 25.0;   // rad/s between two accepted frames (0: no check)
  double max_height_speed = 3.0;   // m/s of the root height between two accepted frames (0: no check)
};

// "" when `f` is acceptable, else why not (the field, its value and the bound). `last` (may be null) is the
// previous accepted frame, `dt_s` the time since it (s; the jump checks use at least one control period).
std::string CheckReference(const ReferenceFrame& f, const ReferenceFrame* last, double dt_s,
                           const ReferenceLimits& limits);

// Moves each target at most `max_step` (rad) from `previous`; returns how many were held back (0: none, or
// `max_step` <= 0: no bound).
int LimitTargetStep(const std::vector<double>& previous, double max_step, std::vector<double>* targets);

}  // namespace mimicpool
