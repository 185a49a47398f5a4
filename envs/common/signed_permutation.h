// A signed permutation of a vector: out[i] = sign[i] x in[index[i]]. Mirroring the robot left <-> right is
// one on every vector the policy sees or emits (joints swap sides and some change sign, y components flip).
#pragma once

#include <cstddef>
#include <vector>

namespace mimicpool {

struct SignedPermutation {
  std::vector<int> index;
  std::vector<float> sign;  // +1 or -1

  int size() const { return static_cast<int>(index.size()); }
  bool empty() const { return index.empty(); }
  void Append(int from, float s) {
    index.push_back(from);
    sign.push_back(s);
  }
  template <typename T>
  void Apply(const T* in, T* out) const {
    for (size_t i = 0; i < index.size(); ++i) out[i] = static_cast<T>(sign[i]) * in[index[i]];
  }
  // Applying it twice gives the identity (true of every mirror).
  bool IsInvolution() const {
    for (size_t i = 0; i < index.size(); ++i) {
      const int j = index[i];
      if (j < 0 || j >= size() || index[j] != static_cast<int>(i) || sign[i] * sign[j] != 1.0f) return false;
    }
    return true;
  }
};

}  // namespace mimicpool
