// Every subcommand of the binary that no other test drives, run once through the binary: exit statuses and
// what they print. (train, distill, eval, export, clean, motion synth/import/retarget/merge have their own
// tests.)
#include <gtest/gtest.h>
#include <hdf5.h>

#include <filesystem>
#include <sstream>

#include "envs/common/files.h"
#include "motion_data/motion_dataset.h"
#include "test_util.h"
#include "trainer/deploy/policy_spec.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::RunCommand;

class Cli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = ::mimicpool::testing::FreshSuiteDir("cli");
    data_ = root_ + "/stand.h5";
    std::string out;
    ASSERT_EQ(RunCommand(Bin() + " motion synth --kinds stand --clips-per-kind 2 --no-infeasible --out " + data_, &out),
              0)
        << out;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static std::string Bin() { return std::string(MIMICPOOL_BINARY) + " -j2"; }
  static std::string Robot() { return " --robot " + ResolveDataPath("configs/robots/g1.toml"); }
  static std::string root_, data_;
};
std::string Cli::root_, Cli::data_;

TEST_F(Cli, RobotHoldPassesOnTheShippedModelAndFailsWithUnstableControl) {
  std::string out;
  EXPECT_EQ(RunCommand(Bin() + " robot hold" + Robot(), &out), 0) << out;
  EXPECT_NE(out.find("check 1 PASSED"), std::string::npos) << out;
  // Explicit PD at 5 ms rings (robot_checks_test has the same case on the library): exit status 1.
  EXPECT_EQ(RunCommand(Bin() + " robot hold" + Robot() +
                           " --set physics.timestep=0.005 --set physics.decimation=4 --set physics.pd_damping=explicit",
                       &out),
            1)
      << out;
  EXPECT_NE(out.find("check 1 FAILED"), std::string::npos) << out;
  EXPECT_NE(out.find("check 1 failed (see the table above)"), std::string::npos) << out;
}

// The second task trains through the same `train` command as tracking: its own metrics columns (from its info
// names), an exact resume, an export that says which task it is, and a clear refusal of `eval` (no clips).
TEST_F(Cli, StandTaskTrainsResumesAndExportsThroughTheSameCommands) {
  std::string out;
  const std::string cfg = ResolveDataPath("configs/tasks/stand_g1.toml");
  const std::string common = " --runs-root " + root_ + " ppo.num_envs=8 ppo.steps_per_env=8 run.deterministic=true";
  ASSERT_EQ(RunCommand(Bin() + " train --config " + cfg + " --run stand_full" + common + " run.iterations=4", &out), 0)
      << out;
  ASSERT_EQ(RunCommand(Bin() + " train --config " + cfg + " --run stand_half" + common + " run.iterations=2", &out), 0)
      << out;
  ASSERT_EQ(RunCommand(Bin() + " train --resume " + root_ + "/stand_half run.iterations=4", &out), 0) << out;
  const std::string full = ReadText(root_ + "/stand_full/metrics.csv"),
                    half = ReadText(root_ + "/stand_half/metrics.csv");
  const std::string header = full.substr(0, full.find('\n'));
  for (const char* column : {"mean_pose_error_rad", "rew/pose", "rew/upright", "rew/height", "rew/action_rate",
                             "term/fell", "term/physics", "term/time_out"})
    EXPECT_NE(header.find(column), std::string::npos) << column << " missing from " << header;
  EXPECT_EQ(header.find("key_body"), std::string::npos) << "no tracking column in the stand task's metrics";
  // Rows agree after the resume except for the timing columns (2-4: samples/s, collect and learn seconds).
  auto untimed = [](const std::string& csv) {
    std::vector<std::string> rows;
    std::istringstream in(csv);
    for (std::string line; std::getline(in, line);) {
      std::vector<std::string> cells;
      std::istringstream cs(line);
      for (std::string c; std::getline(cs, c, ',');) cells.push_back(c);
      cells.erase(cells.begin() + 2, cells.begin() + 5);
      std::string joined;
      for (const auto& c : cells) joined += c + ",";
      rows.push_back(joined);
    }
    return rows;
  };
  EXPECT_EQ(untimed(full), untimed(half));
  EXPECT_EQ(untimed(full).size(), 5u);
  ASSERT_EQ(RunCommand(Bin() + " export " + root_ + "/stand_full", &out), 0) << out;
  const std::string json = ReadText(root_ + "/stand_full/policy.json");
  EXPECT_NE(json.find("\"task\": \"stand\""), std::string::npos) << json.substr(0, 400);
  EXPECT_NE(json.find("\"observation_group\": \"policy\""), std::string::npos);
  // The torch-free reader of policy.json (trainer/deploy) accepts what export writes, checksum included.
  const PolicySpec spec = ReadPolicySpec(root_ + "/stand_full/policy.json");
  EXPECT_EQ(spec.task, "stand");
  EXPECT_EQ(spec.joint_names.size(), 29u);
  EXPECT_EQ(spec.module_checksum.size(), 16u);
  int covered = 0;
  for (const PolicyObsTerm& t : spec.obs_terms) covered += t.size;
  EXPECT_EQ(covered, spec.obs_dim);
  // A policy.pt that is not the one its policy.json describes is refused by name.
  const std::string pt = root_ + "/stand_full/policy.pt";
  std::string bytes = ReadText(pt);
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 1);
  WriteTextAtomically(root_ + "/stand_bad/policy.pt", bytes);
  fs::copy_file(root_ + "/stand_full/policy.json", root_ + "/stand_bad/policy.json");
  EXPECT_EQ(RunCommand(Bin() + " eval --policy " + root_ + "/stand_bad/policy.pt --motions " + data_, &out), 1);
  EXPECT_NE(out.find(root_ + "/stand_bad/policy.pt: damaged, or not the module"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Bin() + " eval --policy " + root_ + "/stand_full/policy.pt --motions " + data_, &out), 1) << out;
  EXPECT_NE(out.find("the stand task plays no reference clips"), std::string::npos) << out;
}

