// `mimicpool motion check`: per-clip validation of a dataset against the robot model.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "envs/robot/robot.h"
#include "motion_data/motion_clip.h"

namespace mimicpool {

// Limits of what counts as suspicious (warnings) in a clip. Broken (errors) is always: a wrong shape,
// NaN or infinite values.
struct CheckThresholds {
  double quat_norm_tolerance = 1e-3;  // | |q| - 1 | above this: non-unit quaternion (warning)
  double joint_limit_margin = 1e-3;   // rad beyond the model's joint range before it counts
  double penetration = -0.005;        // m: lowest foot point below this is "feet below the floor"
  double floating = 0.03;             // m: lowest foot point above this in every frame is "floating"
  double root_speed = 4.0;            // m/s between consecutive frames: a teleport / speed outlier
  double joint_speed = 25.0;          // rad/s between consecutive frames: joint speed outlier
  double stance_height = 0.01;        // m: a foot whose lowest point is below this is in stance
  double slide = 0.02;                // m of horizontal foot travel within one stance phase: sliding
};

struct ClipCheck {
  std::string name;
  int frames = 0;
  double fps = 0;
  bool broken = false;                 // unusable: shape error or non-finite values
  std::vector<std::string> errors;     // why it is broken
  std::vector<std::string> warnings;   // suspicious but usable
  int non_finite = 0;                  // count of NaN / inf values
  int bad_quat_frames = 0;             // frames with a non-unit root quaternion
  int limit_violations = 0;            // (frame, joint) pairs beyond the range
  double max_limit_excess = 0;         // rad
  std::string worst_limit_joint;
  double foot_min = 0, foot_mean = 0, foot_max = 0;  // lowest foot point per frame: min/mean/max over frames (m)
  int below_floor_frames = 0;
  double max_root_speed = 0;           // m/s
  int root_speed_outliers = 0;         // frame pairs above the threshold
  double max_joint_speed = 0;          // rad/s
  std::string fastest_joint;
  int joint_speed_outliers = 0;
  double max_slide = 0;                // m, largest horizontal foot travel within a stance phase
};

struct DatasetCheck {
  std::vector<ClipCheck> clips;
  int broken = 0, warned = 0, total_frames = 0;
  double total_seconds = 0;
};

ClipCheck CheckClip(const Robot& robot, const MotionClip& clip, const CheckThresholds& thresholds = {});
DatasetCheck CheckDataset(const Robot& robot, const MotionDataset& dataset, const CheckThresholds& thresholds = {});

// The share of clips with each kind of warning (the text before its ':'), one line per kind, most common
// first: "  joint speed outlier: 2 of 420 clips (0.5%)". Empty when no clip warns.
std::string WarningShares(const std::vector<ClipCheck>& clips);

// The table `motion check` prints (one row per clip, then totals, then the warnings and errors).
void PrintCheckReport(const DatasetCheck& check, std::FILE* out);

}  // namespace mimicpool
