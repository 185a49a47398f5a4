// The robot's left <-> right mirror across the sagittal plane (the root frame's x-z plane), from the robot
// config (robot.mirror_joints, mirror_signs, mirror_key_points, mirror_feet): which joint, key point and foot
// each one becomes, and how a pose and its velocities map. Used to mirror observations and actions
// (symmetry augmentation and loss in PPO) and clips.
#pragma once

#include <vector>

#include "envs/common/signed_permutation.h"
#include "envs/robot/robot_config.h"

namespace mimicpool {

struct RobotMirror {
  SignedPermutation joints;     // joint angles, velocities, actions (q - default too: the pose is symmetric)
  std::vector<int> key_points;  // key point i becomes key point key_points[i]
  std::vector<int> feet;
  bool empty() const { return joints.empty(); }
};

// Component signs of a mirrored vector (positions, linear velocities, forces: y flips) and of a mirrored
// axial vector (angular velocities: x and z flip).
constexpr float kMirrorVector[3] = {1, -1, 1};
constexpr float kMirrorAxial[3] = {-1, 1, -1};

// From the config (checked there); empty when the robot has no mirror data or it does not fit
// (RobotConfig::mirror_unusable).
RobotMirror MakeRobotMirror(const RobotConfig& config);

// Mirrors a floating-base pose in place: position (x, -y, z), orientation (w, x, y, z) -> (w, -x, y, -z)
// (w-first, MuJoCo's convention), joint angles by `mirror.joints`.
void MirrorPose(const RobotMirror& mirror, double pos[3], double quat[4], double* joints);

}  // namespace mimicpool
