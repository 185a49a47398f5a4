// BVH mocap to robot motion (GMR's recipe, then the contact cleanup GMR leaves to the user):
//   1. forward kinematics of the BVH, to metres and z up; resampling to the output rate;
//   2. scaling about the root by the clip's scale (leg-length or height ratio, per-target multipliers);
//   3. zero-lag Gaussian smoothing of the scaled joint paths;
//   4. stance phases per foot from the human foot's height and speed; the stance foot is pinned
//      (position = mean over the phase, flat, yaw = mean heading) and blended in and out;
//   5. whole-body IK per frame, warm-started (GMR's orientation-first stage is optional: it changed nothing);
//   6. root height made consistent with the feet: the stance foot's lowest point at the floor, no foot
//      below it, the correction smoothed without lag.
#pragma once

#include <array>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "envs/robot/robot.h"
#include "motion_data/motion_clip.h"
#include "motion_data/retarget/bvh.h"
#include "motion_data/retarget/skeleton_map.h"

namespace mimicpool {

struct RetargetOptions {
  double fps = 50;       // output frame rate
  double height_m = 0;   // the performer's height; > 0 selects the height rule with it
  bool contacts = true;  // steps 4 and 6 (off: plain IK, for comparisons)
  bool trace = false;    // fill RetargetReport::trace (per-frame feet and key points, for plots)
};

struct RetargetReport {
  int source_frames = 0, frames = 0;
  bool dropped_first_frame = false;  // frame 0 was a calibration pose (a jump no motion makes)
  double source_fps = 0;
  double unit_m = 0, height_m = 0, scale = 0;
  // Distances between the scaled human joints and their robot points after the IK, over the map's
  // key-point targets (m); the worst one is named by its target.
  double mean_error_m = 0, max_error_m = 0;
  std::string worst_point;
  int stance_frames = 0;  // (foot, frame) pairs with the foot pinned
  int height_fixes = 0;   // frames whose root height was moved by more than 1 mm
  double max_height_fix_m = 0;
  double mean_iterations = 0;
  // With RetargetOptions::trace: one row per output frame, columns named by trace_columns.
  std::vector<std::string> trace_columns;
  std::vector<double> trace;
};

class Retargeter {
 public:
  // Resolves the map's robot names against the robot; errors name the map's file and key.
  Retargeter(std::shared_ptr<const Robot> robot, SkeletonMap map);
  // Thread-safe (own mjData per call). Errors name the BVH file and the missing joint.
  MotionClip Retarget(const BvhClip& bvh, const RetargetOptions& options, RetargetReport* report) const;
  const SkeletonMap& map() const { return map_; }
  const Robot& robot() const { return *robot_; }

 private:
  struct RobotPoint {
    int body = -1, site = -1;
  };
  struct Call;  // one Retarget call, stage by stage (retargeter.cc)
  std::shared_ptr<const Robot> robot_;
  SkeletonMap map_;
  std::vector<RobotPoint> target_points_;  // per map target
  std::vector<int> frame_bodies_;          // per map frame
  std::vector<int> foot_target_;           // per robot foot: index of the target on that foot's body (-1: none)
  std::vector<int> foot_frame_;            // per robot foot: index of the frame on that body (-1: none)
  double robot_leg_m_ = 0;
  std::vector<std::array<double, 3>> target_zero_;  // per target: its robot point in the zero pose
  std::array<double, 3> root_zero_{}, hip_mid_zero_{};
  int root_frame_ = -1;
  std::map<std::string, int>
      joint_index_;  // joints of the map's ik.ranges                     // the frame target on the root body
  std::vector<double> ankle_flat_z_;  // per foot: body origin height with the foot flat on the floor
};

}  // namespace mimicpool
