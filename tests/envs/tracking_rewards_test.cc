// Reward and termination terms on constructed states.
#include "envs/tasks/tracking/rewards.h"

#include <cmath>

#include <gtest/gtest.h>

namespace mimicpool {
namespace {

constexpr int kJ = 3, kK = 2, kB = 2;

void MakePerfect(TrackedState* s, ReferenceState* r) {
  for (auto* p : {s->root_pos, r->root_pos}) p[0] = 0, p[1] = 0, p[2] = 0.8;
  for (auto* q : {s->root_quat, r->root_quat}) q[0] = 1, q[1] = q[2] = q[3] = 0;
  for (int k = 0; k < 3; ++k) s->lin_vel_b[k] = r->lin_vel_b[k] = s->ang_vel_b[k] = r->ang_vel_b[k] = s->lin_vel_w[k] = 0.1 * k;
  s->rpy[0] = s->rpy[1] = s->rpy[2] = 0;
  s->q = r->q = {0.1, 0.2, 0.3};
  s->qd = r->qd = {1, -1, 0.5};
  s->qd_prev = s->qd;
  s->tau = {0, 0, 0};
  s->action = s->action_prev = {0, 0, 0};
  s->point_w = r->point_w = s->point_rel = r->point_rel = std::vector<double>(3 * kK, 0.2);
  s->body_w = r->body_w = std::vector<double>(3 * kB, 0.5);
  s->foot_contact = {1, 1};
  s->foot_force_n = {150, 50};
  s->foot_force_t = {1, 1};
  s->foot_speed_xy = {0, 0};
  s->foot_air_time_at_touchdown = {0, 0};
}

RewardWeights Weights() {
  RewardWeights w;
  w.joint_weights = {1.0, 0.8, 0.5};
  return w;
}

const std::vector<double> kLo = {-1, -1, -1}, kHi = {1, 1, 1}, kTau = {10, 10, 10};

TEST(TrackingRewards, PerfectTrackingGivesTheMaximum) {
  TrackedState s;
  ReferenceState r;
  MakePerfect(&s, &r);
  double t[kNumRewardTerms];
  ComputeRewardTerms(s, r, Weights(), kLo, kHi, kTau, 0.02, t);
  for (int k : {kRewJointPos, kRewJointVel, kRewRootPose, kRewRootVel, kRewKeyBody}) EXPECT_DOUBLE_EQ(t[k], 1.0) << RewardTermName(k);
  EXPECT_DOUBLE_EQ(t[kRewJointLimit], 0.0);
  EXPECT_DOUBLE_EQ(t[kRewActionRate], 0.0);
  EXPECT_DOUBLE_EQ(t[kRewJointAcc], 0.0);
  EXPECT_DOUBLE_EQ(t[kRewContactForce], 50.0);  // 150 N on one foot, 100 N allowed
}

TEST(TrackingRewards, KnownErrorsGiveTheFormulasValues) {
  TrackedState s;
  ReferenceState r;
  MakePerfect(&s, &r);
  const RewardWeights w = Weights();
  s.q[1] += 0.5;                        // weighted squared error 0.8 * 0.25
  s.qd[0] += 2.0;                       // 1.0 * 4
  s.root_pos[2] += 0.1;                 // dz^2 = 0.01
  s.root_quat[0] = std::cos(0.25);      // 0.5 rad about z
  s.root_quat[3] = std::sin(0.25);
  s.lin_vel_b[0] += 0.3;
  s.ang_vel_b[2] += 1.0;
  s.point_rel[0] += 0.1;
  s.point_rel[4] -= 0.2;
  s.action = {0.5, 0, 0};
  s.q[2] = 0.99;                        // soft limit 0.95: 0.04 beyond
  double t[kNumRewardTerms];
  ComputeRewardTerms(s, r, w, kLo, kHi, kTau, 0.02, t);
  EXPECT_NEAR(t[kRewJointPos], std::exp(-0.15 * (0.8 * 0.25 + 0.5 * std::pow(0.99 - 0.3, 2))), 1e-12);
  EXPECT_NEAR(t[kRewJointVel], std::exp(-0.01 * 4.0), 1e-12);
  EXPECT_NEAR(t[kRewRootPose], std::exp(-5.0 * (0.01 + 0.1 * 0.25)), 1e-9);
  EXPECT_NEAR(t[kRewRootVel], std::exp(-(0.09 + 0.5 * 1.0)), 1e-12);
  EXPECT_NEAR(t[kRewKeyBody], std::exp(-10.0 * (0.01 + 0.04)), 1e-12);
  EXPECT_NEAR(t[kRewActionRate], 0.25, 1e-12);
  EXPECT_NEAR(t[kRewJointLimit], 0.04, 1e-12);
}

TEST(TrackingRewards, PenaltiesOnConstructedStates) {
  TrackedState s;
  ReferenceState r;
  MakePerfect(&s, &r);
  s.foot_speed_xy = {0.5, 0.2};
  s.foot_contact = {1, 0};
  s.foot_force_t = {700, 1};  // > 4x the normal force of 150 N: a stumble
  s.tau = {9.5, 0, -2};       // soft torque limit 0.9 x 10
  s.qd_prev = {0, -1, 0.5};   // 1 rad/s change in 0.02 s on joint 0
  s.foot_air_time_at_touchdown = {0.5, 0};
  double t[kNumRewardTerms];
  RewardWeights w = Weights();
  ComputeRewardTerms(s, r, w, kLo, kHi, kTau, 0.02, t);
  EXPECT_NEAR(t[kRewFeetSlip], 0.25, 1e-12);
  EXPECT_NEAR(t[kRewStumble], 1.0, 1e-12);
  EXPECT_NEAR(t[kRewTorqueLimit], 0.5, 1e-12);
  EXPECT_NEAR(t[kRewJointAcc], 2500.0, 1e-9);
  EXPECT_NEAR(t[kRewJointVelPenalty], 1 + 1 + 0.25, 1e-12);
  EXPECT_NEAR(t[kRewFeetAirTime], 0.5 - w.air_time_target, 1e-12);
}

TEST(TrackingTerminations, EachConditionEndsTheEpisode) {
  TerminationConfig c;
  TrackedState s;
  ReferenceState r;
  MakePerfect(&s, &r);
  EXPECT_EQ(CheckTermination(s, r, c, false), kTermNone);
  TrackedState x = s;
  x.torso_contact = true;
  EXPECT_EQ(CheckTermination(x, r, c, false), kTermTorsoContact);
  x = s;
  x.root_pos[2] -= 0.25;
  EXPECT_EQ(CheckTermination(x, r, c, false), kTermHeight);
  x = s;
  x.rpy[1] = 1.1;
  EXPECT_EQ(CheckTermination(x, r, c, false), kTermOrientation);
  x = s;
  x.lin_vel_w[0] = 6;
  EXPECT_EQ(CheckTermination(x, r, c, false), kTermRootSpeed);
  x = s;
  x.point_w[3] += 0.75;
  EXPECT_EQ(CheckTermination(x, r, c, false), kTermKeyBody);
  // Evaluation: only H2O's mean body error counts.
  x = s;
  x.torso_contact = true;
  x.root_pos[2] -= 0.5;
  EXPECT_EQ(CheckTermination(x, r, c, true), kTermNone);
  for (double& v : x.body_w) v += 0.3;  // |(0.3, 0.3, 0.3)| = 0.52 m on every body
  EXPECT_EQ(CheckTermination(x, r, c, true), kTermBodyError);
  EXPECT_NEAR(MeanBodyError(x.body_w, r.body_w), std::sqrt(0.27), 1e-12);
}

}  // namespace
}  // namespace mimicpool
