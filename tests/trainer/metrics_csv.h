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

// The smoke test's evidence of learning over a 500-iteration run: episodes of the last 100 iterations are
// longer and earn more reward and key-body reward than those of iterations 11-60 (after the rolling
// episode window has filled).
inline void ExpectSmokeRunLearned(const std::string& metrics_path, const std::string& label) {
  auto m = ReadMetrics(metrics_path);
  ASSERT_EQ(m["iteration"].size(), 500u);
  const double len0 = WindowMean(m["mean_episode_length"], 10, 60), len1 = WindowMean(m["mean_episode_length"], 400, 500);
  const double ret0 = WindowMean(m["mean_episode_return"], 10, 60), ret1 = WindowMean(m["mean_episode_return"], 400, 500);
  const double kb0 = WindowMean(m["rew/key_body"], 10, 60), kb1 = WindowMean(m["rew/key_body"], 400, 500);
  std::printf("%s: episode length %.1f -> %.1f, return %.3f -> %.3f, key-body reward %.3f -> %.3f\n", label.c_str(), len0,
              len1, ret0, ret1, kb0, kb1);
  EXPECT_GT(len1, 1.04 * len0) << "episodes should get longer";
  EXPECT_GT(ret1, 1.10 * ret0) << "episodes should earn more reward";
  EXPECT_GT(kb1, 1.05 * kb0) << "key bodies should be tracked better";
}

}  // namespace mimicpool::testing
