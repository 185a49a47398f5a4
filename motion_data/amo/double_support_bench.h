// `mimicpool bench amo`: AMO's double-support solve on commands drawn from AMO's training ranges, with arm
// poses from the frames of a motion dataset: solve time per sample, share solved, share of solved poses that
// hold under PD in MuJoCo, residuals, and the torso range the solved samples reach.
#pragma once

#include <string>

namespace mimicpool {

int BenchDoubleSupport(const std::string& arm_motions, int samples, unsigned long seed);

}  // namespace mimicpool
