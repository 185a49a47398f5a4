// What one row of the AMO dataset is made from: sample i's command (AMO's ranges) and arm pose (a frame of
// the arm-motion datasets), drawn from the random stream (seed, i), solved by the double-support solver and,
// when solved, held in MuJoCo. Shared by `amo dataset` and `bench amo`.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "motion_data/amo/amo_dataset_build.h"
#include "motion_data/amo/double_support.h"

namespace mimicpool {

struct AmoSample {
  std::vector<double> inputs;     // kAmoInputs: height, torso yaw, pitch, roll, 8 arm joints (as solved)
  std::vector<double> arm_q;      // every arm joint (robot joints 15..), clamped to their ranges
  std::vector<double> lower;      // kAmoOutputs
  std::vector<double> residuals;  // kAmoResiduals
  uint8_t solved = 0;
  int8_t held = -1;  // 1 held, 0 not, -1 not checked
};

class AmoSampler {
 public:
  // Loads the robot and the arm poses; errors name the dataset (no frames, other joints).
  AmoSampler(const std::string& robot_config, const std::vector<std::string>& arm_motions,
             const AmoCommandRanges& ranges, uint64_t seed, double hold_s);
  // Thread-safe.
  AmoSample Solve(uint64_t index) const;
  AmoSample SolveCommand(double height_m, const double torso_rpy[3], const std::vector<double>& arm_q) const;
  // The largest command solved (and held) in each direction of one torso axis (0 yaw, 1 pitch, 2 roll) with
  // the others at 0, height 0.75 m and the default arms, scanning outwards in 0.02 rad steps.
  std::pair<double, double> SingleAxisReach(int axis) const;
  // Everything that decides the samples (robot, joints, arm sources, ranges, seed, hold): a resumed run must match.
  std::string Key() const;
  const Robot& robot() const { return *robot_; }
  int arm_joints() const { return robot_->num_joints() - kAmoLowerJoints; }
  size_t arm_frames() const { return frames_.size() / arm_joints(); }
  const std::string& arm_sources() const { return sources_; }

 private:
  std::shared_ptr<const Robot> robot_;
  std::unique_ptr<DoubleSupportSolver> solver_;
  std::vector<double> frames_;   // arm joint angles, frames x arm_joints()
  std::vector<int> arm_inputs_;  // the robot joints of the 8 arm inputs
  std::string sources_;
  AmoCommandRanges ranges_;
  uint64_t seed_;
  double hold_s_;
};

}  // namespace mimicpool
