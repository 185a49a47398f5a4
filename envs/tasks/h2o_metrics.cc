#include "envs/tasks/h2o_metrics.h"

#include <algorithm>
#include <cmath>

namespace mimicpool {
namespace {

double Norm3(double x, double y, double z) { return std::sqrt(x * x + y * y + z * z); }

// 1000 x sum / count: a mean in mm (or mm per frame) from a sum in m; 0 without samples.
double MeanMm(double sum, double count) { return count > 0 ? 1000.0 * sum / count : 0.0; }

}  // namespace

const char* const EvalSums::kNames[kCount] = {"frames",     "global",     "local",      "vel_frames",
                                              "vel",        "acc_frames", "acc",        "failed",
                                              "fail_frame", "fail_error", "action_rate"};

void EvalSums::Write(float* out) const {
  const double v[kCount] = {frames, global, local,      vel_frames, vel,        acc_frames,
                            acc,    failed, fail_frame, fail_error, action_rate};
  for (int k = 0; k < kCount; ++k) out[k] = static_cast<float>(v[k]);
}

EvalSums EvalSums::Read(const float* e) {
  return EvalSums{e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8], e[9], e[10]};
}

void H2oMetrics::Start(const std::vector<double>& sim0, const std::vector<double>& ref0, size_t root) {
  sums_ = EvalSums();
  frame_ = 0;
  root_ = root;
  body_.assign(sim0.size() / 3, 0.0);
  prev_sim_[0] = prev_sim_[1] = sim0;
  prev_ref_[0] = prev_ref_[1] = ref0;
}

void H2oMetrics::AddFrame(const std::vector<double>& p, const std::vector<double>& q, const std::vector<double>& action,
                          const std::vector<double>& action_prev, double action_scale, bool failed) {
  const size_t nb = p.size() / 3, r = 3 * root_;
  ++frame_;
  double g = 0, l = 0;
  for (size_t b = 0; b < nb; ++b) {
    const double e = Norm3(p[3 * b] - q[3 * b], p[3 * b + 1] - q[3 * b + 1], p[3 * b + 2] - q[3 * b + 2]);
    g += e;
    body_[b] += e;
    // Root-relative positions.
    l += Norm3(p[3 * b] - p[r] - (q[3 * b] - q[r]), p[3 * b + 1] - p[r + 1] - (q[3 * b + 1] - q[r + 1]),
               p[3 * b + 2] - p[r + 2] - (q[3 * b + 2] - q[r + 2]));
  }
  sums_.frames += 1;
  sums_.global += g / nb;
  sums_.local += l / nb;
  const std::vector<double>&s1 = prev_sim_[0], &s2 = prev_sim_[1], &r1 = prev_ref_[0], &r2 = prev_ref_[1];
  double v = 0, a = 0;
  for (size_t k = 0; k < 3 * nb; k += 3) {
    v += Norm3(p[k] - s1[k] - (q[k] - r1[k]), p[k + 1] - s1[k + 1] - (q[k + 1] - r1[k + 1]),
               p[k + 2] - s1[k + 2] - (q[k + 2] - r1[k + 2]));
    if (frame_ >= 2) {
      double d[3];
      for (int i = 0; i < 3; ++i)
        d[i] = (s2[k + i] - 2 * s1[k + i] + p[k + i]) - (r2[k + i] - 2 * r1[k + i] + q[k + i]);
      a += Norm3(d[0], d[1], d[2]);
    }
  }
  sums_.vel_frames += 1;
  sums_.vel += v / nb;
  // The acceleration at frame t-1 needs frames t-2, t-1, t: it exists from frame 2 on.
  if (frame_ >= 2) {
    sums_.acc_frames += 1;
    sums_.acc += a / nb;
    // Joint-target change per control step (the first step's jump from the zero action is left out).
    double rate = 0;
    for (size_t j = 0; j < action.size(); ++j) rate += std::abs(action[j] - action_prev[j]);
    sums_.action_rate += action_scale * rate / std::max<size_t>(1, action.size());
  }
  if (failed && sums_.failed == 0) {
    sums_.failed = 1;
    sums_.fail_frame = frame_;
    sums_.fail_error = nb ? g / nb : 0.0;
  }
  prev_sim_[1].swap(prev_sim_[0]);
  prev_ref_[1].swap(prev_ref_[0]);
  prev_sim_[0] = p;
  prev_ref_[0] = q;
}

void H2oMetrics::MarkFailed(double frame) {
  if (sums_.failed != 0) return;
  sums_.failed = 1;
  sums_.fail_frame = frame;
}

ErrorMeans MeansOf(const EvalSums& s) {
  ErrorMeans m;
  m.e_g_mpjpe_mm = MeanMm(s.global, s.frames);
  m.e_mpjpe_mm = MeanMm(s.local, s.frames);
  m.e_vel_mm_per_frame = MeanMm(s.vel, s.vel_frames);
  m.e_acc_mm_per_frame2 = MeanMm(s.acc, s.acc_frames);
  m.action_rate_rad_per_step = s.acc_frames > 0 ? s.action_rate / s.acc_frames : 0.0;
  return m;
}

ClipMetrics SummarizeClip(const EvalSums& s, double dt) {
  ClipMetrics c;
  static_cast<ErrorMeans&>(c) = MeansOf(s);
  c.frames = s.frames + 1;
  c.success = s.failed == 0;
  c.fail_frame = s.fail_frame;
  c.fail_time_s = s.fail_frame >= 0 ? s.fail_frame * dt : -1.0;
  c.fail_error_m = s.fail_error;
  return c;
}

void MetricTotals::Add(const EvalSums& s) {
  ++clips_;
  successes_ += s.failed == 0;
  sum_.frames += s.frames;
  sum_.global += s.global;
  sum_.local += s.local;
  sum_.vel_frames += s.vel_frames;
  sum_.vel += s.vel;
  sum_.acc_frames += s.acc_frames;
  sum_.acc += s.acc;
  sum_.action_rate += s.action_rate;
}

SetMetrics MetricTotals::Summary() const {
  SetMetrics m;
  static_cast<ErrorMeans&>(m) = MeansOf(sum_);
  m.clips = clips_;
  m.success_rate = clips_ ? static_cast<double>(successes_) / clips_ : 0.0;
  m.frames = sum_.frames;
  return m;
}

}  // namespace mimicpool
