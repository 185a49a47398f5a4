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
#include "trainer/metrics_csv.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::ExpectSmokeRunLearned;
using ::mimicpool::testing::RunCommand;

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
  ExpectSmokeRunLearned(root + "/smoke/metrics.csv", "1 process");
  fs::remove_all(root);
}

}  // namespace
}  // namespace mimicpool
