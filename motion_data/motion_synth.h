// `mimicpool motion synth`: the generated default dataset, so mimicpool works without anyone's mocap.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "envs/robot/robot.h"
#include "motion_data/motion_clip.h"

namespace mimicpool {

struct SynthOptions {
  uint64_t seed = 1;
  int clips_per_kind = 4;        // feasible clips of each kind (see motion_synth.cc for the kinds)
  double fps = 50.0;             // rate of the generated clips
  double test_fraction = 0.25;   // share of feasible clips marked split = "test" (held out)
  bool infeasible = true;        // add the labelled infeasible set
  int infeasible_per_kind = 2;
  std::vector<std::string> kinds;  // feasible kinds to generate (empty: all); each clip's random stream
                                   // depends only on (seed, kind, index), so a subset matches the full set
};

// The feasible kinds, in generation order.
std::vector<std::string> SynthKinds();

// Deterministic for a given seed and robot. Feasible clips: label "feasible"; infeasible ones: label
// "infeasible" and a tag naming the defect ("levitation", "too_fast", "lean", "flip", "teleport").
MotionDataset SynthesizeDataset(const Robot& robot, const SynthOptions& options);

}  // namespace mimicpool
