// Platform-independent uniform draws from std::mt19937_64 (std's distributions are not specified bit for
// bit, so results would differ between standard libraries).
#pragma once

#include <random>

namespace mimicpool {

// [0, 1) with 53 random bits.
inline double Uniform01(std::mt19937_64& rng) { return (rng() >> 11) * (1.0 / 9007199254740992.0); }
inline double UniformRange(std::mt19937_64& rng, double lo, double hi) { return lo + (hi - lo) * Uniform01(rng); }
// Uniform in [-amplitude, amplitude).
inline double UniformNoise(std::mt19937_64& rng, double amplitude) { return amplitude * (2 * Uniform01(rng) - 1); }

}  // namespace mimicpool
