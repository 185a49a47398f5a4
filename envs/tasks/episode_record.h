// One episode record for every task: the info slots of an episode's figures, named from the task's term
// tables (task.h's conventions: done, time_out, episode_length, episode_return, physics_reset, rew/<term>,
// term/<failure> then term/physics), and the end of a control step: a blow-up (MuJoCo's error, a diverged
// state, a non-finite reward) zeroes the reward, is counted and terminates; otherwise the failure or time
// limit the task's termination table found stands. On the step an episode ends, its figures go into the
// info row; the task then writes its own extra figures and starts the next episode.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "envs/core/env.h"
#include "envs/tasks/terms.h"

namespace mimicpool {

// An info row's names, built by the task in the order of its row; Add returns a name's slot.
struct InfoNames {
  std::vector<std::string> names;
  int Add(const std::string& name) {
    names.push_back(name);
    return static_cast<int>(names.size()) - 1;
  }
};

// Where the record writes in the info row. The task adds the groups where its row has them.
struct EpisodeSlots {
  int done = -1, time_out = -1, length = -1, episode_return = -1, physics_reset = -1;
  int first_reward = -1, num_rewards = 0;       // rew/<term>, one per reward term, in table order
  int first_failure = -1, num_failures = 0;     // term/<failure>, in table order, then term/physics
  int physics_reason() const { return num_failures; }  // the reason of a blow-up

  // done, time_out, episode_length, episode_return.
  void AddEpisode(InfoNames* info) {
    done = info->Add("done");
    time_out = info->Add("time_out");
    length = info->Add("episode_length");
    episode_return = info->Add("episode_return");
  }
  void AddPhysicsReset(InfoNames* info) { physics_reset = info->Add("physics_reset"); }
  void AddRewards(const std::vector<std::string>& names, InfoNames* info) {
    first_reward = static_cast<int>(info->names.size());
    num_rewards = static_cast<int>(names.size());
    for (const std::string& n : names) info->Add("rew/" + n);
  }
  void AddFailures(const std::vector<std::string>& names, InfoNames* info) {
    first_failure = static_cast<int>(info->names.size());
    num_failures = static_cast<int>(names.size());
    for (const std::string& n : names) info->Add("term/" + n);
    info->Add("term/physics");
  }
};

// One env's running episode figures.
struct EpisodeRecord {
  int steps = 0;
  double episode_return = 0;
  std::vector<double> terms;  // per reward term: the episode's sum

  void Start(int num_rewards) {
    steps = 0;
    episode_return = 0;
    terms.assign(num_rewards, 0.0);
  }

  // Ends the control step: writes the reward and the flags, and, when the episode ended, its figures. `end`
  // is the task's termination check (ignored on a blow-up); `physics_ok` false or a non-finite `reward` is a
  // blow-up, counted in `*physics_resets`. Returns what ended the episode (nothing: it goes on).
  StepEnd EndStep(const EpisodeSlots& s, bool physics_ok, StepEnd end, double reward, long* physics_resets,
                  const StepSlot& slot) {
    float* info = slot.info;
    if (!physics_ok || !std::isfinite(reward)) {
      reward = 0;
      ++*physics_resets;
      info[s.physics_reset] = 1;
      end = {s.physics_reason(), false};
    }
    episode_return += reward;
    *slot.reward = static_cast<float>(reward);
    *slot.terminated = end.reason >= 0;
    *slot.truncated = end.time_out;
    if (end.reason < 0 && !end.time_out) return end;
    info[s.done] = 1;
    info[s.time_out] = end.time_out;
    info[s.length] = static_cast<float>(steps);
    info[s.episode_return] = static_cast<float>(episode_return);
    for (size_t k = 0; k < terms.size(); ++k) info[s.first_reward + k] = static_cast<float>(terms[k]);
    if (end.reason >= 0) info[s.first_failure + end.reason] = 1;
    return end;
  }
};

}  // namespace mimicpool
