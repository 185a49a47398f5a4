// The root assist: its wrench, its schedule, that evaluation never gets it, and exact resume with it on.
#include <gtest/gtest.h>

#include <cmath>

#include "envs/common/random.h"
#include "envs/core/env_pool.h"
#include "envs/tasks/tracking/root_assist.h"
#include "tracking_fixture.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::kQuiet;
using ::mimicpool::testing::MakeTrackingPool;
using ::mimicpool::testing::ResumesExactly;
using ::mimicpool::testing::SlotBuffers;
using ::mimicpool::testing::TestShared;
using ::mimicpool::testing::TestTaskConfig;

const double kIdentity[4] = {1, 0, 0, 0}, kZero[3] = {0, 0, 0};

TEST(RootAssist, PullsTheRootTowardTheReferenceAndScales) {
  RootAssistConfig c;
  c.kp = 1000;
  c.kd = 100;
  c.rot_kp = 200;
  c.rot_kd = 20;
  const double at[3] = {0.0, 0.0, 0.75};
  double w[6];
  RootAssistWrench(c, 1.0, {at, kIdentity, kZero, kZero}, {at, kIdentity, kZero, kZero}, w);
  for (double v : w) EXPECT_EQ(v, 0.0) << "no wrench on a robot where the reference is";

  // 0.1 m behind in x, 0.2 m/s slower in y; the reference turned 0.1 rad about z and spinning at 1 rad/s.
  const double behind[3] = {-0.1, 0.0, 0.75}, vel[3] = {0.0, -0.2, 0.0}, spin[3] = {0, 0, 1};
  const double turned[4] = {std::cos(0.05), 0, 0, std::sin(0.05)};
  RootAssistWrench(c, 1.0, {behind, kIdentity, vel, kZero}, {at, turned, kZero, spin}, w);
  EXPECT_NEAR(w[0], 100.0, 1e-9);  // kp x 0.1 m
  EXPECT_NEAR(w[1], 20.0, 1e-9);   // kd x 0.2 m/s
  EXPECT_NEAR(w[2], 0.0, 1e-9);
  EXPECT_NEAR(w[3], 0.0, 1e-9);
  EXPECT_NEAR(w[4], 0.0, 1e-9);
  EXPECT_NEAR(w[5], 200 * 0.1 + 20 * 1.0, 1e-9);  // about +z, toward the reference's heading

  // q and -q are one orientation: the same wrench, and a scale multiplies all of it.
  const double negated[4] = {-turned[0], 0, 0, -turned[3]};
  double w2[6];
  RootAssistWrench(c, 0.25, {behind, kIdentity, vel, kZero}, {at, negated, kZero, spin}, w2);
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(w2[k], 0.25 * w[k], 1e-9) << k;
}

TEST(RootAssist, BadSettingsAreNamed) {
  EXPECT_NE(ErrorOf([] { TestTaskConfig({"assist.kp=-1"}); }).find("assist.kp: expected a gain >= 0"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] {
              TestTaskConfig({"assist.scale=[1.5, 0.0, 0, 100]"});
            }).find("assist.scale: expected START and END in [0, 1]"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] {
              TestTaskConfig({"assist.scale=[1.0, 0.0, 100, 10]"});
            }).find("assist.scale: expected [START, END, FROM_STEP, TO_STEP]"),
            std::string::npos);
  EXPECT_FALSE(TestTaskConfig().assist.enabled()) << "off unless a task turns it on";
}

std::vector<std::string> Assisted(std::vector<std::string> o, const std::string& scale) {
  for (std::string s : {"assist.kp=2000", "assist.kd=300", "assist.rot_kp=300", "assist.rot_kd=10"}) o.push_back(s);
  o.push_back("assist.scale=" + scale);
  return o;
}

// The wrench is on the pelvis while the schedule is above 0, exactly 0 after it, and never in evaluation.
TEST(TrackingEnv, RootAssistFollowsItsScheduleAndSkipsEvaluation) {
  const std::vector<float> act(29, 0.3f);  // a constant offset on every joint: the robot leaves the reference
  for (const bool eval : {false, true}) {
    std::vector<std::string> o = Assisted(kQuiet, "[1.0, 0.0, 5, 10]");
    if (eval) o.push_back("task.mode=\"eval\"");
    auto shared = TestShared(o);
    TrackingEnv env(shared, 3, 0);
    SlotBuffers b(shared->spec);
    env.Reset(b.slot);
    const double* wrench = env.data()->xfrc_applied + 6 * shared->robot->root_body();
    double first = 0, last = 0;
    for (int s = 0; s < 12; ++s) {
      env.Step(act.data(), b.slot);
      double norm = 0;
      for (int k = 0; k < 6; ++k) norm += std::abs(wrench[k]);
      if (s == 3) first = norm;
      if (s == 11) last = norm;
    }
    if (eval) {
      EXPECT_EQ(first, 0.0) << "evaluation is never assisted";
    } else {
      EXPECT_GT(first, 1.0) << "full strength for the schedule's first 5 steps";
    }
    EXPECT_EQ(last, 0.0) << "the schedule ended at step 10";
  }
}

// Held toward the reference, random actions end fewer episodes.
TEST(TrackingEnv, RootAssistKeepsRandomActionsUp) {
  auto terminations = [](const std::vector<std::string>& o) {
    auto shared = TestShared(o);
    auto pool = MakeTrackingPool(shared, 16, 2, 7);
    pool->Reset();
    std::mt19937_64 rng(3);
    std::vector<float> act(16 * 29);
    int ended = 0;
    const BatchView v = pool->view();
    for (int s = 0; s < 150; ++s) {
      for (float& a : act) a = static_cast<float>(2 * Uniform01(rng) - 1);
      pool->Step(act.data());
      for (int i = 0; i < 16; ++i) ended += v.terminated[i];
    }
    return ended;
  };
  const int free = terminations(kQuiet), held = terminations(Assisted(kQuiet, "[1.0, 1.0, 0, 0]"));
  EXPECT_GT(free, 0) << "random actions fall";
  EXPECT_LT(held, free) << "assisted " << held << " against " << free;
}

// The assist's clock is part of the saved state: a run resumed in the middle of the fade continues exactly.
TEST(EnvPool, SaveAndLoadStateContinuesExactlyWithTheRootAssist) {
  EXPECT_TRUE(ResumesExactly(Assisted({}, "[1.0, 0.0, 10, 60]")));
}

}  // namespace
}  // namespace mimicpool
