// The termination table of a task that ends an episode by a fall or its time limit (stand, amo): the pelvis
// below a height or the torso touching the floor (a failure, term/fell), and the episode's length (a
// time-out).
#pragma once

#include <vector>

#include "envs/tasks/terms.h"

namespace mimicpool {

struct FallInputs {
  double root_height;  // m, world z of the root (pelvis)
  bool torso_contact;
  double min_height;  // m
  int steps;          // control steps of the episode, this one included
  double dt, max_episode_s;
};

inline bool Fell(const FallInputs& in) { return in.root_height < in.min_height || in.torso_contact; }
inline bool EpisodeLimit(const FallInputs& in) { return in.steps * in.dt >= in.max_episode_s - 1e-9; }

inline const std::vector<TerminationTerm<FallInputs>>& FallTerminations() {
  static const std::vector<TerminationTerm<FallInputs>> table = {
      {"fell", Fell},
      {"episode_limit", EpisodeLimit, true},
  };
  return table;
}

}  // namespace mimicpool
