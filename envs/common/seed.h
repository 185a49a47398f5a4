// Derived random seeds: one stream per (seed, index) pair, e.g. per env or per training process.
#pragma once

#include <cstdint>

namespace mimicpool {

// SplitMix64's finaliser: decorrelates the streams derived from (seed, index).
inline uint64_t MixSeed(uint64_t seed, uint64_t index) {
  uint64_t z = seed + 0x9e3779b97f4a7c15ULL * (index + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

}  // namespace mimicpool