TEST_F(Cli, RobotInfoListsTheJoints) {
  std::string out;
  ASSERT_EQ(RunCommand(Bin() + " robot info" + Robot(), &out), 0) << out;
  EXPECT_NE(out.find("left_knee_joint"), std::string::npos) << out;
  EXPECT_NE(out.find("memory per mjData"), std::string::npos) << out;
}

TEST_F(Cli, EnvLayoutPrintsEveryGroupWithOffsets) {
  std::string out;
  ASSERT_EQ(RunCommand(Bin() + " env layout --task " + ResolveDataPath("configs/tasks/teacher_quickstart.toml") +
                           " --motions " + data_,
                       &out),
            0)
      << out;
  for (const char* s : {"teacher", "future_reference", "joint_pos", "proprio"})
    EXPECT_NE(out.find(s), std::string::npos) << s << "\n" << out;
}

// A few seconds of the soak (scripts/soak.sh runs it for hours): its summary, exit 0 when nothing went wrong.
TEST_F(Cli, EnvSoakCountsStepsResetsAndMemory) {
  std::string out;
  ASSERT_EQ(RunCommand(Bin() + " env soak --minutes 0.03 --envs 4 --motions " + data_, &out), 0) << out;
  EXPECT_NE(out.find("0 non-finite values in the buffers"), std::string::npos) << out;
  EXPECT_NE(out.find("soak: resident memory"), std::string::npos) << out;
}

// restamp accepts an in-place edit: a dataset whose bytes changed after writing reads again afterwards.
TEST_F(Cli, MotionRestampAcceptsAnEditedDataset) {
  const std::string path = root_ + "/edited.h5";
  fs::copy_file(data_, path, fs::copy_options::overwrite_existing);
  {  // what `h5py.File(path, "r+").attrs["note"] = 1` does
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(file, 0);
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t attr = H5Acreate2(file, "note", H5T_STD_I32LE, space, H5P_DEFAULT, H5P_DEFAULT);
    const int one = 1;
    ASSERT_GE(H5Awrite(attr, H5T_NATIVE_INT, &one), 0);
    H5Aclose(attr);
    H5Sclose(space);
    ASSERT_GE(H5Fclose(file), 0);
  }
  std::string out;
  EXPECT_EQ(RunCommand(Bin() + " motion info " + path, &out), 1) << out;
  EXPECT_NE(out.find(path + ": damaged"), std::string::npos) << out;
  EXPECT_NE(out.find("mimicpool motion restamp"), std::string::npos) << out;
  ASSERT_EQ(RunCommand(Bin() + " motion restamp " + path, &out), 0) << out;
  EXPECT_NE(out.find(path + ": checksum rewritten; it reads: 2 clips"), std::string::npos) << out;
}

TEST_F(Cli, MotionCheckExitsOneOnABrokenClipAndNamesIt) {
  std::string out;
  EXPECT_EQ(RunCommand(Bin() + " motion check" + Robot() + " " + data_, &out), 0) << out;
  MotionDataset ds = ReadDataset(data_);
  ASSERT_GE(ds.clips.size(), 2u);
  for (int k = 0; k < 4; ++k) ds.clips[1].root_quat[4 * 3 + k] = 0.0;  // frame 3: a zero quaternion
  const std::string broken = root_ + "/broken.h5";
  WriteDataset(broken, ds);
  EXPECT_EQ(RunCommand(Bin() + " motion check" + Robot() + " " + broken, &out), 1) << out;
  EXPECT_NE(out.find(ds.clips[1].name), std::string::npos) << out;
  EXPECT_NE(out.find("quaternion"), std::string::npos) << out;
}

