// One reference frame as the tracking policies read it: the encoding shared by the task's observation
// writers and by the deployment runtime (trainer/deploy/policy_runtime.h), so that a deployed student sees
// exactly what it was trained on. TWIST's motion server sends the same quantities (trainer/deploy/twist_mimic.h).
#pragma once

#include <cmath>
#include <vector>

#include "envs/mujoco/quat.h"
#include "envs/tasks/obs_layout.h"

namespace mimicpool {

struct ReferenceFrame {
  double root_height = 0;           // m, world z of the root
  double rpy[3] = {0, 0, 0};        // rad, root roll, pitch, yaw (world)
  double lin_vel_b[3] = {0, 0, 0};  // m/s, root linear velocity in the reference's root frame
  // rad/s, the z component of the root angular velocity in the root (body) frame: what TWIST's and TWIST2's
  // streams carry (quat_rotate_inverse(root_quat, ang_vel_w).z), and the world z: they differ by about
  // cos(roll) cos(pitch). A policy is trained on one of them (observations.yaw_rate_frame).
  double yaw_rate_b = 0;
  double yaw_rate_w = 0;
  std::vector<double> q;  // rad, robot joint order
};

// From a root state (w-first quaternion, world-frame velocities), as the task derives it from a clip.
inline void ToReferenceFrame(const double root_pos[3], const double root_quat[4], const double lin_vel_w[3],
                             const double ang_vel_w[3], const std::vector<double>& q, ReferenceFrame* f) {
  f->root_height = root_pos[2];
  quat::ToRollPitchYaw(root_quat, f->rpy);
  quat::RotateInverse(root_quat, lin_vel_w, f->lin_vel_b);
  double ang_vel_b[3];
  quat::RotateInverse(root_quat, ang_vel_w, ang_vel_b);
  f->yaw_rate_b = ang_vel_b[2];
  f->yaw_rate_w = ang_vel_w[2];
  f->q = q;
}

inline double WrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

// Root height, roll, pitch, yaw relative to the robot's heading (wrapped to (-pi, pi]), linear velocity,
// yaw rate: the 8 values before the joints, in this order.
inline void PutReferenceRoot(double root_height, const double rpy[3], double robot_yaw, const double lin_vel_b[3],
                             double yaw_rate, ObsOut& out) {
  out.Put(root_height);
  out.Put(rpy[0]);
  out.Put(rpy[1]);
  out.Put(WrapAngle(rpy[2] - robot_yaw));
  for (int i = 0; i < 3; ++i) out.Put(lin_vel_b[i]);
  out.Put(yaw_rate);
}
constexpr int kReferenceRootDim = 8;

// The student's next reference frame: the root part, then the joints. `root_yaw_rate`: the policy was
// trained on the root-frame yaw rate (observations.yaw_rate_frame = "root"), else on the world z.
inline void PutReferenceFrame(const ReferenceFrame& f, double robot_yaw, bool root_yaw_rate, ObsOut& out) {
  PutReferenceRoot(f.root_height, f.rpy, robot_yaw, f.lin_vel_b, root_yaw_rate ? f.yaw_rate_b : f.yaw_rate_w, out);
  for (double q : f.q) out.Put(q);
}

}  // namespace mimicpool
