// What a teleoperation session is judged on (serve): the body error against the streamed reference over time,
// and the falls. A stream carries no world position, so the error is local: the reference pose (its root
// height, roll, pitch and joints) placed at the robot's root x, y and heading, by forward kinematics, against
// the robot's bodies: the mean distance over the bodies (m). A fall is the moment the root goes below
// `height_m` or tilts beyond `tilt_rad`; with `stand_up` serve then stands the robot up in the default pose and
// goes on, as an operator would after picking it up, so that one session counts every fall
// (scripts/teleop_session.sh); without, a fallen robot lies where it fell.
#pragma once

#include <nlohmann/json.hpp>
#include <vector>

#include "envs/mujoco/mj_util.h"
#include "envs/robot/robot.h"
#include "envs/robot/robot_sim.h"
#include "envs/tasks/tracking/reference_frame.h"

namespace mimicpool {

struct FallCriterion {
  double height_m = 0.35;  // root (pelvis) height below this: fallen (the G1 stands at 0.79 m)
  double tilt_rad = 1.0;   // angle of the root's z axis from the vertical beyond this: fallen
  bool stand_up = false;   // after a fall, the default pose, standing (the simulation only)
};

class SessionMonitor {
 public:
  SessionMonitor(const Robot& robot, FallCriterion fall, double dt);
  // One control step at time t (s, after the step): returns whether the robot fell in this step (it was up before).
  bool Step(double t, const RobotState& s, const ReferenceFrame& ref);
  void StoodUp() { down_ = false; }  // the caller put the robot back on its feet
  bool down() const { return down_; }
  double last_body_error_m() const { return last_error_m_; }
  long falls() const { return static_cast<long>(fall_times_s_.size()); }
  // falls, falls per 10 minutes, their times, the mean body error and its mean per minute of the session.
  void AddTo(nlohmann::json* summary) const;

 private:
  const Robot& robot_;
  FallCriterion fall_;
  double dt_;
  DataPtr ref_data_;  // the reference pose's forward kinematics
  bool down_ = false;
  double last_error_m_ = 0, error_sum_ = 0, minute_sum_ = 0;
  long steps_ = 0, minute_steps_ = 0;
  std::vector<double> fall_times_s_, minute_means_m_;
};

}  // namespace mimicpool
