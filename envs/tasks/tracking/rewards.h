// Reward and termination terms of the tracking task, as tables of the term core (envs/tasks/terms.h): small
// pure functions of the robot's and the reference's state, so each can be tested on constructed states.
// `[rewards] <name> = weight` sets a reward's weight (0: not computed) and `[rewards] <name>_<parameter>` its
// parameters. Adding a term: one function and one line of its table (with its parameter, if it has one).
#pragma once

#include <string>
#include <vector>

#include "envs/robot/robot_sim.h"
#include "envs/tasks/terms.h"

namespace mimicpool {

// The robot's state after a control step, with what the tracking terms add to the shared robot state.
struct TrackedState : RobotState {
  std::vector<double> qd_prev;                                    // joint velocities one control step earlier
  std::vector<double> action, action_prev;                        // as applied (policy units)
  std::vector<double> point_rel;                                  // key points relative to the root, heading frame
  std::vector<double> foot_speed_xy, foot_air_time_at_touchdown;  // per foot: m/s; s (on the touchdown step)
  std::vector<double> foot_lowest_z;                              // per foot: m, world z of the sole
};

// The reference at the same time.
struct ReferenceState {
  double root_pos[3], root_quat[4];
  double lin_vel_b[3], ang_vel_b[3];  // reference root frame
  std::vector<double> q, qd;
  std::vector<double> point_w, point_rel;
  std::vector<double> body_w;
  std::vector<double> foot_lowest_z;  // m, per foot: world z of the sole (lowest collision point)
};

// Parameters of the terms (each read by its term's line of RewardTable(); joint_weights is robot data).
struct RewardParams {
  // Tracking terms (TWIST): exp(-scale x error).
  double joint_pos_scale = 0.15, joint_vel_scale = 0.01;
  double root_pose_scale = 5.0, root_pose_angle_factor = 0.1;
  double root_vel_scale = 1.0;  // (m/s)^-2, on the linear part (TWIST's 1: 0.3 m/s behind still earns 91%)
  double root_vel_ang_factor = 0.5;
  double key_body_scale = 10.0;
  double root_xy_scale = 10.0;         // 1/m^2
  double key_body_world_scale = 10.0;  // 1/m^2, on the sum over key points of the squared distance
  double contact_force_limit = 100.0;  // N
  double soft_limit = 0.95, soft_torque_limit = 0.9;
  double air_time_target = 0.3;       // s
  double contact_height = 0.03;       // m: a reference foot whose sole is below this is on the floor
  double feet_height_scale = 400.0;   // 1/m^2, on the sum over the feet of the squared sole-height error
  std::vector<double> joint_weights;  // per joint, for joint_pos / joint_vel (robot data: tracking_joint_weights)
};

struct RewardInputs {
  const TrackedState& s;
  const ReferenceState& r;
  const RewardParams& p;
  const std::vector<double>& range_low;  // rad, per joint
  const std::vector<double>& range_high;
  const std::vector<double>& torque_limit;  // N m, per joint (this env's, randomised)
  double dt;                                // s, control step
};

// The reward terms; their order is the order of the rew/ columns of metrics.csv.
const std::vector<RewardTerm<RewardInputs, RewardParams>>& RewardTable();
// Index of a term in RewardTable(), -1 if there is none.
int RewardTermIndex(const std::string& name);
// Every term's value (tests and tools; the env computes only the weighted ones).
std::vector<double> ComputeRewardTerms(const RewardInputs& in);

struct TerminationConfig {
  bool torso_contact = true;
  double height_error = 0.2;     // m, |root z - reference root z|
  double roll_pitch = 1.0;       // rad
  double root_speed = 5.0;       // m/s
  double key_body_error = 0.7;   // m, largest key-point error
  double max_body_error = 0.0;   // m, PHC: any single body beyond this (0: off; the imitator uses 0.25)
  double mean_body_error = 0.0;  // m, H2O's criterion in training: mean body-position error beyond this (0: off)
  double eval_body_error = 0.5;  // m, H2O: mean body-position error (evaluation mode)
};

struct TerminationInputs {
  const TrackedState& s;
  const ReferenceState& r;
  const TerminationConfig& c;
  bool evaluation;  // H2O's criterion only, every clip played to its end
  double time, duration;  // s: the clip time this step reached, the clip's length
  int steps, max_steps;   // control steps of the episode (this one included), and the training cap
};

// Training terminations (TWIST, a threshold <= 0 turns its test off) or, in evaluation mode, only H2O's
// criterion; then the time limits: the clip's end and, in training, max_episode_s. The failures' order is
// the order of the term/ columns (then term/physics).
const std::vector<TerminationTerm<TerminationInputs>>& TerminationTable();
// Slot of a failure among the table's failures (its term/ column), -1 if there is none.
int FailureIndex(const std::string& name);

// Mean over bodies of the world body-position error (m), H2O's failure measure.
double MeanBodyError(const std::vector<double>& body_w, const std::vector<double>& ref_body_w);
// Largest key-point error (m, world).
double MaxPointError(const std::vector<double>& point_w, const std::vector<double>& ref_point_w);

}  // namespace mimicpool
