// Observation terms of the tracking task, defined once (name, size, scale, noise) and assembled into
// groups. The layout is a pure function of the config: `mimicpool env layout` prints it, and it is
// written next to every exported policy so a deployment knows what to feed.
#pragma once

#include <string>
#include <vector>

#include "envs/tasks/tracking/tracking_config.h"

namespace mimicpool {

enum class ObsTermId {
  kFutureReference,  // teacher: reference frames ahead (per frame: see FutureFrameDim)
  kNextReference,    // student: the next reference frame, without key points
  kBaseAngVel,       // root angular velocity, root frame (rad/s)
  kBaseOrientation,  // roll, pitch (rad) or projected gravity
  kJointPos,         // q - q_default (rad)
  kJointVel,         // qdot (rad/s)
  kLastAction,       // the previous action (policy units)
  kPrivBaseLinVel,   // root linear velocity, root frame (m/s)
  kPrivRootHeight,   // root z (m)
  kPrivKeyPoints,    // key-point positions relative to the root, heading frame (m)
  kPrivFootContact,  // 1 when the foot touches the floor
  kPrivDr,           // randomised parameters of this env
  kProprioHistory,   // student: the last `history` proprioception frames (oldest first)
};

struct ObsTerm {
  ObsTermId id;
  std::string name;
  int dim = 0;
  double scale = 1.0;  // multiplies the value before it is written
  double noise = 0.0;  // uniform +- noise (student), in the value's own units, before scaling
  std::string what;    // one line for the layout printout
};

struct ObsGroup {
  std::string name;
  std::vector<ObsTerm> terms;
  int dim = 0;
  bool noisy = false;  // terms get their sensor noise
  int Offset(const std::string& term) const;
};

struct ObsLayout {
  std::vector<ObsGroup> groups;  // "teacher", "student"; the critic reads "teacher"
  int proprio_dim = 0;           // one frame of proprioception (the history unit)
  int future_frame_dim = 0;      // one future reference frame of the teacher
  const ObsGroup& group(const std::string& name) const;
  // Human-readable table: every group's terms with offsets, sizes, scales and noise.
  std::string ToText() const;
  // The same as JSON (for exported policies).
  std::string ToJson() const;
};

// Size of one future reference frame: height 1, roll+pitch 2, relative yaw 1, linear velocity in the
// reference root frame 3, yaw rate 1, joints J, key points 3K.
int FutureFrameDim(int num_joints, int num_points);
// The next reference frame of the student: the same without key points.
int NextFrameDim(int num_joints);

ObsLayout MakeObsLayout(const TrackingConfig& config, int num_points, int dr_dim);

}  // namespace mimicpool
