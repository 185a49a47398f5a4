// Where in a clip training episodes start: uniformly, or weighted towards the segments where episodes of that
// clip fail (BeyondMimic's adaptive bins). Each clip's start range [0, max_start] (s) is cut into bins of
// `bin_s`; an exponential average of "an episode of this clip ended by a failure in bin b" is kept per bin and
// spread to the bins before it (a kernel of `kernel_bins`, decaying by `kernel_decay`), so that episodes start
// a little before where the policy falls.
#pragma once

#include <vector>

namespace mimicpool {

struct SegmentOptions {
  double bin_s = 0;           // bin length (s); 0 = off: uniform start times
  double uniform = 0.1;       // weight of the uniform part, spread over the clip by time
  double alpha = 0.02;        // exponential average rate, per episode of the clip
  int kernel_bins = 1;        // bins before the failure bin that share its weight
  double kernel_decay = 0.8;  // weight of bin b - k: kernel_decay^k (normalised)
  // Fraction of episodes that start at the clip's first frame, as evaluation does (0 = none);
  // the rest are drawn as above. Independent of the bins.
  double first_frame = 0;
  bool enabled() const { return bin_s > 0; }
};

class SegmentSampler {
 public:
  SegmentSampler() = default;
  // `max_start_s[c]`: the latest start time of clip c (s, >= 0).
  SegmentSampler(const std::vector<double>& max_start_s, const SegmentOptions& options);

  // The start time (s) of an episode of `clip`, from one uniform draw u in [0, 1): with the sampler off
  // u x max_start exactly, so that turning it on changes no other random draw. u < first_frame starts at
  // 0; the rest of u is rescaled to [0, 1) for the draw above.
  double SampleStart(int clip, double u) const;
  // An episode of `clip` ended: by a failure at `fail_time_s` (s from the clip's start), or, with a negative
  // time, by a time-out or the end of the clip. Not thread-safe (the env pool reports in env order).
  void Report(int clip, double fail_time_s);

  bool enabled() const { return options_.enabled(); }
  int num_bins(int clip) const { return enabled() ? static_cast<int>(failures_[clip].size()) : 0; }
  // The probability that a start falls in bin b of the clip (0 <= b < num_bins(clip)).
  double BinProbability(int clip, int bin) const;
  // The averaged failure rates of every clip's bins, concatenated (what a checkpoint keeps). An empty state
  // (a run that had the sampler off) restarts the bins at no failures.
  std::vector<double> state() const;
  void set_state(const std::vector<double>& state);

 private:
  void RebuildCdf(int clip);
  SegmentOptions options_;
  std::vector<double> max_start_s_;
  std::vector<std::vector<double>> failures_, cdf_;
  std::vector<double> kernel_;
};

}  // namespace mimicpool
