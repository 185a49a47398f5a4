#include "envs/tasks/tracking/rewards.h"

#include <algorithm>
#include <cmath>

#include "envs/mujoco/quat.h"

namespace mimicpool {
namespace {
inline double Sq(double x) { return x * x; }
}  // namespace

const char* RewardTermName(int term) {
  static const char* kNames[kNumRewardTerms] = {
      "joint_pos", "joint_vel", "root_pose", "root_vel", "key_body", "feet_slip", "feet_contact_force",
      "stumble", "joint_limit", "torque_limit", "joint_vel_penalty", "joint_acc", "action_rate", "feet_air_time"};
  return kNames[term];
}

std::vector<double> RewardWeightVector(const RewardWeights& w) {
  return {w.joint_pos, w.joint_vel, w.root_pose, w.root_vel, w.key_body, w.feet_slip, w.feet_contact_force,
          w.stumble, w.joint_limit, w.torque_limit, w.joint_vel_penalty, w.joint_acc, w.action_rate, w.feet_air_time};
}

void ComputeRewardTerms(const TrackedState& s, const ReferenceState& r, const RewardWeights& w,
                        const std::vector<double>& lo, const std::vector<double>& hi,
                        const std::vector<double>& torque_limit, double dt, double* t) {
  const size_t nj = s.q.size();
  double e_q = 0, e_qd = 0;
  for (size_t j = 0; j < nj; ++j) {
    e_q += w.joint_weights[j] * Sq(s.q[j] - r.q[j]);
    e_qd += w.joint_weights[j] * Sq(s.qd[j] - r.qd[j]);
  }
  t[kRewJointPos] = std::exp(-w.joint_pos_scale * e_q);
  t[kRewJointVel] = std::exp(-w.joint_vel_scale * e_qd);
  const double angle = quat::AngleBetween(s.root_quat, r.root_quat);
  t[kRewRootPose] = std::exp(-w.root_pose_scale * (Sq(s.root_pos[2] - r.root_pos[2]) + w.root_pose_angle_factor * Sq(angle)));
  double dv = 0, dw = 0;
  for (int k = 0; k < 3; ++k) {
    dv += Sq(s.lin_vel_b[k] - r.lin_vel_b[k]);
    dw += Sq(s.ang_vel_b[k] - r.ang_vel_b[k]);
  }
  t[kRewRootVel] = std::exp(-(dv + w.root_vel_ang_factor * dw));
  double dp = 0;
  for (size_t k = 0; k < s.point_rel.size(); ++k) dp += Sq(s.point_rel[k] - r.point_rel[k]);
  t[kRewKeyBody] = std::exp(-w.key_body_scale * dp);

  double slip = 0, force = 0, stumble = 0, air = 0;
  for (size_t f = 0; f < s.foot_contact.size(); ++f) {
    slip += s.foot_contact[f] * Sq(s.foot_speed_xy[f]);
    force += std::max(0.0, s.foot_force_n[f] - w.contact_force_limit);
    stumble += s.foot_force_t[f] > 4.0 * std::max(s.foot_force_n[f], 1e-6) ? 1.0 : 0.0;
    air += s.foot_air_time_at_touchdown[f] > 0 ? s.foot_air_time_at_touchdown[f] - w.air_time_target : 0.0;
  }
  t[kRewFeetSlip] = slip;
  t[kRewContactForce] = force;
  t[kRewStumble] = stumble;
  t[kRewFeetAirTime] = air;
  double limit = 0, torque = 0, vel = 0, acc = 0, rate = 0;
  for (size_t j = 0; j < nj; ++j) {
    const double mid = 0.5 * (lo[j] + hi[j]), half = 0.5 * (hi[j] - lo[j]) * w.soft_limit;
    limit += std::max(0.0, s.q[j] - (mid + half)) + std::max(0.0, (mid - half) - s.q[j]);
    torque += std::max(0.0, std::abs(s.tau[j]) - w.soft_torque_limit * torque_limit[j]);
    vel += Sq(s.qd[j]);
    acc += Sq((s.qd[j] - s.qd_prev[j]) / dt);
    rate += Sq(s.action[j] - s.action_prev[j]);
  }
  t[kRewJointLimit] = limit;
  t[kRewTorqueLimit] = torque;
  t[kRewJointVelPenalty] = vel;
  t[kRewJointAcc] = acc;
  t[kRewActionRate] = rate;
}

const char* TerminationName(int reason) {
  static const char* kNames[kNumTerminationReasons] = {"torso_contact", "height", "orientation", "root_speed",
                                                       "key_body", "body_error", "physics"};
  return kNames[reason];
}

double MeanBodyError(const std::vector<double>& a, const std::vector<double>& b) {
  const size_t n = a.size() / 3;
  double sum = 0;
  for (size_t i = 0; i < n; ++i)
    sum += std::sqrt(Sq(a[3 * i] - b[3 * i]) + Sq(a[3 * i + 1] - b[3 * i + 1]) + Sq(a[3 * i + 2] - b[3 * i + 2]));
  return n ? sum / n : 0.0;
}

double MaxPointError(const std::vector<double>& a, const std::vector<double>& b) {
  double worst = 0;
  for (size_t i = 0; i < a.size() / 3; ++i)
    worst = std::max(worst, std::sqrt(Sq(a[3 * i] - b[3 * i]) + Sq(a[3 * i + 1] - b[3 * i + 1]) + Sq(a[3 * i + 2] - b[3 * i + 2])));
  return worst;
}

int CheckTermination(const TrackedState& s, const ReferenceState& r, const TerminationConfig& c, bool eval_mode) {
  if (eval_mode) return MeanBodyError(s.body_w, r.body_w) > c.eval_body_error ? kTermBodyError : kTermNone;
  // A threshold <= 0 turns its test off.
  if (c.torso_contact && s.torso_contact) return kTermTorsoContact;
  if (c.height_error > 0 && std::abs(s.root_pos[2] - r.root_pos[2]) > c.height_error) return kTermHeight;
  if (c.roll_pitch > 0 && (std::abs(s.rpy[0]) > c.roll_pitch || std::abs(s.rpy[1]) > c.roll_pitch)) return kTermOrientation;
  if (c.root_speed > 0 && std::sqrt(Sq(s.lin_vel_w[0]) + Sq(s.lin_vel_w[1]) + Sq(s.lin_vel_w[2])) > c.root_speed)
    return kTermRootSpeed;
  if (c.key_body_error > 0 && MaxPointError(s.point_w, r.point_w) > c.key_body_error) return kTermKeyBody;
  if (c.max_body_error > 0 && MaxPointError(s.body_w, r.body_w) > c.max_body_error) return kTermBodyError;
  return kTermNone;
}

}  // namespace mimicpool
