#include "motion_data/segment_sampler.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "envs/common/error.h"

namespace mimicpool {

SegmentSampler::SegmentSampler(const std::vector<double>& max_start_s, const SegmentOptions& options)
    : options_(options), max_start_s_(max_start_s) {
  if (!(options_.first_frame >= 0 && options_.first_frame < 1))
    throw Error("segment sampler: first_frame must be in [0, 1)");
  if (!options_.enabled()) return;
  if (!(options_.uniform > 0)) throw Error("segment sampler: uniform must be > 0 (every start stays possible)");
  if (!(options_.alpha > 0 && options_.alpha <= 1)) throw Error("segment sampler: alpha must be in (0, 1]");
  if (options_.kernel_bins < 0) throw Error("segment sampler: kernel_bins must be >= 0");
  if (!(options_.kernel_decay > 0)) throw Error("segment sampler: kernel_decay must be > 0");
  double sum = 0;
  for (int k = 0; k <= options_.kernel_bins; ++k) kernel_.push_back(std::pow(options_.kernel_decay, k));
  for (double w : kernel_) sum += w;
  for (double& w : kernel_) w /= sum;
  failures_.resize(max_start_s.size());
  cdf_.resize(max_start_s.size());
  for (size_t c = 0; c < max_start_s.size(); ++c) {
    const int bins = std::max(1, static_cast<int>(std::ceil(max_start_s[c] / options_.bin_s - 1e-9)));
    failures_[c].assign(bins, 0.0);
    RebuildCdf(static_cast<int>(c));
  }
}

void SegmentSampler::RebuildCdf(int clip) {
  const std::vector<double>& f = failures_[clip];
  const int bins = static_cast<int>(f.size());
  const double max_start = max_start_s_[clip];
  std::vector<double>& cdf = cdf_[clip];
  cdf.resize(bins);
  double total = 0;
  for (int b = 0; b < bins; ++b) {
    // Failures in bins b .. b + K pull starts into bin b; the uniform part is spread by time (the last bin
    // may be shorter).
    double w = 0;
    for (int k = 0; k < static_cast<int>(kernel_.size()) && b + k < bins; ++k) w += kernel_[k] * f[b + k];
    const double length = max_start > 0 ? std::min(options_.bin_s, max_start - b * options_.bin_s) / max_start : 1.0;
    total += w + options_.uniform * length;
    cdf[b] = total;
  }
}

double SegmentSampler::SampleStart(int clip, double u) const {
  if (options_.first_frame > 0) {
    if (u < options_.first_frame) return 0.0;
    u = (u - options_.first_frame) / (1 - options_.first_frame);
  }
  const double max_start = max_start_s_[clip];
  if (!options_.enabled() || max_start <= 0) return u * max_start;
  const std::vector<double>& cdf = cdf_[clip];
  const double x = u * cdf.back();
  const int b = std::min(static_cast<int>(std::upper_bound(cdf.begin(), cdf.end(), x) - cdf.begin()),
                         static_cast<int>(cdf.size()) - 1);
  // The rest of the draw places the start within the bin, so one uniform number decides both.
  const double lo = b ? cdf[b - 1] : 0.0, width = cdf[b] - lo;
  const double within = width > 0 ? std::clamp((x - lo) / width, 0.0, 1.0) : 0.0;
  const double t0 = b * options_.bin_s, t1 = std::min(max_start, t0 + options_.bin_s);
  return std::min(max_start, t0 + within * (t1 - t0));
}

void SegmentSampler::Report(int clip, double fail_time_s) {
  if (!options_.enabled()) return;
  std::vector<double>& f = failures_[clip];
  for (double& v : f) v *= 1 - options_.alpha;
  if (fail_time_s >= 0) {
    const int b = std::min(static_cast<int>(fail_time_s / options_.bin_s), static_cast<int>(f.size()) - 1);
    f[b] += options_.alpha;
  }
  RebuildCdf(clip);
}

double SegmentSampler::BinProbability(int clip, int bin) const {
  const std::vector<double>& cdf = cdf_[clip];
  return (cdf[bin] - (bin ? cdf[bin - 1] : 0.0)) / cdf.back();
}

std::vector<double> SegmentSampler::state() const {
  std::vector<double> s;
  for (const auto& f : failures_) s.insert(s.end(), f.begin(), f.end());
  return s;
}

void SegmentSampler::set_state(const std::vector<double>& state) {
  if (state.empty()) {
    for (size_t c = 0; c < failures_.size(); ++c) {
      std::fill(failures_[c].begin(), failures_[c].end(), 0.0);
      RebuildCdf(static_cast<int>(c));
    }
    return;
  }
  size_t n = 0;
  for (const auto& f : failures_) n += f.size();
  if (state.size() != n)
    throw Error("segment sampler: the saved state has " + std::to_string(state.size()) + " bins, this library has " +
                std::to_string(n) + " (a different dataset, or motion.segment_bin_s changed or turned off)");
  size_t i = 0;
  for (size_t c = 0; c < failures_.size(); ++c) {
    for (double& v : failures_[c]) v = state[i++];
    RebuildCdf(static_cast<int>(c));
  }
}

}  // namespace mimicpool
