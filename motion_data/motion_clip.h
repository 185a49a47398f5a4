// A reference motion for the robot, as stored: the raw per-frame root pose and joint angles.
// Everything else (body positions, velocities, resampling) is derived by motion_kinematics.h.
//
// Conventions at this boundary: positions in metres, world frame, z up; root orientation is a unit
// quaternion **w-first** (w, x, y, z), as MuJoCo's qpos; joint angles in radians, in the robot's joint
// order (the `joint_names` of the dataset).
#pragma once

#include <string>
#include <vector>

namespace mimicpool {

// Ground-truth feasibility labels (only the generated set carries them; the filter never reads them).
constexpr const char* kLabelFeasible = "feasible";
constexpr const char* kLabelInfeasible = "infeasible";

struct MotionClip {
  std::string name;                // unique within a dataset; the HDF5 group name
  double fps = 0;                  // frames per second of the stored arrays
  std::vector<double> root_pos;    // (N, 3) m
  std::vector<double> root_quat;   // (N, 4) w, x, y, z
  std::vector<double> joint_pos;   // (N, J) rad

  // Attributes.
  std::string source;              // where the clip came from (file path, or "synth:<kind>")
  double weight = 1.0;             // sampling weight (>= 0)
  std::vector<std::string> tags;   // free-form
  std::string split = "train";     // "train", "test", ...
  std::string label;               // "", kLabelFeasible or kLabelInfeasible (ground truth)
  std::string retarget;            // retargeted clips: "skeleton=<config>;unit_m=..;scale=..;..." (else "")

  int num_frames() const { return static_cast<int>(root_pos.size() / 3); }
  double duration() const { return num_frames() > 1 ? (num_frames() - 1) / fps : 0.0; }
  int num_joints() const { return num_frames() ? static_cast<int>(joint_pos.size() / num_frames()) : 0; }
};

struct MotionDataset {
  static constexpr int kFormatVersion = 1;
  int format_version = kFormatVersion;
  std::string robot;                     // robot name (RobotConfig::name), e.g. "g1"
  std::vector<std::string> joint_names;  // joint order of every clip's joint_pos
  std::vector<MotionClip> clips;
};

// Throws Error("<where>: clip '<name>': ...") unless the arrays have consistent shapes for `num_joints`
// joints, at least 2 frames, fps > 0 and weight >= 0. Values are not checked here (see motion_check.h).
void ValidateClipShape(const MotionClip& clip, int num_joints, const std::string& where);

// Throws unless the dataset was made for this robot: same robot name and the same joint names in order.
void CheckDatasetRobot(const MotionDataset& dataset, const std::string& robot_name,
                       const std::vector<std::string>& joint_names, const std::string& where);

}  // namespace mimicpool
