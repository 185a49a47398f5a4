// Faults a long job must survive with nothing lost (docs/reliability.md): a disk that fills up mid-write
// (ENOSPC, injected by tests/fault/enospc_shim.c through LD_PRELOAD), damaged checkpoints, and checkpoints
// of another config. Each must end in a clear error naming the file, with the previous file intact and no
// temporary file left.
#include <gtest/gtest.h>

#include <filesystem>

#include "envs/common/files.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::ReadFile;
using ::mimicpool::testing::RunCommand;
using ::mimicpool::testing::WriteFile;

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// Files in `dir` (recursively) whose name holds ".tmp.": what an interrupted atomic write leaves.
int Temporaries(const std::string& dir) {
  int n = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (Contains(e.path().filename().string(), ".tmp.")) ++n;
  return n;
}

class Faults : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = ::mimicpool::testing::FreshSuiteDir("faults");
    std::string out;
    ASSERT_EQ(RunCommand(
                  Bin() + " motion synth --kinds stand --clips-per-kind 1 --no-infeasible --out " + root_ + "/stand.h5",
                  &out),
              0)
        << out;
    ASSERT_EQ(RunCommand(Bin() + " train --config " + ResolveDataPath("tests/testdata/teacher_smoke.toml") +
                             " --run base --runs-root " + root_ + Small() + Data() + " run.iterations=2",
                         &out),
              0)
        << out;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static std::string Bin() { return std::string(MIMICPOOL_BINARY) + " -j1"; }
  static std::string Small() {
    return " ppo.num_envs=4 ppo.steps_per_env=4 run.checkpoint_every=1 run.deterministic=true";
  }
  static std::string Data() { return " 'motion.datasets=[\"" + root_ + "/stand.h5\"]'"; }
  // The environment that makes writes to paths containing `match` fail with ENOSPC after `after` bytes.
  static std::string DiskFull(const std::string& match, long after = 0) {
    return "LD_PRELOAD=" MIMICPOOL_ENOSPC_SHIM " MIMICPOOL_ENOSPC_MATCH='" + match +
           "' MIMICPOOL_ENOSPC_AFTER=" + std::to_string(after) + " ";
  }
  // A copy of the trained run, to damage.
  static std::string CopyRun(const std::string& name) {
    const std::string dir = root_ + "/" + name;
    fs::remove_all(dir);
    fs::copy(root_ + "/base", dir, fs::copy_options::recursive);
    return dir;
  }
  static std::string root_;
};
std::string Faults::root_;

TEST_F(Faults, DiskFullWhileWritingADatasetKeepsThePreviousFile) {
  const std::string out_path = root_ + "/out.h5";
  fs::copy_file(root_ + "/stand.h5", out_path, fs::copy_options::overwrite_existing);
  const std::string before = ReadFile(out_path);
  const std::string csv = ResolveDataPath("tests/fuzz/corpus/g1_csv/three_frames.csv");
  for (long after : {0L, 4096L}) {  // full from the start, and full in the middle of the file
    std::string out;
    EXPECT_NE(
        RunCommand(DiskFull(".tmp.", after) + Bin() + " motion import " + csv + " --fps 30 --out " + out_path, &out), 0)
        << out;
    EXPECT_TRUE(Contains(out, out_path)) << out;
    EXPECT_TRUE(Contains(out, "disk full") || Contains(out, "No space left")) << out;
    EXPECT_EQ(ReadFile(out_path), before) << "the previous dataset changed (after " << after << " bytes)";
    EXPECT_EQ(Temporaries(root_), 0);
  }
  std::string out;  // with space, the same command succeeds
  EXPECT_EQ(RunCommand(Bin() + " motion import " + csv + " --fps 30 --out " + out_path, &out), 0) << out;
}

