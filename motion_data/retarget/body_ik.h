// Whole-body inverse kinematics on the robot's MuJoCo model: weighted damped least squares
// (Levenberg-Marquardt) over the floating base and every joint, with Jacobians from MuJoCo and the joint
// ranges as hard bounds (a joint at a bound whose step points outwards is held there for the next
// iteration; every step is clamped into the range).
#pragma once

#include <Eigen/Dense>
#include <vector>

#include "envs/robot/robot.h"

namespace mimicpool {

// A world position for a body origin (site < 0) or a site.
struct IkPoint {
  int body = -1, site = -1;
  double target[3] = {0, 0, 0};  // m
  double weight = 1;             // 1/m
  double axis_weight[3] = {1, 1, 1};  // per world axis, times weight (0 leaves that coordinate free)
};

// The whole robot's centre of mass (the root body's subtree), horizontal position.
struct IkCom {
  double target[2] = {0, 0};  // m, world x, y
  double weight = 0;          // 1/m; 0: no centre-of-mass task
};

// A world orientation for a body, w-first.
struct IkOrientation {
  int body = -1;
  double target[4] = {1, 0, 0, 0};
  double weight = 1;  // 1/rad
};

struct IkOptions {
  // Posture task: pulls every joint toward the robot's default pose with this weight (1/rad). Keeps the
  // solution in the natural branch: the G1's hip pitch-roll-yaw chain reaches the same leg pose with all
  // three near +-pi too, and without it the IK can fall into that branch and stay.
  double posture_weight = 0.05;
  // Rate task: pulls every joint toward `rate_qpos` (the previous frame's solution) with this weight
  // (1/rad). Where the arm passes the shoulder's gimbal point (upper arm along the pitch axis, raised
  // sideways: pitch and yaw turn it alike) the targets no longer fix the split between the two, and
  // without it the solution swings pitch through 50-75 rad/s between two frames.
  double rate_weight = 0;
  const double* rate_qpos = nullptr;  // full qpos; unset: no rate task
  int iterations = 8;
  double damping = 1e-3;
  double tolerance = 1e-5;  // stop when the largest |dq| of a step is below this
  double max_step = 0.2;    // largest |dq| of one iteration (rad or m)
};

class BodyIk {
 public:
  explicit BodyIk(const Robot& robot);
  // Moves d->qpos toward the targets, from where it is (warm start). Returns the iterations taken and
  // leaves d's kinematics (xpos, xquat, site_xpos) at the final qpos.
  int Solve(mjData* d, const std::vector<IkPoint>& points, const std::vector<IkOrientation>& orientations,
            const IkOptions& options, const IkCom& com = IkCom());
  // Narrows joint `j` (robot config order) to [low, high] intersected with its model range.
  void Restrict(int j, double low, double high);
  // Clamps the joints of qpos into their ranges; returns how many were outside.
  int Clamp(mjtNum* qpos) const;

 private:
  // The steps of one iteration of Solve: each task adds its terms to H_ and g_ at d's kinematics.
  void AddPoints(const mjData* d, const std::vector<IkPoint>& points);
  void AddCom(mjData* d, const IkCom& com);  // com.weight > 0
  void AddOrientations(const mjData* d, const std::vector<IkOrientation>& orientations);
  void AddPostureAndRate(const mjData* d, const IkOptions& options);
  // Takes the joints at a bound whose gradient points outwards out of the step.
  void HoldAtBounds(const mjData* d);
  // Solves for dq_, bounds it by the trust region and moves d->qpos; true when the step was below tolerance.
  bool Step(mjData* d, const IkOptions& options);

  const Robot& robot_;
  int nv_;
  Eigen::MatrixXd H_, jac_;
  Eigen::VectorXd g_, dq_;
  std::vector<mjtNum> jacp_, jacr_;
  std::vector<int> joint_qpos_, joint_dof_;  // hinge/slide joints with a range: qpos and dof addresses
  std::vector<double> low_, high_;
  std::vector<int> posture_qpos_, posture_dof_;  // the robot's joints
  std::vector<double> posture_;                  // their default pose (rad)
};

}  // namespace mimicpool
