// H2O's tracking metrics (success, E_g-mpjpe, E_mpjpe, E_vel, E_acc) and a smoothness figure: accumulated
// frame by frame over one evaluation episode, summarised per clip, and aggregated over a set of clips
// exactly as `mimicpool eval` and `clean` print them. Pure arithmetic on body positions: no MuJoCo.
#pragma once

#include <cstddef>
#include <vector>

namespace mimicpool {

// Sums over one evaluation episode (positions in m). Frame 0 (the reset, on the reference by construction)
// is not counted; frame t >= 1 is the state after the t-th control step.
struct EvalSums {
  double frames = 0;               // frames with a position error (1 .. end)
  double global = 0;               // sum over frames of the mean body-position error, world frame
  double local = 0;                // the same after subtracting the root position from both
  double vel_frames = 0, vel = 0;  // mean |(p_t - p_t-1) - (p*_t - p*_t-1)| per frame
  double acc_frames = 0, acc = 0;  // mean |(p_t-2 - 2 p_t-1 + p_t) - same*|, frames 2 .. end
  double failed = 0;               // 1 when the H2O criterion (or a blow-up) ended the clip
  double fail_frame = -1;          // frame of the failure
  double fail_error = 0;           // mean body error at the failure (m)
  double action_rate = 0;          // sum over frames 2.. (acc_frames of them) of mean_j |q*_t - q*_t-1| (rad)
  static constexpr int kCount = 11;
  static const char* const kNames[kCount];  // the info-slot names, in Write/Read order
  void Write(float* out) const;
  static EvalSums Read(const float* in);
};

// Accumulates EvalSums from per-frame body positions: `num_bodies` bodies of 3 values (x, y, z, world
// frame, m), the root body at index `root`.
class H2oMetrics {
 public:
  // A new episode, with the positions of frame 0 (the previous frames of the velocity and acceleration
  // differences start there).
  void Start(const std::vector<double>& sim0, const std::vector<double>& ref0, size_t root);
  // Frame t = frame() + 1: sim and reference body positions, the joint targets of this step and of the
  // previous one (action units; `action_scale` converts to rad), and whether the H2O criterion fails here.
  void AddFrame(const std::vector<double>& sim, const std::vector<double>& ref, const std::vector<double>& action,
                const std::vector<double>& action_prev, double action_scale, bool failed);
  // A blow-up ended the episode at `frame`: a failure there, if none was recorded before.
  void MarkFailed(double frame);
  int frame() const { return frame_; }
  const EvalSums& sums() const { return sums_; }
  const std::vector<double>& body_error_sums() const { return body_; }  // per body: sum of |p - p*| (m)

 private:
  EvalSums sums_;
  std::vector<double> body_, prev_sim_[2], prev_ref_[2];  // [0] = frame t-1, [1] = frame t-2
  size_t root_ = 0;
  int frame_ = 0;
};

// The per-frame means of a clip or a set of clips (a set's are frame-weighted over all its frames).
struct ErrorMeans {
  double e_g_mpjpe_mm = 0, e_mpjpe_mm = 0, e_vel_mm_per_frame = 0, e_acc_mm_per_frame2 = 0,
         action_rate_rad_per_step = 0;
};
ErrorMeans MeansOf(const EvalSums& s);  // zeros where there are no frames

// One clip's row of eval.csv.
struct ClipMetrics : ErrorMeans {
  double frames = 0;  // including frame 0
  bool success = false;
  double fail_frame = -1, fail_time_s = -1, fail_error_m = 0;
};
ClipMetrics SummarizeClip(const EvalSums& s, double control_dt_s);

// A set of clips ("All sequences" or "Successful sequences"): frame-weighted means over all their frames.
struct SetMetrics : ErrorMeans {
  int clips = 0;
  double success_rate = 0, frames = 0;
};

class MetricTotals {
 public:
  void Add(const EvalSums& s);
  SetMetrics Summary() const;
  int clips() const { return clips_; }

 private:
  int clips_ = 0, successes_ = 0;
  EvalSums sum_;  // field-wise sums over the clips (failed/fail_* unused)
};

}  // namespace mimicpool
