#include "motion_data/amo/amo_sampler.h"

#include <algorithm>
#include <cstdio>
#include <random>

#include "envs/common/error.h"
#include "envs/common/seed.h"
#include "motion_data/amo/amo_dataset.h"
#include "motion_data/motion_dataset.h"

namespace mimicpool {

AmoSampler::AmoSampler(const std::string& robot_config, const std::vector<std::string>& arm_motions,
                       const AmoCommandRanges& ranges, uint64_t seed, double hold_s)
    : robot_(Robot::Load(LoadRobotConfig(robot_config))), ranges_(ranges), seed_(seed), hold_s_(hold_s) {
  ranges_.Check();
  const RobotConfig& rc = robot_->config();
  const int nj = robot_->num_joints();
  solver_ = std::make_unique<DoubleSupportSolver>(robot_, DoubleSupportOptions());
  for (const char* name : kAmoArmInputJoints) {
    const auto it = std::find(rc.joint_names.begin(), rc.joint_names.end(), name);
    if (it == rc.joint_names.end() || it - rc.joint_names.begin() < kAmoLowerJoints)
      throw Error(robot_config + ": AMO's module takes the arm joint " + name + ", which the robot does not have");
    arm_inputs_.push_back(static_cast<int>(it - rc.joint_names.begin()));
  }
  if (arm_motions.empty()) throw Error("amo dataset --arm-motions: expected at least one motion dataset");
  for (const std::string& path : arm_motions) {
    const MotionDataset ds = ReadDataset(path);
    if (ds.joint_names != rc.joint_names)
      throw Error(path + ": its " + std::to_string(ds.joint_names.size()) + " joints are not the robot's (" +
                  robot_config + "): arm poses need the robot's joint order");
    size_t n = 0;
    for (const MotionClip& c : ds.clips)
      for (size_t f = 0; f < c.joint_pos.size() / nj; ++f, ++n)
        frames_.insert(frames_.end(), c.joint_pos.begin() + f * nj + kAmoLowerJoints,
                       c.joint_pos.begin() + (f + 1) * nj);
    if (n == 0) throw Error(path + ": no frames to take arm poses from (the dataset is empty)");
    sources_ += (sources_.empty() ? "" : ", ") + path;
  }
}

AmoSample AmoSampler::SolveCommand(double height_m, const double torso_rpy[3], const std::vector<double>& arm_q) const {
  const Robot& r = *robot_;
  DoubleSupportCommand c;
  c.height_m = height_m;
  std::copy(torso_rpy, torso_rpy + 3, c.torso_rpy);
  c.arm_q = arm_q;
  for (int j = kAmoLowerJoints; j < r.num_joints(); ++j) {
    double& q = c.arm_q[j - kAmoLowerJoints];
    q = std::clamp(q, r.range_low()[j], r.range_high()[j]);
  }
  const DoubleSupportResult res = solver_->Solve(c);
  AmoSample s;
  s.inputs = {height_m, torso_rpy[2], torso_rpy[1], torso_rpy[0]};
  for (int j : arm_inputs_) s.inputs.push_back(c.arm_q[j - kAmoLowerJoints]);
  s.arm_q = c.arm_q;
  s.lower = res.lower;
  s.residuals = {res.foot_error_m, res.foot_rot_error_rad, res.torso_error_rad, res.height_error_m, res.com_margin_m};
  s.solved = res.solved;
  if (res.solved && hold_s_ > 0) s.held = HoldPose(r, res.qpos, hold_s_).held;
  return s;
}

AmoSample AmoSampler::Solve(uint64_t index) const {
  std::mt19937_64 rng(MixSeed(seed_, index));
  const auto u = [&](const std::vector<double>& range) {
    return std::uniform_real_distribution<double>(range[0], range[1])(rng);
  };
  const double height = u(ranges_.height);
  double rpy[3];
  rpy[0] = u(ranges_.roll);
  rpy[1] = u(ranges_.pitch);
  rpy[2] = u(ranges_.yaw);
  const size_t frame = std::uniform_int_distribution<size_t>(0, arm_frames() - 1)(rng);
  const std::vector<double> arm(frames_.begin() + frame * arm_joints(), frames_.begin() + (frame + 1) * arm_joints());
  return SolveCommand(height, rpy, arm);
}

std::pair<double, double> AmoSampler::SingleAxisReach(int axis) const {
  const RobotConfig& rc = robot_->config();
  const std::vector<double> arms(rc.default_pose.begin() + kAmoLowerJoints, rc.default_pose.end());
  const int rpy_index = 2 - axis;  // axis 0 yaw, 1 pitch, 2 roll; rpy is roll, pitch, yaw
  double reach[2] = {0, 0};
  for (int side = 0; side < 2; ++side) {
    for (double v = 0.02; v <= 2.0 + 1e-9; v += 0.02) {
      double rpy[3] = {0, 0, 0};
      rpy[rpy_index] = side ? v : -v;
      const AmoSample s = SolveCommand(0.75, rpy, arms);
      if (!s.solved || s.held == 0) break;
      reach[side] = rpy[rpy_index];
    }
  }
  return {reach[0], reach[1]};
}

std::string AmoSampler::Key() const {
  char t[512];
  std::snprintf(t, sizeof t,
                "robot %s, %d joints, seed %llu, height %.6g..%.6g, roll %.6g..%.6g, pitch %.6g..%.6g, yaw %.6g..%.6g, "
                "hold %.6g s",
                robot_->config().name.c_str(), robot_->num_joints(), static_cast<unsigned long long>(seed_),
                ranges_.height[0], ranges_.height[1], ranges_.roll[0], ranges_.roll[1], ranges_.pitch[0],
                ranges_.pitch[1], ranges_.yaw[0], ranges_.yaw[1], hold_s_);
  return std::string(t) + ", arms " + sources_ + " (" + std::to_string(arm_frames()) + " frames)";
}

}  // namespace mimicpool
