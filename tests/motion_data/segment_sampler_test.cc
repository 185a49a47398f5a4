// Segment-adaptive start times (BeyondMimic's bins): uniform when off or without failures, drawn towards
// the bins where episodes fail, from one uniform number, and saved and restored exactly.
#include "motion_data/segment_sampler.h"

#include <gtest/gtest.h>

#include <random>

#include "envs/common/error.h"
#include "envs/common/random.h"

namespace mimicpool {
namespace {

SegmentOptions On(double bin_s = 1.0) {
  SegmentOptions o;
  o.bin_s = bin_s;
  return o;
}

TEST(SegmentSampler, OffOrWithoutFailuresStartsUniformlyInTime) {
  const SegmentSampler off({4.5, 0.0}, SegmentOptions{});
  const SegmentSampler on({4.5, 0.0}, On());
  EXPECT_EQ(on.num_bins(0), 5);  // the last bin is half a second
  EXPECT_EQ(on.num_bins(1), 1);
  for (double u : {0.0, 0.1, 0.37, 0.5, 0.9, 0.999999}) {
    EXPECT_EQ(off.SampleStart(0, u), u * 4.5);  // exactly the old draw
    EXPECT_NEAR(on.SampleStart(0, u), u * 4.5, 1e-12);
    EXPECT_EQ(on.SampleStart(1, u), 0.0);
  }
  EXPECT_NEAR(on.BinProbability(0, 4), 0.5 / 4.5, 1e-12);
}

TEST(SegmentSampler, AFractionOfStartsIsTheFirstFrameAndTheRestKeepTheirDistribution) {
  SegmentOptions o;
  o.first_frame = 0.25;
  const SegmentSampler s({8.0}, o);
  EXPECT_EQ(s.SampleStart(0, 0.0), 0.0);
  EXPECT_EQ(s.SampleStart(0, 0.2499), 0.0);
  EXPECT_NEAR(s.SampleStart(0, 0.25), 0.0, 1e-12);
  EXPECT_NEAR(s.SampleStart(0, 0.625), 4.0, 1e-12);  // the rest of u spans the clip uniformly
  EXPECT_NEAR(s.SampleStart(0, 0.999999), 8.0, 1e-4);
  o.bin_s = 1.0;  // with the bins on too
  SegmentSampler b({8.0}, o);
  for (int i = 0; i < 300; ++i) b.Report(0, 5.5);
  EXPECT_EQ(b.SampleStart(0, 0.1), 0.0);
  EXPECT_GE(b.SampleStart(0, 0.9), 4.0);  // the failure bins still draw most of the rest
  o.first_frame = 1.0;
  EXPECT_THROW(SegmentSampler({8.0}, o), Error);
}

TEST(SegmentSampler, FailuresDrawStartsIntoAndJustBeforeTheirBin) {
  SegmentSampler s({9.0}, On());
  for (int i = 0; i < 300; ++i) s.Report(0, 3.2);  // always falls in bin 3
  // Bin 3 holds the averaged failure rate, bin 2 the kernel's 0.8 share of it, every bin 0.1 / 9 uniform.
  const double f = 1 - std::pow(1 - 0.02, 300), k0 = 1 / 1.8, k1 = 0.8 / 1.8, u = 0.1 / 9;
  const double total = f + 9 * u;
  EXPECT_NEAR(s.BinProbability(0, 3), (k0 * f + u) / total, 1e-12);
  EXPECT_NEAR(s.BinProbability(0, 2), (k1 * f + u) / total, 1e-12);
  EXPECT_NEAR(s.BinProbability(0, 7), u / total, 1e-12);
  std::mt19937_64 rng(3);
  int near = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const double t = s.SampleStart(0, Uniform01(rng));
    ASSERT_GE(t, 0.0);
    ASSERT_LE(t, 9.0);
    near += t >= 2.0 && t < 4.0;
  }
  EXPECT_NEAR(near / static_cast<double>(n), s.BinProbability(0, 2) + s.BinProbability(0, 3), 0.01);
  EXPECT_GT(near, n * 8 / 10);
  // Episodes that no longer fail fade the bins back towards uniform.
  for (int i = 0; i < 1000; ++i) s.Report(0, -1);
  EXPECT_NEAR(s.BinProbability(0, 3), 1 / 9.0, 1e-6);
  // A failure after the last start (the clip's final second) counts in the last bin.
  s.Report(0, 9.7);
  EXPECT_GT(s.BinProbability(0, 8), s.BinProbability(0, 0));
}

TEST(SegmentSampler, StateRestoresTheSameDrawsAndRejectsAnotherLibrary) {
  SegmentSampler a({6.0, 2.5}, On(0.5));
  std::mt19937_64 rng(1);
  for (int i = 0; i < 200; ++i) a.Report(i % 2, Uniform01(rng) < 0.3 ? -1.0 : 6.0 * Uniform01(rng));
  SegmentSampler b({6.0, 2.5}, On(0.5));
  b.set_state(a.state());
  for (int i = 0; i < 100; ++i) {
    const double u = Uniform01(rng);
    EXPECT_EQ(a.SampleStart(0, u), b.SampleStart(0, u));
    EXPECT_EQ(a.SampleStart(1, u), b.SampleStart(1, u));
  }
  // A checkpoint of a run without bins restarts them at no failures.
  b.set_state({});
  EXPECT_NEAR(b.BinProbability(0, 3), 1 / 12.0, 1e-12);
  EXPECT_EQ(SegmentSampler({6.0}, SegmentOptions{}).num_bins(0), 0);
  SegmentSampler other({6.0}, On(0.5));
  try {
    other.set_state(a.state());
    ADD_FAILURE() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("the saved state has 17 bins, this library has 12"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace mimicpool
