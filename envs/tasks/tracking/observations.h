// Observation terms of the tracking task. Each term is defined once, with its layout entry (name, size,
// scale, noise) and its writer, and assembled into the "teacher" and "student" groups. The layout is a pure
// function of the config: `mimicpool env layout` prints it, and it is written next to every exported policy.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "envs/common/signed_permutation.h"
#include "envs/randomization/randomizer.h"
#include "envs/tasks/obs_layout.h"
#include "envs/tasks/tracking/rewards.h"
#include "envs/tasks/tracking/tracking_config.h"

namespace mimicpool {

// What the writers read: one env's state, set up once per env (the pointers stay valid).
struct ObsSource {
  const TrackingConfig* cfg = nullptr;
  const TrackedState* state = nullptr;
  const std::vector<double>* last_action = nullptr;  // as applied (policy units)
  const std::vector<double>* history = nullptr;      // proprio frames, oldest first
  const DrSample* dr = nullptr;
  const double* time = nullptr;  // s, the clip time of the current frame
  // The reference at clip time t with the given MotionFields (kRoot | kJoints | kPoints).
  std::function<const ReferenceState&(double t, unsigned fields)> reference;
};

using ObsWriter = void (*)(const ObsSource& src, ObsOut& out);

// The layout with every term's writer.
struct TrackingObs : ObsWriters<ObsSource> {
  int proprio_dim = 0;       // one frame of proprioception (the history unit)
  int future_frame_dim = 0;  // one future reference frame of the teacher
  // Per group, the observation of the left <-> right mirrored state as a signed permutation of this one;
  // empty when the robot has no mirror data (robot_mirror.h).
  std::vector<SignedPermutation> mirrors;
};

// Size of one future reference frame: height 1, roll+pitch 2, relative yaw 1, linear velocity in the
// reference root frame 3, yaw rate 1, joints J, key points 3K.
int FutureFrameDim(int num_joints, int num_points);
// The next reference frame of the student: the same without key points.
int NextFrameDim(int num_joints);

TrackingObs MakeTrackingObs(const TrackingConfig& config, int num_points, int dr_dim);

}  // namespace mimicpool
