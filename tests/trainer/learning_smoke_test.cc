// The training smoke test: a tiny teacher on standing and weight-shift clips for a couple of minutes, fixed
// seed. It asserts that learning happens: the episodes of the last iterations are longer and earn more
// tracking reward than those of the early ones.
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>
#include <sstream>

#include <gtest/gtest.h>

#include "envs/common/files.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::RunCommand;

// Column -> values of a metrics.csv.
std::map<std::string, std::vector<double>> ReadMetrics(const std::string& path) {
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

double WindowMean(const std::vector<double>& v, size_t from, size_t to) {
  double sum = 0;
  int n = 0;
  for (size_t i = from; i < std::min(to, v.size()); ++i)
    if (std::isfinite(v[i])) {
      sum += v[i];
      ++n;
    }
  return n ? sum / n : NAN;
}

TEST(LearningSmoke, EpisodesGetLongerAndTrackBetter) {
  const std::string root = (fs::temp_directory_path() / ("mimicpool_smoke_" + std::to_string(::getpid()))).string();
  fs::remove_all(root);
  fs::create_directories(root);
  const std::string bin = MIMICPOOL_BINARY, data = root + "/stand.h5";
  std::string out;
  ASSERT_EQ(RunCommand(bin + " motion synth --kinds stand --kinds weight_shift --no-infeasible --out " + data, &out), 0) << out;
  const int iterations = 500;
  ASSERT_EQ(RunCommand(bin + " -j2 train --config " + ResolveDataPath("tests/testdata/teacher_smoke.toml") + " --runs-root " +
                           root + " --run smoke 'motion.datasets=[\"" + data + "\"]' run.iterations=" +
                           std::to_string(iterations),
                       &out),
            0)
      << out;
  auto m = ReadMetrics(root + "/smoke/metrics.csv");
  ASSERT_EQ(m["iteration"].size(), static_cast<size_t>(iterations));
  // Early window: after the rolling episode window has filled (iterations 11-60); late: the last 100.
  const double len0 = WindowMean(m["mean_episode_length"], 10, 60), len1 = WindowMean(m["mean_episode_length"], 400, 500);
  const double ret0 = WindowMean(m["mean_episode_return"], 10, 60), ret1 = WindowMean(m["mean_episode_return"], 400, 500);
  const double kb0 = WindowMean(m["rew/key_body"], 10, 60), kb1 = WindowMean(m["rew/key_body"], 400, 500);
  std::printf("episode length %.1f -> %.1f, return %.3f -> %.3f, key-body reward %.3f -> %.3f\n", len0, len1, ret0, ret1,
              kb0, kb1);
  EXPECT_GT(len1, 1.04 * len0) << "episodes should get longer";
  EXPECT_GT(ret1, 1.10 * ret0) << "episodes should earn more reward";
  EXPECT_GT(kb1, 1.05 * kb0) << "key bodies should be tracked better";
  fs::remove_all(root);
}

}  // namespace
}  // namespace mimicpool
