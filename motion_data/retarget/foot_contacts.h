// The feet against the floor, read from the scaled human joint paths: stance phases, the stance foot's
// pinned ankle position with its blend weight, foot headings and the human's stance foot pitch. The
// retargeter (retargeter.h) turns them into IK targets.
#pragma once

#include <array>
#include <cstddef>
#include <vector>

#include "motion_data/retarget/skeleton_map.h"

namespace mimicpool {

// Joint positions of a clip, (n, J, 3) in metres, z up, frame-major.
struct JointPaths {
  const std::vector<double>* pos;
  int n;
  size_t stride;  // 3 J
  const double* at(int f, int j) const { return pos->data() + f * stride + 3 * j; }
};

struct Stance {
  std::vector<std::vector<char>> phases;  // per foot, per frame: 1 in stance
  double ankle_level = 0;                 // median ankle height in stance (lowest ankle without any stance)
};

// Per foot ([ankle, toe] joints): the foot is in stance where ankle and toe are both within
// map.stance_height_m of their own stance levels (10th-percentile heights) and the ankle is slower than
// map.stance_speed_mps; phases shorter than map.min_phase_frames are merged. `enabled` false: no stance.
Stance DetectStance(const JointPaths& paths, const std::vector<std::array<int, 2>>& feet, const SkeletonMap& map,
                    double fps, bool enabled);

struct FootPlan {
  std::vector<std::vector<double>> alpha;  // per foot, per frame: weight of the pin (1 in stance, blended out)
  std::vector<std::vector<double>> pin;    // per foot, (n, 2): the pinned ankle x, y (mean over the phase)
  std::vector<double> stance_pitch;        // per foot: median pitch of the ankle-toe line in stance (rad)
  std::vector<std::vector<double>> yaw;    // per foot, per frame: heading of the ankle-toe line (rad)
};

FootPlan PlanFeet(const JointPaths& paths, const std::vector<std::array<int, 2>>& feet,
                  const std::vector<std::vector<char>>& stance, const SkeletonMap& map);

// Path helpers the retargeter shares.
double Dist(const double* a, const double* b);
// Centred Gaussian smoothing of a per-frame series (n, dim): symmetric, so it adds no lag; the kernel is
// cut at 3 sigma and renormalised at the clip's ends.
void SmoothGaussian(std::vector<double>* x, int n, int dim, double sigma);

}  // namespace mimicpool
