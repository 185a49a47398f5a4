// AMO's double-support problem (paper sec. III-B), static: for given arm joint angles, a torso orientation
// command (roll, pitch, yaw, world frame) and a base-height command, the floating base and the 15 lower-body
// joints (12 legs + 3 waist) that keep both feet flat where they stand, put the torso and the pelvis where
// commanded, keep the centre of mass over the support polygon and stay near the default pose within the
// joint ranges. AMO solves it with Crocoddyl's BoxFDDP over a short horizon; Crocoddyl is not packaged for
// Debian, so this is a weighted Gauss-Newton / Levenberg-Marquardt solve on MuJoCo's Jacobians (BodyIk with a
// centre-of-mass term). Whether a solution is dynamically feasible is checked separately: HoldPose keeps it
// under PD with the torque limits in MuJoCo and measures how far it drifts.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "envs/robot/robot.h"

namespace mimicpool {

constexpr int kAmoLowerJoints = 15;  // the robot's joints 0..14 (legs, then waist yaw, roll, pitch)

struct DoubleSupportCommand {
  double height_m = 0.75;                // pelvis height above the floor
  double torso_rpy[3] = {0, 0, 0};       // rad, torso_link orientation (world: roll, pitch, yaw)
  std::vector<double> arm_q;             // rad, the robot's joints 15.. (arms), held fixed
};

struct DoubleSupportOptions {
  int iterations = 80;
  double foot_weight = 100;       // 1/m: the feet stay where they stand
  double foot_rot_weight = 30;    // 1/rad: and flat
  double torso_weight = 6;        // 1/rad
  double height_weight = 30;      // 1/m
  double com_weight = 30;         // 1/m: centre of mass over the centre of the support
  double posture_weight = 0.05;   // 1/rad: towards the default pose
  // A solution counts as solved within these.
  double foot_tolerance_m = 0.003, foot_rot_tolerance_rad = 0.02;
  double torso_tolerance_rad = 0.05, height_tolerance_m = 0.01;
  double com_margin_m = 0.01;     // the centre of mass at least this far inside the support polygon
};

struct DoubleSupportResult {
  std::vector<double> qpos;   // the model's whole qpos
  std::vector<double> lower;  // the 15 lower-body joints (rad)
  double foot_error_m = 0, foot_rot_error_rad = 0;  // worst of the two feet
  double torso_error_rad = 0, height_error_m = 0;
  double com_margin_m = 0;  // signed distance of the CoM (xy) inside the support polygon (negative: outside)
  int iterations = 0;
  bool solved = false;
};

class DoubleSupportSolver {
 public:
  DoubleSupportSolver(std::shared_ptr<const Robot> robot, const DoubleSupportOptions& options);
  // Thread-safe (const): each call uses its own mjData.
  DoubleSupportResult Solve(const DoubleSupportCommand& command) const;
  const std::vector<double>& support_polygon() const { return polygon_; }  // x, y pairs, counter-clockwise
  const Robot& robot() const { return *robot_; }

 private:
  std::shared_ptr<const Robot> robot_;
  DoubleSupportOptions options_;
  std::vector<double> stand_qpos_;       // the default pose standing on the floor (the warm start)
  double foot_pos_[2][3], foot_quat_[2][4];  // where the feet stand (world)
  std::vector<double> polygon_;
  double support_center_[2] = {0, 0};
};

// The signed distance (m) of point (x, y) inside the convex polygon (x, y pairs, counter-clockwise);
// negative outside.
double InsideConvexPolygon(const std::vector<double>& polygon, double x, double y);

// Holds `qpos` in MuJoCo standing on the floor, with the robot config's torque limits, under PD towards its
// own joint angles, for 0.3 s of settling and then `seconds`, and reports how far it moved. Joint PD at the G1's
// nominal gains cannot balance a humanoid even in its default pose
// (`robot hold` falls after 1.5 s: balance is the policy's job), so the lower-body gains are stiffened 10x (kd
// by sqrt(10)): the check asks whether the pose is a static equilibrium within the torque limits and the
// support, not whether fixed targets balance.
struct HoldResult {
  double settle_root_m = 0;     // horizontal pelvis displacement while settling (PD deflection under load)
  double root_drift_m = 0;      // after settling: largest horizontal displacement of the pelvis
  double height_drift_m = 0;    //   largest change of pelvis height
  double torso_drift_rad = 0;   //   largest change of torso orientation
  double torso_error_rad = 0;   // largest angle between the torso and its solved orientation, settling included
  double foot_lift_m = 0;       // highest lowest-point of a foot above the floor
  double saturated_share = 0;   // share of joint-steps at the torque limit
  bool held =
      false;  // after settling within 2 cm, 1 cm, 0.05 rad; torso within 0.15 rad of the solution; feet down (1 cm)
};
HoldResult HoldPose(const Robot& robot, const std::vector<double>& qpos, double seconds);

}  // namespace mimicpool
