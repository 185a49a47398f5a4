// Reward and termination terms of the tracking task: small pure functions of the robot's and the
// reference's state, so each can be tested on constructed states.
#pragma once

#include <string>
#include <vector>

#include "envs/tasks/tracking/tracking_config.h"

namespace mimicpool {

// The robot's state after a control step, in the quantities the terms use.
struct TrackedState {
  double root_pos[3], root_quat[4];
  double lin_vel_b[3], ang_vel_b[3];  // root frame
  double lin_vel_w[3];
  double rpy[3];
  std::vector<double> q, qd, qd_prev, tau;           // joint order
  std::vector<double> action, action_prev;
  std::vector<double> point_w, point_rel;            // key points: world, relative to root in heading frame
  std::vector<double> body_w;                        // all bodies, world
  std::vector<double> foot_contact, foot_force_n, foot_force_t, foot_speed_xy, foot_air_time_at_touchdown;
  bool torso_contact = false;
};

// The reference at the same time.
struct ReferenceState {
  double root_pos[3], root_quat[4];
  double lin_vel_b[3], ang_vel_b[3];  // reference root frame
  std::vector<double> q, qd;
  std::vector<double> point_w, point_rel;
  std::vector<double> body_w;
};

enum RewardTerm {
  kRewJointPos, kRewJointVel, kRewRootPose, kRewRootVel, kRewKeyBody,
  kRewFeetSlip, kRewContactForce, kRewStumble, kRewJointLimit, kRewTorqueLimit,
  kRewJointVelPenalty, kRewJointAcc, kRewActionRate, kRewFeetAirTime, kNumRewardTerms
};
const char* RewardTermName(int term);

// Unweighted value of each term (tracking terms in [0, 1], penalties >= 0 as counts or sums).
void ComputeRewardTerms(const TrackedState& s, const ReferenceState& r, const RewardWeights& w,
                        const std::vector<double>& range_low, const std::vector<double>& range_high,
                        const std::vector<double>& torque_limit, double dt, double* terms);
// The weight of each term (indexed like the terms).
std::vector<double> RewardWeightVector(const RewardWeights& w);

enum TerminationReason {
  kTermNone = -1, kTermTorsoContact = 0, kTermHeight, kTermOrientation, kTermRootSpeed, kTermKeyBody,
  kTermBodyError, kTermPhysics, kNumTerminationReasons
};
const char* TerminationName(int reason);

// Training terminations (TWIST) or, in evaluation mode, only H2O's criterion.
int CheckTermination(const TrackedState& s, const ReferenceState& r, const TerminationConfig& c, bool eval_mode);

// Mean over bodies of the world body-position error (m), H2O's failure measure.
double MeanBodyError(const std::vector<double>& body_w, const std::vector<double>& ref_body_w);
// Largest key-point error (m, world).
double MaxPointError(const std::vector<double>& point_w, const std::vector<double>& ref_point_w);

}  // namespace mimicpool
