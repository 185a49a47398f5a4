// The training smoke test: a tiny teacher on standing and weight-shift clips for a couple of minutes, fixed
// seed. It asserts that learning happens: the episodes of the last iterations are longer and every step
// earns more reward than in the early ones (criteria and margins in trainer/metrics_csv.h).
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

TEST(LearningSmoke, EpisodesGetLongerAndEachStepEarnsMore) {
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

// The same smoke run on human motion capture retargeted by `motion retarget` (the four Bandai clips that
// stand in place: raising and waving hands): the retargeter's output trains like the generated clips.
TEST(LearningSmoke, RetargetedMocapTrainsToo) {
  REQUIRE_REFERENCE(bandai, "motions/bandai2");
  const std::string root = (fs::temp_directory_path() / ("mimicpool_smoke_bvh_" + std::to_string(::getpid()))).string();
  fs::remove_all(root);
  fs::create_directories(root);
  const std::string bin = MIMICPOOL_BINARY, data = root + "/bandai_stand.h5";
  std::string clips, out;
  for (const char* c : {"raise-up-both-hands_normal_001", "raise-up-left-hand_normal_001", "wave-both-hands_normal_001",
                        "wave-right-hand_active_001"})
    clips += " " + bandai + "/dataset-2_" + c + ".bvh";
  ASSERT_EQ(RunCommand(bin + " -j2 motion retarget --skeleton " + ResolveDataPath("configs/retarget/bandai.toml") + clips +
                           " --out " + data,
                       &out),
            0)
      << out;
  ASSERT_EQ(RunCommand(bin + " -j2 train --config " + ResolveDataPath("tests/testdata/teacher_smoke.toml") + " --runs-root " +
                           root + " --run smoke 'motion.datasets=[\"" + data + "\"]' run.iterations=500",
                       &out),
            0)
      << out;
  ExpectSmokeRunLearned(root + "/smoke/metrics.csv", "retargeted Bandai");
  fs::remove_all(root);
}

}  // namespace
}  // namespace mimicpool
