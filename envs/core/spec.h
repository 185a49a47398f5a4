// Shapes of what a pool of environments produces, known before any env exists.
#pragma once

#include <string>
#include <vector>

#include "envs/common/signed_permutation.h"

namespace mimicpool {

// One observation group (e.g. "teacher", "student"): a flat float32 row per env.
struct ObsGroupSpec {
  std::string name;
  int dim = 0;
  // The row of the left <-> right mirrored state, as a signed permutation of this row; empty when the task
  // has no mirror (symmetry augmentation and loss use it).
  SignedPermutation mirror;
};

struct EnvSpec {
  std::vector<ObsGroupSpec> obs_groups;
  int action_dim = 0;
  SignedPermutation action_mirror;  // the mirrored action; empty when the task has no mirror
  std::string no_mirror_reason;     // why it has none (for the error of whoever asks for one)
  // Per-env info row written on every step: named floats (episode sums on the step an episode ends,
  // counters, ...). The names are fixed by the task.
  std::vector<std::string> info_names;

  int GroupIndex(const std::string& name) const {
    for (size_t i = 0; i < obs_groups.size(); ++i)
      if (obs_groups[i].name == name) return static_cast<int>(i);
    return -1;
  }
  int InfoIndex(const std::string& name) const {
    for (size_t i = 0; i < info_names.size(); ++i)
      if (info_names[i] == name) return static_cast<int>(i);
    return -1;
  }
};

}  // namespace mimicpool
