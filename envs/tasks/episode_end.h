// The end of a task env's control step, the same for every task that ends episodes by a fall, a physics
// blow-up or a time limit: a blow-up (MuJoCo's error, a diverged state, a non-finite reward) zeroes the
// reward, is counted and resets the env; a fall terminates (no bootstrap); the time limit truncates. On the
// step an episode ends, the episode's figures go into the info row (task.h's names).
#pragma once

#include <cmath>
#include <vector>

#include "envs/core/env.h"

namespace mimicpool {

// Info slots of the episode figures.
struct EpisodeSlots {
  int done, time_out, length, episode_return, physics_reset;
  int first_reward_term;  // rew/<term>, one per term, in order
  int term_fell, term_physics;
};

// One episode's running figures.
struct EpisodeBook {
  int steps = 0;
  double episode_return = 0;
  std::vector<double> terms;  // per reward term: the episode's sum
};

// Writes the step's reward and flags (and, when the episode ended, its figures) into `slot`; returns true
// when the episode ended, so that the caller starts the next one. `reward` is the step's reward before the
// blow-up check; `*physics_resets` counts blow-ups.
inline bool FinishStep(bool physics_ok, bool fell, double reward, double dt, double max_episode_s,
                       const EpisodeSlots& s, EpisodeBook* book, long* physics_resets, const StepSlot& slot) {
  float* info = slot.info;
  const bool blew_up = !physics_ok || !std::isfinite(reward);
  if (blew_up) {
    reward = 0;
    ++*physics_resets;
    info[s.physics_reset] = 1;
  }
  fell = fell && !blew_up;
  book->episode_return += reward;
  const bool time_out = !blew_up && !fell && book->steps * dt >= max_episode_s - 1e-9;
  *slot.reward = static_cast<float>(reward);
  *slot.terminated = blew_up || fell;
  *slot.truncated = time_out;
  if (!(blew_up || fell || time_out)) return false;
  info[s.done] = 1;
  info[s.time_out] = time_out;
  info[s.length] = static_cast<float>(book->steps);
  info[s.episode_return] = static_cast<float>(book->episode_return);
  for (size_t k = 0; k < book->terms.size(); ++k) info[s.first_reward_term + k] = static_cast<float>(book->terms[k]);
  if (blew_up || fell) info[blew_up ? s.term_physics : s.term_fell] = 1;
  return true;
}

}  // namespace mimicpool