TEST_F(Faults, DiskFullWhileCheckpointingStopsClearlyAndKeepsTheLastCheckpoint) {
  const std::string run = CopyRun("full_disk");
  const std::string before = ReadFile(run + "/checkpoint.pt");
  std::string out;
  EXPECT_NE(
      RunCommand(DiskFull("checkpoint.pt.tmp", 20000) + Bin() + " train --resume " + run + " run.iterations=4", &out),
      0)
      << out;
  EXPECT_TRUE(Contains(out, run + "/checkpoint.pt")) << out;
  EXPECT_TRUE(Contains(out, "disk full") || Contains(out, "No space left")) << out;
  EXPECT_EQ(ReadFile(run + "/checkpoint.pt"), before);
  EXPECT_EQ(Temporaries(run), 0);
  // Space again: the run resumes from the checkpoint that was kept.
  EXPECT_EQ(RunCommand(Bin() + " train --resume " + run + " run.iterations=3", &out), 0) << out;
}

TEST_F(Faults, DiskFullWhileExportingKeepsThePreviousPolicy) {
  const std::string run = CopyRun("full_export");
  std::string out;
  ASSERT_EQ(RunCommand(Bin() + " export " + run, &out), 0) << out;
  const std::string before = ReadFile(run + "/policy.pt");
  EXPECT_NE(RunCommand(DiskFull("policy.pt.tmp", 1000) + Bin() + " export " + run, &out), 0) << out;
  EXPECT_TRUE(Contains(out, "policy.pt")) << out;
  EXPECT_EQ(ReadFile(run + "/policy.pt"), before);
  EXPECT_EQ(Temporaries(run), 0);
}

TEST_F(Faults, DamagedCheckpointIsACleanErrorNamingTheFile) {
  const std::string run = CopyRun("damaged");
  const std::string good = ReadFile(run + "/checkpoint.pt");
  struct Case {
    std::string bytes, expect;
  };
  std::string flipped = good;
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x04);  // inside tensor data
  const std::vector<Case> cases = {{good.substr(0, good.size() / 2), "truncated or damaged"},
                                   {"mimicpool-checkpoint fnv1a64 zz 1\nxx", "damaged: its header line is unreadable"},
                                   {flipped, "damaged: its checksum does not match"}};
  for (const Case& c : cases) {
    WriteFile(run + "/checkpoint.pt", c.bytes);
    for (const std::string& cmd : {" train --resume " + run, " export " + run}) {
      std::string out;
      EXPECT_EQ(RunCommand(Bin() + cmd, &out), 1) << cmd << "\n" << out;
      EXPECT_TRUE(Contains(out, run + "/checkpoint.pt: " + c.expect)) << cmd << "\n" << out;
    }
  }
}

TEST_F(Faults, CheckpointOfAnotherConfigNamesWhatDiffers) {
  const std::string run = CopyRun("other_config");
  std::string out;
  // Other network sizes than the checkpoint's: the error names the setting, both values.
  EXPECT_EQ(RunCommand(Bin() + " train --resume " + run + " network.actor_hidden=[32]", &out), 1) << out;
  EXPECT_TRUE(Contains(out, run + "/checkpoint.pt: cannot restore the checkpoint: its networks do not fit")) << out;
  EXPECT_TRUE(Contains(out, "network.actor_hidden = [ 64, 64 ] there, [ 32 ] here")) << out;
  // The checkpoint of a run of another task, put into this run's folder.
  const std::string stand = root_ + "/stand_run";
  ASSERT_EQ(
      RunCommand(Bin() + " train --config " + ResolveDataPath("configs/tasks/stand_g1.toml") +
                     " --run stand_run --runs-root " + root_ + Small() + " run.iterations=1 network.actor_hidden=[16]",
                 &out),
      0)
      << out;
  fs::copy_file(stand + "/checkpoint.pt", run + "/checkpoint.pt", fs::copy_options::overwrite_existing);
  EXPECT_EQ(RunCommand(Bin() + " export " + run, &out), 1) << out;
  EXPECT_TRUE(Contains(out, run + "/checkpoint.pt: its networks do not fit")) << out;
  EXPECT_TRUE(Contains(out, "written for another config: task.name = 'stand' there, 'tracking' here; ")) << out;
}

}  // namespace
}  // namespace mimicpool