// Each benchmark runs briefly and prints its table (its figures are timings: not asserted).
// bench env --policy: a trained policy drives the pool (the state distribution of its rollouts), and the
// census says which geom pairs touched. eval --set plays a policy on other physics and records it.
TEST_F(Cli, BenchEnvWithAPolicyAndEvalOnOtherPhysics) {
  std::string out;
  const std::string smoke = ResolveDataPath("tests/testdata/teacher_smoke.toml");
  ASSERT_EQ(RunCommand(Bin() + " train --config " + smoke + " --runs-root " + root_ +
                           " --run policy_for_bench run.iterations=2 ppo.num_envs=8 ppo.steps_per_env=4 "
                           "'motion.datasets=[\"" + data_ + "\"]'",
                       &out),
            0)
      << out;
  const std::string run = root_ + "/policy_for_bench";
  ASSERT_EQ(RunCommand(Bin() + " bench env --policy " + run + " --envs 4 --steps 10 --threads 1", &out), 0) << out;
  EXPECT_NE(out.find("the policy's actions"), std::string::npos) << out;
  EXPECT_NE(out.find("contacts over 40 sampled env-steps"), std::string::npos) << out;
  EXPECT_NE(out.find("| floor - "), std::string::npos) << "a standing robot's feet touch the floor\n" << out;
  EXPECT_NE(RunCommand(Bin() + " bench env --policy " + root_ + "/no_such_run --envs 4 --steps 10", &out), 0);
  EXPECT_NE(out.find(root_ + "/no_such_run: policy not found"), std::string::npos) << out;

  ASSERT_EQ(RunCommand(Bin() + " eval --policy " + run + " --motions " + data_ + " --out " + root_ +
                           "/eval_5ms --set physics.timestep=0.005 --set physics.decimation=4",
                       &out),
            0)
      << out;
  const std::string summary = ReadText(root_ + "/eval_5ms/eval.json");
  EXPECT_NE(summary.find("physics.timestep=0.005"), std::string::npos) << summary;
  EXPECT_NE(RunCommand(Bin() + " eval --policy " + run + " --motions " + data_ + " --out " + root_ +
                           "/eval_bad --set physics.solver=lcp",
                       &out),
            0);
  EXPECT_NE(out.find("physics.solver: expected one of"), std::string::npos) << out;
}

TEST_F(Cli, EveryBenchPrintsItsTable) {
  const std::string smoke = ResolveDataPath("tests/testdata/teacher_smoke.toml");
  const std::string small =
      " --set ppo.num_envs=8 --set ppo.steps_per_env=4 --set 'motion.datasets=[\"" + data_ + "\"]'";
  struct Case {
    std::string command, expect;
  };
  std::vector<Case> cases = {
      {" bench physics" + Robot() + " --threads 2 --seconds 0.1", "efficiency"},
      {" bench motion" + Robot() + " --envs 16 --rounds 5 " + data_, "queries"},
      {" bench env --task " + ResolveDataPath("configs/tasks/teacher_quickstart.toml") + " --motions " + data_ +
           " --envs 4 --steps 20 --threads 2",
       "env-steps/s"},
      {" bench train --config " + smoke + " --iterations 1" + small, "samples/s"},
      {" bench dist --config " + smoke + " --processes 2 --iterations 1" + small, "samples/s"},
  };
  const std::string ref = ReferenceDir();
  if (!ref.empty())
    cases.push_back({" bench retarget --skeleton " + ResolveDataPath("configs/retarget/bandai.toml") + " --repeat 1 " +
                         ref + "/motions/bandai2/dataset-2_raise-up-both-hands_normal_001.bvh",
                     "frames/s"});
  else
    std::printf("MIMICPOOL_REFERENCE is unset: bench retarget (it needs a BVH file) is not run\n");
  for (const Case& c : cases) {
    std::string out;
    EXPECT_EQ(RunCommand(Bin() + c.command, &out), 0) << c.command << "\n" << out;
    EXPECT_NE(out.find(c.expect), std::string::npos) << c.command << ": no '" << c.expect << "' in\n" << out;
    EXPECT_NE(out.find("|"), std::string::npos) << c.command << ": no table in\n" << out;
  }
}

}  // namespace
}  // namespace mimicpool
