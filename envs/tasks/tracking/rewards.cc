#include "envs/tasks/tracking/rewards.h"

#include <algorithm>
#include <cmath>

#include "envs/mujoco/quat.h"

namespace mimicpool {
namespace {

inline double Sq(double x) { return x * x; }
// Sum of squared differences of two flat point lists (x y z per point).
double SumSqDiff(const std::vector<double>& a, const std::vector<double>& b) {
  double e = 0;
  for (size_t k = 0; k < a.size(); ++k) e += Sq(a[k] - b[k]);
  return e;
}

// ---- Tracking (TWIST) ----
double JointPos(const RewardInputs& in) {
  double e = 0;
  for (size_t j = 0; j < in.s.q.size(); ++j) e += in.p.joint_weights[j] * Sq(in.s.q[j] - in.r.q[j]);
  return std::exp(-in.p.joint_pos_scale * e);
}
double JointVel(const RewardInputs& in) {
  double e = 0;
  for (size_t j = 0; j < in.s.q.size(); ++j) e += in.p.joint_weights[j] * Sq(in.s.qd[j] - in.r.qd[j]);
  return std::exp(-in.p.joint_vel_scale * e);
}
double RootPose(const RewardInputs& in) {
  const double angle = quat::AngleBetween(in.s.root_quat, in.r.root_quat);
  return std::exp(-in.p.root_pose_scale *
                  (Sq(in.s.root_pos[2] - in.r.root_pos[2]) + in.p.root_pose_angle_factor * Sq(angle)));
}
double RootVel(const RewardInputs& in) {
  double dv = 0, dw = 0;
  for (int k = 0; k < 3; ++k) {
    dv += Sq(in.s.lin_vel_b[k] - in.r.lin_vel_b[k]);
    dw += Sq(in.s.ang_vel_b[k] - in.r.ang_vel_b[k]);
  }
  return std::exp(-(in.p.root_vel_scale * dv + in.p.root_vel_ang_factor * dw));
}
double KeyBody(const RewardInputs& in) {
  return std::exp(-in.p.key_body_scale * SumSqDiff(in.s.point_rel, in.r.point_rel));
}
// The root's x y in the world: TWIST's terms are all local, so a policy that keeps up with the reference's
// velocity can still drift away from where it is, which H2O's evaluation (world coordinates) fails on.
double RootXy(const RewardInputs& in) {
  return std::exp(-in.p.root_xy_scale *
                  (Sq(in.s.root_pos[0] - in.r.root_pos[0]) + Sq(in.s.root_pos[1] - in.r.root_pos[1])));
}
// The key points (hands, elbows, knees, ankles, head) in the world, as H2O's and PHC's body-position terms:
// key_body compares them relative to the root, so feet that land short of the reference's footholds cost
// nothing there as long as the root's own error (root_xy) stays small.
double KeyBodyWorld(const RewardInputs& in) {
  return std::exp(-in.p.key_body_world_scale * SumSqDiff(in.s.point_w, in.r.point_w));
}

// ---- Feet ----
double FeetSlip(const RewardInputs& in) {
  double v = 0;
  for (size_t f = 0; f < in.s.foot_contact.size(); ++f) v += in.s.foot_contact[f] * Sq(in.s.foot_speed_xy[f]);
  return v;
}
double FeetContactForce(const RewardInputs& in) {
  double v = 0;
  for (double n : in.s.foot_force_n) v += std::max(0.0, n - in.p.contact_force_limit);
  return v;
}
double Stumble(const RewardInputs& in) {
  double v = 0;
  for (size_t f = 0; f < in.s.foot_contact.size(); ++f)
    v += in.s.foot_force_t[f] > 4.0 * std::max(in.s.foot_force_n[f], 1e-6) ? 1.0 : 0.0;
  return v;
}
double FeetAirTime(const RewardInputs& in) {
  double v = 0;
  for (double t : in.s.foot_air_time_at_touchdown) v += t > 0 ? t - in.p.air_time_target : 0.0;
  return v;
}

// The fraction of feet whose contact (on the floor or not) is the reference's: the tracking terms pay for
// poses, so a policy can shuffle a walk, sliding a foot the reference lifts, and still earn most of them.
double FeetContactMatch(const RewardInputs& in) {
  const size_t n = in.s.foot_contact.size();
  double v = 0;
  for (size_t f = 0; f < n; ++f) {
    const bool ref_down = in.r.foot_lowest_z[f] < in.p.contact_height;
    v += (in.s.foot_contact[f] > 0.5) == ref_down ? 1.0 : 0.0;
  }
  return n ? v / n : 1.0;
}

// The soles' heights against the reference's: the feet are key points, but key_body's scale over 9 points
// leaves 96% of that term to a swing foot 6.5 cm too low, and a walk tracked with the feet dragging falls
// behind (docs/experiments/notebook.md, "Walking: what a per-step trace shows").
double FeetHeight(const RewardInputs& in) {
  double e = 0;
  for (size_t f = 0; f < in.s.foot_lowest_z.size(); ++f) e += Sq(in.s.foot_lowest_z[f] - in.r.foot_lowest_z[f]);
  return std::exp(-in.p.feet_height_scale * e);
}

// ---- Joints and actions ----
double JointLimit(const RewardInputs& in) {
  double v = 0;
  for (size_t j = 0; j < in.s.q.size(); ++j) {
    const double mid = 0.5 * (in.range_low[j] + in.range_high[j]),
                 half = 0.5 * (in.range_high[j] - in.range_low[j]) * in.p.soft_limit;
    v += std::max(0.0, in.s.q[j] - (mid + half)) + std::max(0.0, (mid - half) - in.s.q[j]);
  }
  return v;
}
double TorqueLimit(const RewardInputs& in) {
  double v = 0;
  for (size_t j = 0; j < in.s.q.size(); ++j)
    v += std::max(0.0, std::abs(in.s.tau[j]) - in.p.soft_torque_limit * in.torque_limit[j]);
  return v;
}
double JointVelPenalty(const RewardInputs& in) {
  double v = 0;
  for (double qd : in.s.qd) v += Sq(qd);
  return v;
}
double JointAcc(const RewardInputs& in) {
  double v = 0;
  for (size_t j = 0; j < in.s.q.size(); ++j) v += Sq((in.s.qd[j] - in.s.qd_prev[j]) / in.dt);
  return v;
}
double ActionRate(const RewardInputs& in) {
  double v = 0;
  for (size_t j = 0; j < in.s.q.size(); ++j) v += Sq(in.s.action[j] - in.s.action_prev[j]);
  return v;
}

using P = RewardParams;
// The order is the order of the rew/ columns of metrics.csv.
const std::vector<RewardTerm<RewardInputs, P>> kRewardTable = {
    {"joint_pos", JointPos, 0.6, {{"joint_pos_scale", &P::joint_pos_scale}}},
    {"joint_vel", JointVel, 0.2, {{"joint_vel_scale", &P::joint_vel_scale}}},
    {"root_pose", RootPose, 0.6,
     {{"root_pose_scale", &P::root_pose_scale}, {"root_pose_angle_factor", &P::root_pose_angle_factor}}},
    {"root_vel", RootVel, 1.0, {{"root_vel_scale", &P::root_vel_scale}, {"root_vel_ang_factor", &P::root_vel_ang_factor}}},
    {"key_body", KeyBody, 2.0, {{"key_body_scale", &P::key_body_scale}}},
    {"feet_slip", FeetSlip, -0.1, {}},
    {"feet_contact_force", FeetContactForce, -5e-4, {{"contact_force_limit", &P::contact_force_limit}}},
    {"stumble", Stumble, -0.0, {}},
    {"joint_limit", JointLimit, -5.0, {{"soft_limit", &P::soft_limit}}},
    {"torque_limit", TorqueLimit, -0.0, {{"soft_torque_limit", &P::soft_torque_limit}}},
    {"joint_vel_penalty", JointVelPenalty, -1e-4, {}},
    {"joint_acc", JointAcc, -2.5e-7, {}},
    {"action_rate", ActionRate, -0.01, {}},
    {"feet_air_time", FeetAirTime, 0.0, {{"air_time_target", &P::air_time_target}}},
    {"root_xy", RootXy, 0.0, {{"root_xy_scale", &P::root_xy_scale}}},
    {"key_body_world", KeyBodyWorld, 0.0, {{"key_body_world_scale", &P::key_body_world_scale}}},
    {"feet_contact_match", FeetContactMatch, 0.0, {{"contact_height", &P::contact_height}}},
    {"feet_height", FeetHeight, 0.0, {{"feet_height_scale", &P::feet_height_scale}}},
};

// ---- Terminations ----
using T = TerminationInputs;
bool TorsoContact(const T& in) { return in.c.torso_contact && in.s.torso_contact; }
bool HeightError(const T& in) {
  return in.c.height_error > 0 && std::abs(in.s.root_pos[2] - in.r.root_pos[2]) > in.c.height_error;
}
bool Orientation(const T& in) {
  return in.c.roll_pitch > 0 && (std::abs(in.s.rpy[0]) > in.c.roll_pitch || std::abs(in.s.rpy[1]) > in.c.roll_pitch);
}
bool RootSpeed(const T& in) {
  const double* v = in.s.lin_vel_w;
  return in.c.root_speed > 0 && std::sqrt(Sq(v[0]) + Sq(v[1]) + Sq(v[2])) > in.c.root_speed;
}
bool KeyBodyError(const T& in) {
  return in.c.key_body_error > 0 && MaxPointError(in.s.point_w, in.r.point_w) > in.c.key_body_error;
}
// Evaluation: H2O's criterion; training: PHC's single-body limit, then H2O's mean with a margin.
bool BodyError(const T& in) {
  if (in.evaluation) return MeanBodyError(in.s.body_w, in.r.body_w) > in.c.eval_body_error;
  if (in.c.max_body_error > 0 && MaxPointError(in.s.body_w, in.r.body_w) > in.c.max_body_error) return true;
  return in.c.mean_body_error > 0 && MeanBodyError(in.s.body_w, in.r.body_w) > in.c.mean_body_error;
}
bool ClipEnd(const T& in) { return in.time >= in.duration - 1e-9; }
bool EpisodeLimit(const T& in) { return in.steps >= in.max_steps; }

const std::vector<TerminationTerm<T>> kTerminationTable = {
    {"torso_contact", TorsoContact, false, true},
    {"height", HeightError, false, true},
    {"orientation", Orientation, false, true},
    {"root_speed", RootSpeed, false, true},
    {"key_body", KeyBodyError, false, true},
    {"body_error", BodyError},
    {"clip_end", ClipEnd, true},
    {"episode_limit", EpisodeLimit, true, true},
};

}  // namespace

const std::vector<RewardTerm<RewardInputs, RewardParams>>& RewardTable() { return kRewardTable; }
int RewardTermIndex(const std::string& name) { return TermIndex(kRewardTable, name); }

std::vector<double> ComputeRewardTerms(const RewardInputs& in) {
  std::vector<double> v;
  for (const auto& t : kRewardTable) v.push_back(t.value(in));
  return v;
}

const std::vector<TerminationTerm<TerminationInputs>>& TerminationTable() { return kTerminationTable; }
int FailureIndex(const std::string& name) {
  const std::vector<std::string> names = FailureNames(kTerminationTable);
  const auto it = std::find(names.begin(), names.end(), name);
  return it == names.end() ? -1 : static_cast<int>(it - names.begin());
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
    worst = std::max(
        worst, std::sqrt(Sq(a[3 * i] - b[3 * i]) + Sq(a[3 * i + 1] - b[3 * i + 1]) + Sq(a[3 * i + 2] - b[3 * i + 2])));
  return worst;
}

}  // namespace mimicpool
