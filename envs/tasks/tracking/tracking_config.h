// The motion-tracking task's settings, read from a task config (configs/tasks/*.toml), which includes
// the robot config through `base = ...`. Sections: [robot] [physics] [task] [motion] [observations]
// [rewards] [termination] [domain_randomization].
#pragma once

#include <string>
#include <vector>

#include "envs/common/config.h"
#include "envs/randomization/randomizer.h"
#include "envs/robot/robot_config.h"

namespace mimicpool {

struct RewardWeights {
  // Tracking terms (TWIST): weight x exp(-scale x error).
  double joint_pos = 0.6, joint_pos_scale = 0.15;
  double joint_vel = 0.2, joint_vel_scale = 0.01;
  double root_pose = 0.6, root_pose_scale = 5.0, root_pose_angle_factor = 0.1;
  double root_vel = 1.0, root_vel_ang_factor = 0.5;
  double key_body = 2.0, key_body_scale = 10.0;
  // Penalties (negative weights).
  double feet_slip = -0.1;
  double feet_contact_force = -5e-4, contact_force_limit = 100.0;  // N
  double stumble = -0.0;
  double joint_limit = -5.0, soft_limit = 0.95;
  double torque_limit = -0.0, soft_torque_limit = 0.9;
  double joint_vel_penalty = -1e-4;
  double joint_acc = -2.5e-7;
  double action_rate = -0.01;
  double feet_air_time = 0.0, air_time_target = 0.3;  // s
  std::vector<double> joint_weights;  // per joint, for the joint_pos / joint_vel terms
};

struct TerminationConfig {
  bool torso_contact = true;
  double height_error = 0.2;     // m, |root z - reference root z|
  double roll_pitch = 1.0;       // rad
  double root_speed = 5.0;       // m/s
  double key_body_error = 0.7;   // m, largest key-point error
  double max_body_error = 0.0;   // m, PHC: any single body beyond this (0: off; the imitator uses 0.25)
  double eval_body_error = 0.5;  // m, H2O: mean body-position error (evaluation mode)
};

struct ObservationConfig {
  std::vector<int> future_steps;  // policy steps ahead of the teacher's reference frames
  int history = 10;               // student: proprioception frames of history
  bool projected_gravity = false; // orientation as projected gravity (3) instead of roll, pitch (2)
  bool noise = true;              // student sensor noise on (eval turns it off unless --dr on)
  double ang_vel_scale = 0.25, joint_vel_scale = 0.05;
  // Student sensor noise (uniform +- value, in the units before scaling).
  double noise_ang_vel = 0.2, noise_gravity = 0.05, noise_joint_pos = 0.01, noise_joint_vel = 1.5;
};

struct TrackingConfig {
  RobotConfig robot;
  std::string mode = "train";          // "train" or "eval" (H2O criterion only, clips played from frame 0)
  double max_episode_s = 20.0;         // time-out even if the clip is longer
  double action_clip = 10.0;
  std::vector<std::string> fixed_joints;  // held at the default pose (TWIST fixes the 6 wrist joints)
  // Motion data.
  std::vector<std::string> datasets;
  std::vector<std::string> splits;
  int velocity_smoothing = 1;
  double rsi_joint_noise = 0.05;       // rad, uniform +-, reference state initialisation
  double rsi_height_offset = 0.01;     // m added to the root height at reset (feet never start in the floor)
  ObservationConfig obs;
  RewardWeights rewards;
  TerminationConfig termination;
  DrConfig dr;

  bool eval_mode() const { return mode == "eval"; }
};

// Parses a task config (with its robot sections). Errors name the file and key.
TrackingConfig ParseTrackingConfig(const Config& config);
TrackingConfig LoadTrackingConfig(const std::string& path, const std::vector<std::string>& overrides = {});

constexpr const char* kDefaultTaskConfig = "configs/tasks/tracking_g1.toml";

}  // namespace mimicpool
