// The reward and termination terms of AMO's lower policy (paper Table IV's terms; weights and sigmas in
// `[rewards]`, configs/tasks/amo_g1.toml): weight x exp(-error / sigma) for the tracking terms, weight x value
// for the penalties, each times the control dt. The env measures the step's errors once (amo_task.cc: they
// also go to the step/ and eval/ info); the terms are pure functions of them.
#pragma once

#include <vector>

#include "envs/tasks/terms.h"

namespace mimicpool {

struct AmoRewardParams {
  double lin_vel_sigma = 0.25;    // |v_xy - cmd|^2 (m^2/s^2), root frame
  double yaw_rate_sigma = 0.25;   // (wz - cmd)^2
  double torso_rp_sigma = 0.1;    // torso roll, pitch error^2 (rad^2), heading frame
  double torso_yaw_sigma = 0.1;   // torso yaw relative to the pelvis heading
  double height_sigma = 0.005;    // (h - cmd)^2 (m^2)
  double lower_ref_sigma = 1.0;   // sum over the 15 joints (q - q_ref)^2, q_ref = AMO's output (w/o AMO: default)
};

// One control step's errors against the commands, and the penalties' raw values.
struct AmoStepErrors {
  double vx = 0, vy = 0, yaw_rate = 0;   // m/s, rad/s: robot minus command (root frame)
  double roll = 0, pitch = 0, yaw = 0;   // rad, torso in the heading frame minus command, wrapped
  double height = 0;                     // m, pelvis minus command
  double lower_ref = 0;                  // rad^2, sum over the lower joints of (q - q_ref)^2
  double action_rate = 0;                // sum (a - a_prev)^2 of the lower actions
  double torques = 0;                    // sum tau^2 (N^2 m^2)
  double ang_vel_xy = 0;                 // pelvis roll and pitch rate^2
  double feet_slip = 0;                  // sum over feet in contact of horizontal foot speed^2
  double contact = 0;                    // share of feet whose contact matches the gait (standing: both down)
};

struct AmoRewardInputs {
  const AmoStepErrors& e;
  const AmoRewardParams& p;
};

// The rew/ names are the table's, in order.
const std::vector<RewardTerm<AmoRewardInputs, AmoRewardParams>>& AmoRewardTable();

}  // namespace mimicpool
