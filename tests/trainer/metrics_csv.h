// Readers of a run's metrics.csv shared by the trainer tests, and the learning smoke test's criteria.
#pragma once

#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "envs/common/files.h"

namespace mimicpool::testing {

// Column -> values.
inline std::map<std::string, std::vector<double>> ReadMetrics(const std::string& path) {
  std::istringstream in(ReadText(path));
  std::string line, cell;
  std::getline(in, line);
  std::vector<std::string> header;
  for (std::stringstream ss(line); std::getline(ss, cell, ',');) header.push_back(cell);
  std::map<std::string, std::vector<double>> cols;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    for (size_t c = 0; std::getline(ss, cell, ','); ++c) cols[header[c]].push_back(cell == "nan" ? NAN : std::stod(cell));
  }
  return cols;
}

// Mean of the finite values of v[from, to).
inline double WindowMean(const std::vector<double>& v, size_t from, size_t to) {
  double sum = 0;
  int n = 0;
  for (size_t i = from; i < std::min(to, v.size()); ++i)
    if (std::isfinite(v[i])) {
      sum += v[i];
      ++n;
    }
  return n ? sum / n : NAN;
}

// The rows without the wall-clock columns (samples/s and seconds differ between runs by nature).
inline std::vector<std::string> DeterministicRows(const std::string& path) {
  std::istringstream in(ReadText(path));
  std::string line;
  std::vector<std::string> rows;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell, kept;
    for (int col = 0; std::getline(ss, cell, ','); ++col)
      if (col < 2 || col > 4) kept += cell + ",";
    rows.push_back(kept);
  }
  return rows;
}

// The smoke test's evidence of learning over a 500-iteration run, iterations 11-60 (after the rolling
// episode window has filled) against 401-500:
//  - episodes get longer: mean episode length up by 4%;
//  - tracking gets better per step: reward per env step (`mean_reward`: every term, each step counted
//    once, so unlike the per-episode sums it does not grow with the episode length) up by 10%.
// The margins, measured against a no-learning control (the same runs with ppo.learning_rate=0
// ppo.adaptive_lr=false: weights frozen, only the observation normaliser moves), 2026-12-16:
//                                 length, learning   control | reward/step, learning   control
//  generated stand/weight-shift       1.132x          0.996x |             1.256x        0.993x
//  retargeted Bandai (4 clips)        2.637x          1.025x |             1.706x        0.975x
// Measured again on 2026-12-17, after the 5 ms physics had become the robot's default (the length margin had
// shrunk: 1.081x and 1.082x before the normaliser was merged once per iteration, 1.081x and 1.075x after),
// generated stand/weight-shift:
//  1 process                          1.081x          0.980x |             1.288x        0.999x
//  2 ranks x 16 envs                  1.075x          1.012x |             1.274x        0.993x
// Not asserted: the mean body-position error per step (`mean_body_error_m`) rises slightly in both learning
// runs (1.024x, 1.137x): the longer episodes reach the later, harder parts of the clips.
inline void ExpectSmokeRunLearned(const std::string& metrics_path, const std::string& label) {
  auto m = ReadMetrics(metrics_path);
  ASSERT_EQ(m["iteration"].size(), 500u);
  const double len0 = WindowMean(m["mean_episode_length"], 10, 60), len1 = WindowMean(m["mean_episode_length"], 400, 500);
  const double rps0 = WindowMean(m["mean_reward"], 10, 60), rps1 = WindowMean(m["mean_reward"], 400, 500);
  const double err0 = WindowMean(m["mean_body_error_m"], 10, 60), err1 = WindowMean(m["mean_body_error_m"], 400, 500);
  std::printf("%s: episode length %.1f -> %.1f (%.3fx), reward per step %.5f -> %.5f (%.3fx), body error per step %.4f -> "
              "%.4f m\n",
              label.c_str(), len0, len1, len1 / len0, rps0, rps1, rps1 / rps0, err0, err1);
  EXPECT_GT(len1, 1.04 * len0) << "episodes should get longer";
  EXPECT_GT(rps1, 1.10 * rps0) << "each step should earn more reward";
}

}  // namespace mimicpool::testing
