#include "motion_data/retarget/foot_contacts.h"

#include <algorithm>
#include <cmath>

namespace mimicpool {
namespace {

// Flips runs of `value` shorter than `min_len` (and not touching the ends) to !value.
void DropShortRuns(std::vector<char>* s, bool value, int min_len) {
  const int n = static_cast<int>(s->size());
  for (int a = 0; a < n;) {
    int b = a;
    while (b < n && (*s)[b] == (*s)[a]) ++b;
    const bool interior = a > 0 && b < n;
    if (static_cast<bool>((*s)[a]) == value && b - a < min_len && (interior || value))
      std::fill(s->begin() + a, s->begin() + b, !value);
    a = b;
  }
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

double Dist(const double* a, const double* b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

void SmoothGaussian(std::vector<double>* x, int n, int dim, double sigma) {
  if (sigma <= 0 || n < 3) return;
  const int r = static_cast<int>(std::ceil(3 * sigma));
  std::vector<double> w(r + 1);
  for (int k = 0; k <= r; ++k) w[k] = std::exp(-0.5 * k * k / (sigma * sigma));
  std::vector<double> out(x->size());
  for (int f = 0; f < n; ++f) {
    double norm = 0;
    for (int k = -r; k <= r; ++k) {
      const int g = f + k;
      if (g < 0 || g >= n) continue;
      norm += w[std::abs(k)];
    }
    for (int c = 0; c < dim; ++c) {
      double s = 0;
      for (int k = -r; k <= r; ++k) {
        const int g = f + k;
        if (g >= 0 && g < n) s += w[std::abs(k)] * (*x)[static_cast<size_t>(g) * dim + c];
      }
      out[static_cast<size_t>(f) * dim + c] = s / norm;
    }
  }
  *x = std::move(out);
}

Stance DetectStance(const JointPaths& paths, const std::vector<std::array<int, 2>>& foot_joint, const SkeletonMap& map,
                    double fps, bool enabled) {
  auto at = [&](int f, int j) { return paths.at(f, j); };
  const int n = paths.n;
  const size_t nfeet = foot_joint.size();
  Stance out;
  std::vector<std::vector<char>>& stance = out.phases;
  stance.assign(nfeet, std::vector<char>(n, 0));
  std::vector<double> stance_ankle_z;
  auto level_of = [&](int joint) {  // 10th percentile of the joint's height over the clip
    std::vector<double> z(n);
    for (int f = 0; f < n; ++f) z[f] = at(f, joint)[2];
    std::nth_element(z.begin(), z.begin() + n / 10, z.end());
    return z[n / 10];
  };
  for (size_t k = 0; k < nfeet; ++k) {
    const int ankle = foot_joint[k][0], toe = foot_joint[k][1];
    const double ankle_level = level_of(ankle), toe_level = level_of(toe);
    for (int f = 0; f < n; ++f) {
      const int a = std::max(0, f - 1), b = std::min(n - 1, f + 1);
      const double speed = Dist(at(b, ankle), at(a, ankle)) * fps / (b - a);
      const double lift = std::max(at(f, ankle)[2] - ankle_level, at(f, toe)[2] - toe_level);
      stance[k][f] = enabled && lift < map.stance_height_m && speed < map.stance_speed_mps;
    }
    DropShortRuns(&stance[k], false, map.min_phase_frames);  // short lifts inside a stance
    DropShortRuns(&stance[k], true, map.min_phase_frames);   // short touches
    for (int f = 0; f < n; ++f)
      if (stance[k][f]) stance_ankle_z.push_back(at(f, foot_joint[k][0])[2]);
  }
  double& ankle_level = out.ankle_level;
  if (!stance_ankle_z.empty()) {
    ankle_level = Median(stance_ankle_z);
  } else {
    ankle_level = 1e9;
    for (int f = 0; f < n; ++f)
      for (const auto& fj : foot_joint) ankle_level = std::min(ankle_level, at(f, fj[0])[2]);
  }
  return out;
}

FootPlan PlanFeet(const JointPaths& paths, const std::vector<std::array<int, 2>>& foot_joint,
                  const std::vector<std::vector<char>>& stance, const SkeletonMap& map) {
  auto at = [&](int f, int j) { return paths.at(f, j); };
  const int n = paths.n;
  const size_t nfeet = foot_joint.size();
  // The stance foot's pinned ankle position per phase (the mean over the phase), and how much of it
  // each frame takes (blended in and out over blend_frames).
  FootPlan plan;
  std::vector<std::vector<double>>& alpha = plan.alpha;
  std::vector<std::vector<double>>& pin = plan.pin;
  alpha.assign(nfeet, std::vector<double>(n, 0.0));
  pin.assign(nfeet, std::vector<double>(2 * n, 0.0));
  for (size_t k = 0; k < nfeet; ++k) {
    for (int a = 0; a < n;) {
      int b = a;
      while (b < n && stance[k][b] == stance[k][a]) ++b;
      if (stance[k][a]) {
        double x = 0, y = 0;
        for (int f = a; f < b; ++f) x += at(f, foot_joint[k][0])[0], y += at(f, foot_joint[k][0])[1];
        for (int f = std::max(0, a - map.blend_frames); f < std::min(n, b + map.blend_frames); ++f) {
          const int dist = f < a ? a - f : f >= b ? f - b + 1 : 0;
          const double w = 1.0 - static_cast<double>(dist) / (map.blend_frames + 1);
          if (w <= alpha[k][f]) continue;
          alpha[k][f] = w;
          pin[k][2 * f] = x / (b - a), pin[k][2 * f + 1] = y / (b - a);
        }
      }
      a = b;
    }
  }
  // Foot pitch of the human's stance (the ankle-toe line slopes down even on a flat foot): removed from
  // the foot frames so that a flat human foot makes a flat robot foot.
  std::vector<double>& stance_pitch = plan.stance_pitch;
  stance_pitch.assign(nfeet, 0.0);
  for (size_t k = 0; k < nfeet; ++k) {
    std::vector<double> pitch;
    for (int f = 0; f < n; ++f) {
      if (!stance[k][f]) continue;
      const double* an = at(f, foot_joint[k][0]);
      const double* to = at(f, foot_joint[k][1]);
      pitch.push_back(std::atan2(to[2] - an[2], std::hypot(to[0] - an[0], to[1] - an[1])));
    }
    stance_pitch[k] = Median(pitch);
  }

  // Heading of each foot per frame from its ankle-toe line: a windowed circular mean in which a steep
  // foot (heel lifted: its heading is ill-defined) counts little: weight cos(pitch)^3.
  std::vector<std::vector<double>>& foot_yaw = plan.yaw;
  foot_yaw.assign(nfeet, std::vector<double>(n));
  for (size_t k = 0; k < nfeet; ++k) {
    std::vector<double> dir(2 * n);
    for (int f = 0; f < n; ++f) {
      const double* an = at(f, foot_joint[k][0]);
      const double* to = at(f, foot_joint[k][1]);
      const double dx = to[0] - an[0], dy = to[1] - an[1], dz = to[2] - an[2];
      const double h2 = dx * dx + dy * dy, l2 = h2 + dz * dz;
      const double w = l2 > 0 ? h2 / l2 : 0;  // cos(pitch)^2, times the unit vector's cos(pitch) below
      const double norm = std::sqrt(l2) + 1e-12;
      dir[2 * f] = w * dx / norm, dir[2 * f + 1] = w * dy / norm;
    }
    SmoothGaussian(&dir, n, 2, 3 * std::max(1.0, map.smoothing_sigma_frames));
    for (int f = 0; f < n; ++f) foot_yaw[k][f] = std::atan2(dir[2 * f + 1], dir[2 * f]);
  }
  return plan;
}

}  // namespace mimicpool
