// Shapes of what a pool of environments produces, known before any env exists.
#pragma once

#include <string>
#include <vector>

namespace mimicpool {

// One observation group (e.g. "teacher", "student"): a flat float32 row per env.
struct ObsGroupSpec {
  std::string name;
  int dim = 0;
};

struct EnvSpec {
  std::vector<ObsGroupSpec> obs_groups;
  int action_dim = 0;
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
