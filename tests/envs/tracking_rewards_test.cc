// Reward and termination terms on constructed states.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

#include "envs/tasks/tracking/rewards.h"

namespace mimicpool {
namespace {

constexpr int kJ = 3, kK = 2, kB = 2;

void MakePerfect(TrackedState* s, ReferenceState* r) {
  for (auto* p : {s->root_pos, r->root_pos}) p[0] = 0, p[1] = 0, p[2] = 0.8;
  for (auto* q : {s->root_quat, r->root_quat}) q[0] = 1, q[1] = q[2] = q[3] = 0;
  for (int k = 0; k < 3; ++k)
    s->lin_vel_b[k] = r->lin_vel_b[k] = s->ang_vel_b[k] = r->ang_vel_b[k] = s->lin_vel_w[k] = 0.1 * k;
  s->rpy[0] = s->rpy[1] = s->rpy[2] = 0;
  s->q = r->q = {0.1, 0.2, 0.3};
  s->qd = r->qd = {1, -1, 0.5};
  s->qd_prev = s->qd;
  s->tau = {0, 0, 0};
  s->action = s->action_prev = {0, 0, 0};
  s->point_w = r->point_w = s->point_rel = r->point_rel = std::vector<double>(3 * kK, 0.2);
  s->body_w = r->body_w = std::vector<double>(3 * kB, 0.5);
  s->foot_contact = {1, 1};
  r->foot_lowest_z = {0.0, 0.01};  // both reference soles on the floor (below contact_height)
  s->foot_force_n = {150, 50};
  s->foot_force_t = {1, 1};
  s->foot_speed_xy = {0, 0};
  s->foot_air_time_at_touchdown = {0, 0};
  s->foot_lowest_z = r->foot_lowest_z;
}

RewardParams Params() {
  RewardParams p;
  p.joint_weights = {1.0, 0.8, 0.5};
  return p;
}

const std::vector<double> kLo = {-1, -1, -1}, kHi = {1, 1, 1}, kTau = {10, 10, 10};

// Every term's value by name.
std::map<std::string, double> Terms(const TrackedState& s, const ReferenceState& r, const RewardParams& p) {
  const std::vector<double> v = ComputeRewardTerms(RewardInputs{s, r, p, kLo, kHi, kTau, 0.02});
  std::map<std::string, double> t;
  for (size_t k = 0; k < v.size(); ++k) t[RewardTable()[k].name] = v[k];
  return t;
}

TEST(TrackingRewards, TheTableHasUniqueNamesAndIndexFindsThem) {
  std::set<std::string> names;
  for (const auto& t : RewardTable()) {
    EXPECT_TRUE(names.insert(t.name).second) << "duplicate reward term " << t.name;
    EXPECT_EQ(RewardTable()[RewardTermIndex(t.name)].name, std::string(t.name));
  }
  EXPECT_EQ(RewardTermIndex("no_such_term"), -1);
  EXPECT_EQ(names.size(), 18u);
}

TEST(TrackingRewards, PerfectTrackingGivesTheMaximum) {
  TrackedState s;
  ReferenceState r;
  MakePerfect(&s, &r);
  auto t = Terms(s, r, Params());
  for (const char* k : {"joint_pos", "joint_vel", "root_pose", "root_vel", "key_body", "root_xy", "key_body_world",
                        "feet_contact_match", "feet_height"})
    EXPECT_DOUBLE_EQ(t[k], 1.0) << k;
  EXPECT_DOUBLE_EQ(t["joint_limit"], 0.0);
  EXPECT_DOUBLE_EQ(t["action_rate"], 0.0);
  EXPECT_DOUBLE_EQ(t["joint_acc"], 0.0);
  EXPECT_DOUBLE_EQ(t["feet_contact_force"], 50.0);  // 150 N on one foot, 100 N allowed
}

TEST(TrackingRewards, KnownErrorsGiveTheFormulasValues) {
  TrackedState s;
  ReferenceState r;
  MakePerfect(&s, &r);
  const RewardParams w = Params();
  s.q[1] += 0.5;                    // weighted squared error 0.8 * 0.25
  s.qd[0] += 2.0;                   // 1.0 * 4
  s.root_pos[2] += 0.1;             // dz^2 = 0.01
  s.root_quat[0] = std::cos(0.25);  // 0.5 rad about z
  s.root_quat[3] = std::sin(0.25);
  s.lin_vel_b[0] += 0.3;
  s.ang_vel_b[2] += 1.0;
  s.point_rel[0] += 0.1;
  s.point_rel[4] -= 0.2;
  s.root_pos[0] += 0.2;  // drift in the world: only root_xy sees it
  s.root_pos[1] -= 0.1;
  s.point_w[3] -= 0.3;  // a key point short of its place in the world: only key_body_world sees it
  s.action = {0.5, 0, 0};
  s.q[2] = 0.99;  // soft limit 0.95: 0.04 beyond
  auto t = Terms(s, r, w);
  EXPECT_NEAR(t["joint_pos"], std::exp(-0.15 * (0.8 * 0.25 + 0.5 * std::pow(0.99 - 0.3, 2))), 1e-12);
  EXPECT_NEAR(t["joint_vel"], std::exp(-0.01 * 4.0), 1e-12);
  EXPECT_NEAR(t["root_pose"], std::exp(-5.0 * (0.01 + 0.1 * 0.25)), 1e-9);
  EXPECT_NEAR(t["root_vel"], std::exp(-(0.09 + 0.5 * 1.0)), 1e-12);
  EXPECT_NEAR(t["key_body"], std::exp(-10.0 * (0.01 + 0.04)), 1e-12);
  EXPECT_NEAR(t["root_xy"], std::exp(-10.0 * (0.04 + 0.01)), 1e-12);
  EXPECT_NEAR(t["key_body_world"], std::exp(-10.0 * 0.09), 1e-12);
  EXPECT_NEAR(t["action_rate"], 0.25, 1e-12);
  EXPECT_NEAR(t["joint_limit"], 0.04, 1e-12);
  RewardParams sharp = w;
  sharp.root_vel_scale = 4.0;  // scales the linear part only
  EXPECT_NEAR(Terms(s, r, sharp)["root_vel"], std::exp(-(4.0 * 0.09 + 0.5 * 1.0)), 1e-12);
}

TEST(TrackingRewards, FeetContactMatchCountsTheFeetOnTheFloorWhereTheReferencesAre) {
  TrackedState s;
  ReferenceState r;
  MakePerfect(&s, &r);
  const RewardParams w = Params();
  r.foot_lowest_z = {0.08, 0.0};                                // the reference lifts its left foot
  EXPECT_DOUBLE_EQ(Terms(s, r, w)["feet_contact_match"], 0.5);  // the robot slides it instead
  s.foot_contact = {0, 1};
  EXPECT_DOUBLE_EQ(Terms(s, r, w)["feet_contact_match"], 1.0);
  s.foot_contact = {1, 0};
  EXPECT_DOUBLE_EQ(Terms(s, r, w)["feet_contact_match"], 0.0);
  r.foot_lowest_z = {w.contact_height - 1e-3, w.contact_height + 1e-3};  // the threshold is contact_height
  EXPECT_DOUBLE_EQ(Terms(s, r, w)["feet_contact_match"], 1.0);
}

TEST(TrackingRewards, FeetHeightComparesTheSolesWithTheReferences) {
  TrackedState s;
  ReferenceState r;
  MakePerfect(&s, &r);
  RewardParams w = Params();
  r.foot_lowest_z = {0.08, 0.0};   // the reference lifts its left sole 8 cm
  s.foot_lowest_z = {0.015, 0.0};  // the robot drags it 1.5 cm up
  EXPECT_NEAR(Terms(s, r, w)["feet_height"], std::exp(-400.0 * 0.065 * 0.065), 1e-12);
  s.foot_lowest_z = {0.08, 0.03};  // both feet count
  EXPECT_NEAR(Terms(s, r, w)["feet_height"], std::exp(-400.0 * 0.03 * 0.03), 1e-12);
  w.feet_height_scale = 100.0;
  EXPECT_NEAR(Terms(s, r, w)["feet_height"], std::exp(-100.0 * 0.03 * 0.03), 1e-12);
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
  const RewardParams w = Params();
  auto t = Terms(s, r, w);
  EXPECT_NEAR(t["feet_slip"], 0.25, 1e-12);
  EXPECT_NEAR(t["stumble"], 1.0, 1e-12);
  EXPECT_NEAR(t["torque_limit"], 0.5, 1e-12);
  EXPECT_NEAR(t["joint_acc"], 2500.0, 1e-9);
  EXPECT_NEAR(t["joint_vel_penalty"], 1 + 1 + 0.25, 1e-12);
  EXPECT_NEAR(t["feet_air_time"], 0.5 - w.air_time_target, 1e-12);
}

// The failure that ends the episode ("" none, "time_out" a time limit) at clip time `time` of a 10 s clip.
std::string Ended(const TrackedState& s, const ReferenceState& r, const TerminationConfig& c, bool eval,
                  double time = 1.0, int steps = 50) {
  const TerminationInputs in{s, r, c, eval, time, 10.0, steps, 1000};
  const StepEnd end = CheckTerminations(TerminationTable(), in, eval);
  if (end.time_out) return "time_out";
  return end.reason < 0 ? "" : FailureNames(TerminationTable())[end.reason];
}

TEST(TrackingTerminations, EachConditionEndsTheEpisode) {
  TerminationConfig c;
  TrackedState s;
  ReferenceState r;
  MakePerfect(&s, &r);
  EXPECT_EQ(Ended(s, r, c, false), "");
  TrackedState x = s;
  x.torso_contact = true;
  EXPECT_EQ(Ended(x, r, c, false), "torso_contact");
  x = s;
  x.root_pos[2] -= 0.25;
  EXPECT_EQ(Ended(x, r, c, false), "height");
  x = s;
  x.rpy[1] = 1.1;
  EXPECT_EQ(Ended(x, r, c, false), "orientation");
  x = s;
  x.lin_vel_w[0] = 6;
  EXPECT_EQ(Ended(x, r, c, false), "root_speed");
  x = s;
  x.point_w[3] += 0.75;
  EXPECT_EQ(Ended(x, r, c, false), "key_body");
  // The mean body error in training: off by default, and the mean (not the largest body) counts.
  x = s;
  x.body_w[0] += 0.45;
  EXPECT_EQ(Ended(x, r, c, false), "");
  TerminationConfig mean = c;
  mean.mean_body_error = 0.4;
  EXPECT_EQ(Ended(x, r, mean, false), "") << "one body 0.45 m off is not a mean of 0.4 m";
  for (double& v : x.body_w) v += 0.25;
  EXPECT_EQ(Ended(x, r, c, false), "");
  EXPECT_EQ(Ended(x, r, mean, false), "body_error");
  // Evaluation: only H2O's mean body error counts.
  x = s;
  x.torso_contact = true;
  x.root_pos[2] -= 0.5;
  EXPECT_EQ(Ended(x, r, c, true), "");
  for (double& v : x.body_w) v += 0.3;  // |(0.3, 0.3, 0.3)| = 0.52 m on every body
  EXPECT_EQ(Ended(x, r, c, true), "body_error");
  EXPECT_NEAR(MeanBodyError(x.body_w, r.body_w), std::sqrt(0.27), 1e-12);
  EXPECT_EQ(FailureIndex("body_error"), 5);
  EXPECT_EQ(FailureIndex("clip_end"), -1) << "a time limit has no term/ column";
}

TEST(TrackingTerminations, TheClipsEndAndTheStepCapAreTimeLimitsAndAFailureWinsOverThem) {
  TerminationConfig c;
  TrackedState s;
  ReferenceState r;
  MakePerfect(&s, &r);
  EXPECT_EQ(Ended(s, r, c, false, 10.0), "time_out");
  EXPECT_EQ(Ended(s, r, c, true, 10.0), "time_out");
  EXPECT_EQ(Ended(s, r, c, false, 5.0, 1000), "time_out");
  EXPECT_EQ(Ended(s, r, c, true, 5.0, 1000), "") << "evaluation plays a clip to its end";
  s.torso_contact = true;
  EXPECT_EQ(Ended(s, r, c, false, 10.0), "torso_contact");
}

}  // namespace
}  // namespace mimicpool
