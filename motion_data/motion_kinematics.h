// Derived kinematics of a clip: resampling to the control rate, forward kinematics with the robot model,
// and velocities by finite differences.
#pragma once

#include <vector>

#include "envs/robot/robot.h"
#include "motion_data/motion_clip.h"

namespace mimicpool {

struct KinematicsOptions {
  double fps = 50.0;  // rate of the derived frames (the control rate)
  // Velocities are central differences of the resampled frames (one-sided at the ends). With a window
  // w > 1 (odd) they are then averaged over w frames (a centred moving average, shrunk at the ends),
  // which tames the noise that differentiating retargeted mocap amplifies.
  int velocity_smoothing = 1;
};

// Every derived quantity of one clip at a uniform rate, float32 (compact), row-major per frame.
// Bodies are the model's bodies 1..nbody-1 (all bodies under the world); points are the robot config's
// key points (bodies or sites). Quaternions are w-first. "_b" = expressed in the root (pelvis) frame.
struct ClipKinematics {
  double fps = 0;
  int num_frames = 0, num_joints = 0, num_bodies = 0, num_points = 0;
  std::vector<float> root_pos;        // (N, 3) m
  std::vector<float> root_quat;       // (N, 4)
  std::vector<float> root_lin_vel_w;  // (N, 3) m/s
  std::vector<float> root_ang_vel_w;  // (N, 3) rad/s
  std::vector<float> root_lin_vel_b;  // (N, 3)
  std::vector<float> root_ang_vel_b;  // (N, 3)
  std::vector<float> joint_pos;       // (N, J) rad
  std::vector<float> joint_vel;       // (N, J) rad/s
  std::vector<float> body_pos_w;      // (N, B, 3)
  std::vector<float> body_quat_w;     // (N, B, 4)
  std::vector<float> body_lin_vel_w;  // (N, B, 3)
  std::vector<float> point_pos_w;     // (N, K, 3)
  std::vector<float> foot_lowest_z;   // (N, F) m, world z of each foot's lowest collision point (the sole)
  double duration() const { return num_frames > 1 ? (num_frames - 1) / fps : 0.0; }
  size_t bytes() const;
};

// The raw clip resampled to `fps` by interpolation (linear for positions and joints, slerp for the root).
// Frames at k / fps for k = 0 .. ceil(duration * fps): a clip whose length is not a whole number of
// output frames gets its last source frame held to the next frame time (less than one frame longer).
MotionClip ResampleClip(const MotionClip& clip, double fps);

// Resamples and derives. The clip's joints must be in the robot's joint order.
ClipKinematics DeriveKinematics(const Robot& robot, const MotionClip& clip, const KinematicsOptions& options);

// World positions (N, nbody-1, 3) of all bodies at the clip's own frames (no resampling), double.
std::vector<double> BodyPositions(const Robot& robot, const MotionClip& clip);

// Puts frame `f` of a raw clip into d->qpos (root pose + joints; other qpos left as they are).
void SetClipPose(const Robot& robot, const MotionClip& clip, int f, mjData* d);

}  // namespace mimicpool
