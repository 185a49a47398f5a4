#include "motion_data/amo/double_support_bench.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "envs/common/error.h"
#include "motion_data/amo/amo_dataset.h"
#include "motion_data/amo/amo_sampler.h"

namespace mimicpool {

int BenchDoubleSupport(const std::string& arm_motions, int samples, unsigned long seed) {
  if (samples < 1) throw Error("bench amo --samples: expected at least 1");
  // The same samples as `amo dataset --seed SEED`, solved once without and once with the hold check.
  const AmoSampler solve_only(kDefaultRobotConfig, {arm_motions}, AmoCommandRanges(), seed, 0.0);
  const AmoSampler with_hold(kDefaultRobotConfig, {arm_motions}, AmoCommandRanges(), seed, 1.0);
  const auto time = [&](const AmoSampler& s, std::vector<AmoSample>* out) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < samples; ++i) out->push_back(s.Solve(i));
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / samples;
  };
  std::vector<AmoSample> a, b;
  const double solve_s = time(solve_only, &a);
  const double hold_s = time(with_hold, &b);
  int solved = 0, held = 0;
  double worst_foot = 0, torso_sum = 0;
  for (const AmoSample& s : b) {
    solved += s.solved;
    held += s.held == 1;
    torso_sum += s.residuals[2];
    if (s.solved) worst_foot = std::max(worst_foot, s.residuals[0]);
  }
  std::printf("bench amo: %d commands from AMO's ranges, arms from %zu frames of %s, one thread\n", samples,
              solve_only.arm_frames(), arm_motions.c_str());
  std::printf("solve: %.2f ms per sample; solve + 1 s hold check: %.2f ms (hold/solve %.1fx)\n", 1e3 * solve_s,
              1e3 * hold_s, hold_s / solve_s);
  std::printf("solved %d (%.1f%%); of those held 1 s under PD: %d (%.1f%%)\n", solved, 100.0 * solved / samples, held,
              solved ? 100.0 * held / solved : 0.0);
  std::printf("mean torso error %.3f rad (all samples); worst foot error of solved samples %.4f m\n",
              torso_sum / samples, worst_foot);
  return 0;
}

}  // namespace mimicpool
