// The "amo" task's settings (configs/tasks/amo_g1.toml): AMO's lower policy (paper sec. III-C). Commands
// [vx, vy, yaw rate, torso roll, pitch, yaw, base height]; the policy acts on the 15 lower-body joints (legs
// and waist), the arms are PD-tracked to targets played from motion datasets; the frozen AMO module's
// output is in the observation (module = "" gives the "w/o AMO" baseline); gait phase; AMO's curriculum.
#pragma once

#include <string>
#include <vector>

#include "envs/common/config.h"
#include "envs/common/linear_schedule.h"
#include "envs/randomization/randomizer.h"
#include "envs/robot/robot_config.h"
#include "envs/tasks/amo/amo_rewards.h"

namespace mimicpool {

struct AmoTaskConfig {
  RobotConfig robot;
  // [task]
  double max_episode_s = 20.0;
  double action_scale = 0.25;  // q* = default + action_scale x action on the 15 lower joints (AMO)
  double action_clip = 10.0;
  double reset_joint_noise = 0.05;            // rad, uniform +-
  double command_interval_s[2] = {3.0, 6.0};  // s, a new command every uniform [a, b]
  double standing_share = 0.3;                // commands with zero velocity (gait frozen)
  std::string module;                         // AMO module (module.h5); "" = w/o AMO
  std::vector<std::string> arm_motions;       // datasets the arm targets are played from
  int history = 25;                           // student: proprioception frames of history
  bool noise = true;                          // the student's sensor noise
  // [commands] ranges: MIN MAX.
  double vx[2] = {-0.5, 0.5}, vy[2] = {-0.4, 0.4}, yaw_rate[2] = {-0.8, 0.8};      // m/s, rad/s
  double height[2] = {0.5, 0.8};                                                   // m, pelvis
  double roll[2] = {-0.7, 0.7}, pitch[2] = {-0.52, 1.57}, yaw[2] = {-1.57, 1.57};  // rad, torso
  double default_height = 0.78;  // m: the height command before the height curriculum starts
  // [curriculum] in env steps (every env steps in lock-step; AMO's "global step"), Table V and VI.
  long height_from = 100, torso_from = 2000, arms_from = 4000;
  LinearSchedule gait_frequency{1.3, 1.0, 5000, 10000};  // Hz
  LinearSchedule stance_rate{0.2, 0.5, 1000, 2000};      // share of the gait cycle in double support
  // [rewards]: the terms of amo_rewards.h, weight x exp(-error / sigma) x dt, penalties weight x value x dt.
  AmoRewardParams rewards;
  std::vector<WeightedTerm<AmoRewardInputs>> reward_terms;
  // [termination]
  double min_height = 0.3;  // m, pelvis
  DrConfig dr;
};

AmoTaskConfig ParseAmoTaskConfig(const Config& config);

}  // namespace mimicpool
