// The motion-tracking task's settings (`[task] name = "tracking"`), read from a task config (configs/tasks/*.toml),
// which includes the robot config through `base = ...`. Sections: [robot] [physics] [task] [motion] [observations]
// [rewards] [termination] [assist] [domain_randomization].
#pragma once

#include <string>
#include <vector>

#include "envs/common/config.h"
#include "envs/randomization/randomizer.h"
#include "envs/robot/robot_config.h"
#include "envs/tasks/tracking/rewards.h"
#include "envs/tasks/tracking/root_assist.h"
#include "motion_data/segment_sampler.h"

namespace mimicpool {

// The enum settings of the task; each table holds the names the config files use.
enum class TaskMode { kTrain, kEval };
inline const EnumNames<TaskMode> kTaskModeNames{{{TaskMode::kTrain, "train"}, {TaskMode::kEval, "eval"}}};
enum class ActionBase { kDefault, kReference };
inline const EnumNames<ActionBase> kActionBaseNames{{{ActionBase::kDefault, "default"}, {ActionBase::kReference, "reference"}}};
// observations.yaw_rate_frame: whether the reference yaw rate fed is the root frame's z (TWIST's and TWIST2's
// wire and training) or the world's.
inline const EnumNames<bool> kYawRateFrameNames{{{true, "root"}, {false, "world"}}};

struct ObservationConfig {
  std::vector<int> future_steps;   // policy steps ahead of the teacher's reference frames
  int history = 10;                // student: proprioception frames of history
  bool projected_gravity = false;  // orientation as projected gravity (3) instead of roll, pitch (2)
  // Teacher: the future reference roots' x y relative to the robot's root (priv_root_offset). TWIST's
  // observation leaves the drift in the world out.
  bool root_offset = false;
  // The reference yaw rate fed: the z of the root's angular velocity in the root frame (TWIST's and
  // TWIST2's wire and training, `yaw_rate_frame = "root"`) or in the world ("world").
  bool root_yaw_rate = false;
  bool noise = true;               // student sensor noise on (eval turns it off unless --dr on)
  double ang_vel_scale = 0.25, joint_vel_scale = 0.05;
  // Student sensor noise (uniform +- value, in the units before scaling).
  double noise_ang_vel = 0.2, noise_gravity = 0.05, noise_joint_pos = 0.01, noise_joint_vel = 1.5;
};

struct TrackingConfig {
  RobotConfig robot;
  TaskMode mode = TaskMode::kTrain;  // eval: H2O's criterion only, clips played from frame 0
  double max_episode_s = 20.0;  // time-out even if the clip is longer
  double action_clip = 10.0;
  // What the action is added to: "default" (TWIST: q* = default_pose + action_scale x action) or "reference"
  // (a feed-forward reference: q* = the reference joint angles of the frame the step ends at + action_scale x
  // action, so that a zero action already plays the clip open loop).
  ActionBase action_base = ActionBase::kDefault;
  // With action_base "reference": the reference frame is taken this much later than the step's end (s), a
  // lead against the PD servo's lag (Kd/Kp is 0.02-0.03 s for the G1's legs).
  double action_lead_s = 0.0;
  std::vector<std::string> fixed_joints;  // held at the default pose (TWIST fixes the 6 wrist joints)
  // Motion data.
  std::vector<std::string> datasets;
  std::vector<std::string> splits;
  int velocity_smoothing = 1;
  // Where the derived library is shared by the processes of a machine (library_store.h): "auto" is /dev/shm when
  // it is a writable folder; "" derives a copy in every process.
  std::string share_dir = "auto";
  double rsi_joint_noise = 0.05;    // rad, uniform +-, reference state initialisation
  double rsi_height_offset = 0.01;  // m added to the root height at reset (feet never start in the floor)
  SegmentOptions segments;          // where training episodes start within a clip (off: uniform)
  ObservationConfig obs;
  RewardParams rewards;
  std::vector<WeightedTerm<RewardInputs>> reward_terms;  // the terms of non-zero weight, RewardTable() order
  TerminationConfig termination;
  RootAssistConfig assist;  // training only
  DrConfig dr;

  bool eval_mode() const { return mode == TaskMode::kEval; }
  bool residual_actions() const { return action_base == ActionBase::kReference; }
};

// Parses a task config (with its robot sections). Errors name the file and key.
TrackingConfig ParseTrackingConfig(const Config& config);
TrackingConfig LoadTrackingConfig(const std::string& path, const std::vector<std::string>& overrides = {});

}  // namespace mimicpool
