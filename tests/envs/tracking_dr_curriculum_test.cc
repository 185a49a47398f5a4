// The randomisation curriculum ([domain_randomization] scale): the share of every drawn deviation, the same
// random stream at any share, its clock in training and its end in evaluation, and exact resume with it on.
#include <gtest/gtest.h>

#include <cmath>

#include "envs/common/random.h"
#include "envs/tasks/task.h"
#include "tracking_fixture.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::ResumesExactly;
using ::mimicpool::testing::SlotBuffers;
using ::mimicpool::testing::TestShared;
using ::mimicpool::testing::TestTaskConfig;

// Every deviation of a DrSample from nominal, in one list (delay in substeps).
std::vector<double> Deviations(const DrSample& s) {
  std::vector<double> v = {s.friction - 1.0, s.base_mass, s.link_mass - 1.0};
  for (double x : s.base_com) v.push_back(x);
  for (double x : s.gravity) v.push_back(x);
  for (const auto* a : {&s.kp_scale, &s.kd_scale, &s.strength})
    for (double x : *a) v.push_back(x - 1.0);
  v.push_back(s.delay_substeps);
  return v;
}

TEST(DrCurriculum, ShareScalesEveryDeviationAndLeavesTheStreamAlone) {
  auto shared = TestShared();  // TWIST's full randomisation: every term on
  const Randomizer& r = *shared->randomizer;
  for (int seed = 0; seed < 20; ++seed) {
    std::mt19937_64 a(seed), b(seed), c(seed), d(seed);
    const std::vector<double> full = Deviations(r.Sample(a)), one = Deviations(r.Sample(b, 1.0)),
                              none = Deviations(r.Sample(c, 0.0)), half = Deviations(r.Sample(d, 0.5));
    EXPECT_EQ(full, one) << "share 1 is the full randomisation, bit for bit";
    for (double v : none) EXPECT_EQ(v, 0.0) << "share 0 is the nominal robot";
    for (size_t k = 0; k + 1 < full.size(); ++k) EXPECT_NEAR(half[k], 0.5 * full[k], 1e-12) << k;
    const double dt = shared->robot->config().timestep;
    EXPECT_NEAR(half.back() * dt, 0.5 * full.back() * dt, dt) << "the delay, rounded to substeps";
    EXPECT_NE(full[1], 0.0);
    const uint64_t next = a();
    EXPECT_EQ(next, c());
    EXPECT_EQ(next, d()) << "the same draws at any share";
  }
}

TEST(DrCurriculum, PushesScaleTheirKickAndForce) {
  auto shared = TestShared({"domain_randomization.push_interval.range=[0.02, 0.02]",
                            "domain_randomization.hand_push_interval.range=[0.02, 0.02]"});
  TrackingEnv env(shared, 4, 0);
  SlotBuffers b(shared->spec);
  env.Reset(b.slot);
  const Randomizer& r = *shared->randomizer;
  const double dt = shared->config.robot.control_dt();
  const int root_dof = 0;  // the free joint's linear velocity comes first
  mjData* d = const_cast<mjData*>(env.data());
  auto kick = [&](double share, double* force) {
    std::mt19937_64 rng(5);
    PushState p;
    r.InitPushes(rng, dt, &p);
    p.base_countdown = p.hand_countdown = 1;  // both due now
    const double v0 = d->qvel[root_dof], v1 = d->qvel[root_dof + 1];
    r.StepPushes(rng, dt, root_dof, d, &p, share);
    const double dv[2] = {d->qvel[root_dof] - v0, d->qvel[root_dof + 1] - v1};
    d->qvel[root_dof] = v0;
    d->qvel[root_dof + 1] = v1;
    *force = std::sqrt(p.hand_force[0] * p.hand_force[0] + p.hand_force[1] * p.hand_force[1] +
                       p.hand_force[2] * p.hand_force[2]);
    return std::hypot(dv[0], dv[1]);
  };
  double f_full, f_half, f_none;
  const double full = kick(1.0, &f_full), half = kick(0.5, &f_half), none = kick(0.0, &f_none);
  EXPECT_GT(full, 0.0);
  EXPECT_NEAR(half, 0.5 * full, 1e-12);
  EXPECT_EQ(none, 0.0);
  EXPECT_GT(f_full, 0.0);
  EXPECT_NEAR(f_half, 0.5 * f_full, 1e-9);
  EXPECT_EQ(f_none, 0.0);
}

// Training draws at the env's step count; evaluation takes the schedule's end.
TEST(DrCurriculum, TrainingFollowsTheClockAndEvaluationTakesTheEnd) {
  std::vector<double> first, later;
  {
    auto shared = TestShared({"domain_randomization.scale=[0.0, 1.0, 0, 20]"});
    TrackingEnv env(shared, 3, 0);
    SlotBuffers b(shared->spec);
    env.Reset(b.slot);
    first = Deviations(env.dr());
    std::vector<float> zero(29, 0.f);
    for (int s = 0; s < 25; ++s) env.Step(zero.data(), b.slot);
    env.Reset(b.slot);
    later = Deviations(env.dr());
  }
  for (double v : first) EXPECT_EQ(v, 0.0) << "share 0 at the env's first step";
  double size = 0;
  for (double v : later) size += std::abs(v);
  EXPECT_GT(size, 0.1) << "the full ranges after the schedule's 20 steps";

  for (const double end : {0.0, 1.0}) {
    auto shared = TestShared(
        {"task.mode=\"eval\"", "domain_randomization.scale=[1.0, " + std::to_string(end) + ", 1000000, 2000000]"});
    TrackingEnv env(shared, 3, 0);
    SlotBuffers b(shared->spec);
    env.Reset(b.slot);
    double dev = 0;
    for (double v : Deviations(env.dr())) dev += std::abs(v);
    if (end == 0.0) {
      EXPECT_EQ(dev, 0.0) << "evaluation draws at the schedule's end (0), not at its start (1)";
    } else {
      EXPECT_GT(dev, 0.1);
    }
  }
}

TEST(DrCurriculum, BadSchedulesAreNamed) {
  const std::pair<const char*, const char*> bad[] = {
      {"[0.0, 1.5, 0, 100]", "domain_randomization.scale: expected START and END in [0, 1]"},
      {"[0.0, 1.0, 100]", "domain_randomization.scale: expected [START, END, FROM_STEP, TO_STEP]"}};
  for (const auto& [value, message] : bad) {
    const std::string err = ErrorOf([&] { TestTaskConfig({std::string("domain_randomization.scale=") + value}); });
    EXPECT_NE(err.find(message), std::string::npos) << err;
  }
  EXPECT_FALSE(TestTaskConfig().dr.scheduled()) << "the full ranges unless a task asks for a curriculum";
  Config stand = Config::Load(ResolveDataPath("configs/tasks/stand_g1.toml"));
  stand.ApplyOverrides({"domain_randomization.scale=[0.0, 1.0, 0, 100]"});
  EXPECT_NE(ErrorOf([&] { MakeTask(stand); }).find("the stand task has no training clock"), std::string::npos);
}

// The clock is part of the saved state: a run resumed in the middle of the curriculum continues exactly
// (kicks every 0.2-0.3 s, so their scaled size shows in the state).
TEST(EnvPool, SaveAndLoadStateContinuesExactlyWithTheDrCurriculum) {
  EXPECT_TRUE(ResumesExactly(
      {"domain_randomization.scale=[0.0, 1.0, 10, 60]", "domain_randomization.push_interval.range=[0.2, 0.3]"}));
}

}  // namespace
}  // namespace mimicpool
