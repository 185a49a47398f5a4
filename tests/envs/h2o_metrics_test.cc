// H2O's metrics on constructed trajectories with hand-computed values: the code behind every table of
// docs/results.md (eval.csv, eval.json, clean's report).
#include "envs/tasks/h2o_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

namespace mimicpool {
namespace {

// Three bodies, the root first; the reference stands still at these positions (m).
const std::vector<double> kRef = {0.0, 0.0, 0.8, 0.1, 0.2, 1.1, -0.1, 0.2, 0.1};
constexpr size_t kRoot = 0;
constexpr double kDt = 0.02;  // s per control step (50 Hz)

// Frames 1..n of a clip whose sim positions are `sim(t)` (frame 0 = sim(0)), against the still reference.
H2oMetrics Play(int n, const std::function<std::vector<double>(int)>& sim, int fail_at = -1,
                const std::vector<double>& action_step = {0, 0}, double action_scale = 1.0) {
  H2oMetrics m;
  m.Start(sim(0), kRef, kRoot);
  std::vector<double> action = {0, 0}, prev = {0, 0};
  for (int t = 1; t <= n; ++t) {
    prev = action;
    for (size_t j = 0; j < action.size(); ++j) action[j] += action_step[j];
    m.AddFrame(sim(t), kRef, action, prev, action_scale, fail_at >= 0 && t >= fail_at);
  }
  return m;
}

// The reference moved by `d` (m) for every body.
std::vector<double> Shifted(const double d[3]) {
  std::vector<double> p = kRef;
  for (size_t i = 0; i < p.size(); ++i) p[i] += d[i % 3];
  return p;
}

TEST(H2oMetrics, OnTheReferenceEveryErrorIsZeroAndTheClipSucceeds) {
  const H2oMetrics m = Play(10, [](int) { return kRef; });
  const ClipMetrics c = SummarizeClip(m.sums(), kDt);
  EXPECT_EQ(c.frames, 11);  // frame 0 and frames 1..10
  EXPECT_TRUE(c.success);
  EXPECT_EQ(c.fail_frame, -1);
  EXPECT_EQ(c.fail_time_s, -1);
  EXPECT_EQ(c.e_g_mpjpe_mm, 0);
  EXPECT_EQ(c.e_mpjpe_mm, 0);
  EXPECT_EQ(c.e_vel_mm_per_frame, 0);
  EXPECT_EQ(c.e_acc_mm_per_frame2, 0);
  EXPECT_EQ(c.action_rate_rad_per_step, 0);
  EXPECT_EQ(m.sums().vel_frames, 10);
  EXPECT_EQ(m.sums().acc_frames, 9) << "the acceleration exists from frame 2 on";
}

TEST(H2oMetrics, AConstantOffsetOfTheWholeBodyIsGlobalErrorOnly) {
  const double d[3] = {0.03, 0.04, 0.0};  // |d| = 50 mm
  const ClipMetrics c = SummarizeClip(Play(10, [&](int) { return Shifted(d); }).sums(), kDt);
  EXPECT_NEAR(c.e_g_mpjpe_mm, 50.0, 1e-9);
  EXPECT_NEAR(c.e_mpjpe_mm, 0.0, 1e-9) << "root-relative positions agree";
  EXPECT_NEAR(c.e_vel_mm_per_frame, 0.0, 1e-9);
  EXPECT_NEAR(c.e_acc_mm_per_frame2, 0.0, 1e-9);
}

TEST(H2oMetrics, ARootRelativeDeformationIsTheLocalError) {
  // The whole body 100 mm along x, and body 1 another 60 mm up: root-relative, only body 1 is off (60 mm).
  const double d[3] = {0.1, 0.0, 0.0};
  auto sim = [&](int) {
    std::vector<double> p = Shifted(d);
    p[3 * 1 + 2] += 0.06;
    return p;
  };
  const ClipMetrics c = SummarizeClip(Play(8, sim).sums(), kDt);
  EXPECT_NEAR(c.e_mpjpe_mm, 60.0 / 3, 1e-9);
  EXPECT_NEAR(c.e_g_mpjpe_mm, 1000 * (0.1 + std::hypot(0.1, 0.06) + 0.1) / 3, 1e-9);
  EXPECT_TRUE(c.success);
}

TEST(H2oMetrics, AConstantVelocityMismatchIsEVelInMmPerFrame) {
  // The sim drifts 2 mm per frame along y while the reference stands still.
  auto sim = [](int t) {
    const double d[3] = {0.0, 0.002 * t, 0.0};
    return Shifted(d);
  };
  const ClipMetrics c = SummarizeClip(Play(10, sim).sums(), kDt);
  EXPECT_NEAR(c.e_vel_mm_per_frame, 2.0, 1e-9);
  EXPECT_NEAR(c.e_acc_mm_per_frame2, 0.0, 1e-9);
  EXPECT_NEAR(c.e_g_mpjpe_mm, 2.0 * (1 + 10) / 2, 1e-9) << "mean of 2t mm over t = 1..10";
  EXPECT_NEAR(c.e_mpjpe_mm, 0.0, 1e-9);
}

TEST(H2oMetrics, AConstantAccelerationMismatchIsEAccInMmPerFrameSquared) {
  // z(t) = a t^2 / 2 with a = 1 mm/frame^2: every second difference is a, the first differences a (t - 1/2).
  auto sim = [](int t) {
    const double d[3] = {0.0, 0.0, 0.5 * 0.001 * t * t};
    return Shifted(d);
  };
  const H2oMetrics m = Play(10, sim);
  const ClipMetrics c = SummarizeClip(m.sums(), kDt);
  EXPECT_NEAR(c.e_acc_mm_per_frame2, 1.0, 1e-9);
  EXPECT_EQ(m.sums().acc_frames, 9);
  EXPECT_NEAR(c.e_vel_mm_per_frame, 10.0 / 2, 1e-9) << "mean of (t - 1/2) mm over t = 1..10";
}

TEST(H2oMetrics, AFailureIsRecordedAtItsFrameWithItsError) {
  // On the reference until frame 6, then 0.6 m away along x; the criterion fails from frame 6 on.
  auto sim = [](int t) {
    const double d[3] = {t >= 6 ? 0.6 : 0.0, 0.0, 0.0};
    return Shifted(d);
  };
  const H2oMetrics m = Play(9, sim, /*fail_at=*/6);
  const ClipMetrics c = SummarizeClip(m.sums(), kDt);
  EXPECT_FALSE(c.success);
  EXPECT_EQ(c.fail_frame, 6) << "the first failing frame, not a later one";
  EXPECT_NEAR(c.fail_time_s, 6 * kDt, 1e-12);
  EXPECT_NEAR(c.fail_error_m, 0.6, 1e-12);
  EXPECT_NEAR(c.e_g_mpjpe_mm, 1000 * 0.6 * 4 / 9, 1e-9) << "frames 6..9 of 1..9 are 0.6 m off";
  // A later blow-up does not move the recorded failure; on a clean episode it is the failure.
  H2oMetrics later = m;
  later.MarkFailed(9);
  EXPECT_EQ(later.sums().fail_frame, 6);
  H2oMetrics clean = Play(4, [](int) { return kRef; });
  clean.MarkFailed(5);
  EXPECT_EQ(clean.sums().failed, 1);
  EXPECT_EQ(clean.sums().fail_frame, 5);
}

TEST(H2oMetrics, ActionRateIsTheMeanJointTargetChangeInRadPerStepFromFrame2) {
  // Joint targets change by (+0.1, -0.3) action units per step, 0.25 rad per unit: 0.25 x 0.2 = 0.05 rad.
  const H2oMetrics m = Play(
      5, [](int) { return kRef; }, -1, {0.1, -0.3}, 0.25);
  EXPECT_NEAR(SummarizeClip(m.sums(), kDt).action_rate_rad_per_step, 0.05, 1e-12);
  EXPECT_NEAR(m.sums().action_rate, 4 * 0.05, 1e-12) << "frames 2..5";
}

TEST(H2oMetrics, PerBodyErrorSumsAddUpTheFrames) {
  const double d[3] = {0.0, 0.0, -0.01};
  const H2oMetrics m = Play(7, [&](int) { return Shifted(d); });
  ASSERT_EQ(m.body_error_sums().size(), 3u);
  for (double e : m.body_error_sums()) EXPECT_NEAR(e, 7 * 0.01, 1e-12);
}

TEST(H2oMetrics, SumsSurviveTheInfoSlotsInTheirNamedOrder) {
  const double d[3] = {0.02, 0.0, 0.0};
  const EvalSums s = Play(6, [&](int t) { return t >= 3 ? Shifted(d) : kRef; }, 3, {0.5, 0.0}).sums();
  float slots[EvalSums::kCount];
  s.Write(slots);
  EXPECT_STREQ(EvalSums::kNames[10], "action_rate");
  EXPECT_EQ(slots[8], 3.0f);  // fail_frame
  const EvalSums r = EvalSums::Read(slots);
  EXPECT_EQ(r.frames, s.frames);
  EXPECT_EQ(r.fail_frame, s.fail_frame);
  EXPECT_FLOAT_EQ(r.global, s.global);
  EXPECT_FLOAT_EQ(r.action_rate, s.action_rate);
}

TEST(H2oMetrics, TheSetIsFrameWeightedOverAllAndOverSuccessfulClips) {
  // Clip A: 10 frames 50 mm off (succeeds). Clip B: 5 frames on the reference, then fails at frame 5 after
  // a 200 mm jump (frames 5 only): its own E_g-mpjpe is 200 / 5 = 40 mm.
  const double a_off[3] = {0.05, 0.0, 0.0}, b_off[3] = {0.0, 0.2, 0.0};
  const EvalSums a = Play(10, [&](int) { return Shifted(a_off); }).sums();
  const EvalSums b = Play(
                         5, [&](int t) { return t == 5 ? Shifted(b_off) : kRef; }, 5)
                         .sums();
  EXPECT_NEAR(SummarizeClip(b, kDt).e_g_mpjpe_mm, 40.0, 1e-9);
  MetricTotals all, ok;
  for (const EvalSums* s : {&a, &b}) {
    all.Add(*s);
    if (s->failed == 0) ok.Add(*s);
  }
  const SetMetrics sa = all.Summary(), so = ok.Summary();
  EXPECT_EQ(sa.clips, 2);
  EXPECT_DOUBLE_EQ(sa.success_rate, 0.5);
  EXPECT_EQ(sa.frames, 15);
  // Frame-weighted, not the mean of the two clips' means (which would be 45 mm).
  EXPECT_NEAR(sa.e_g_mpjpe_mm, (10 * 50.0 + 200.0) / 15, 1e-9);
  EXPECT_EQ(so.clips, 1);
  EXPECT_DOUBLE_EQ(so.success_rate, 1.0);
  EXPECT_NEAR(so.e_g_mpjpe_mm, 50.0, 1e-9);
  // E_vel: B's jump is 200 mm in one of its 5 frames, A has none.
  EXPECT_NEAR(sa.e_vel_mm_per_frame, 200.0 / 15, 1e-9);
  // No clip at all: zeros, not NaN.
  const SetMetrics none = MetricTotals().Summary();
  EXPECT_EQ(none.clips, 0);
  EXPECT_EQ(none.success_rate, 0);
  EXPECT_EQ(none.e_g_mpjpe_mm, 0);
}

}  // namespace
}  // namespace mimicpool
