// Episode statistics read from any task's info rows by name (the conventions of envs/tasks/task.h), and
// the metrics.csv they go to.
#pragma once

#include <fstream>
#include <string>
#include <vector>

#include "envs/core/spec.h"

namespace mimicpool {

// Where the info row holds what.
struct InfoSlots {
  int done = -1, time_out = -1, length = -1, ret = -1, physics = -1;
  std::vector<int> step, rew, term;                            // step/<x>, rew/<term>, term/<why>
  std::vector<std::string> step_names, rew_names, term_names;  // without the prefix
  // Throws when a name every task must write is missing.
  static InfoSlots Of(const EnvSpec& spec);
};

// One iteration's sums over the rollout (and, in a multi-process run, over the ranks).
struct EpisodeStats {
  int episodes = 0, time_outs = 0;
  double length = 0, ret = 0;          // sums over finished episodes
  std::vector<double> terms, reasons;  // per rew/, per term/ name
  double reward_sum = 0;
  long reward_count = 0;
  std::vector<double> step_sums;  // per step/ name, over steps without a physics reset
  long step_count = 0;
  long physics_resets = 0;
  double recent_length = 0, recent_return = 0;  // means over the last episodes (of every rank)

  explicit EpisodeStats(const InfoSlots& s);
  // One env's info row after a step; true when an episode ended on it.
  bool Add(const InfoSlots& s, const float* info);
  // Every sum as one vector (for an all-reduce) and back.
  std::vector<double> Pack() const;
  void Unpack(const std::vector<double>& v);
};

// metrics.csv: one row per iteration.
class MetricsLog {
 public:
  // `extra`: columns after the standard ones (e.g. symmetry_loss, only in runs that have it, so that the
  // metrics of older runs still resume).
  MetricsLog(std::string path, const InfoSlots& slots, const std::vector<std::string>& extra = {});
  // Writes the header; on resume keeps the rows up to `iteration` (later rows are recomputed identically).
  void Open(bool resume, int iteration);
  // The columns from mean_reward to the last term/ column, for `stats`.
  std::vector<std::string> StatsColumns(const EpisodeStats& stats) const;
  void Write(const std::vector<std::string>& row);

 private:
  std::string path_;
  std::vector<std::string> header_;
  std::ofstream out_;
};

// %.6g, "nan" for non-finite values.
std::string FormatMetric(double v);

}  // namespace mimicpool
