// AMO end to end through the binary, on tiny sizes: `amo dataset` on arm poses of a synthesised dataset,
// `amo fit`, a teacher of the amo task and the "w/o AMO" baseline trained for a few iterations, a DAgger
// student distilled from the teacher, the student exported, and `eval` of the command task (AMO's Table II
// figures, standing and walking), `play` of it; bad inputs named.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "envs/common/files.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::ReadFile;
using ::mimicpool::testing::RunCommand;

class AmoCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = ::mimicpool::testing::FreshSuiteDir("amo_cli");
    arms_ = root_ + "/arms.h5";
    std::string out;
    ASSERT_EQ(RunCommand(
                  Bin() + " motion synth --kinds wave arm_raise_both --clips-per-kind 1 --no-infeasible --out " + arms_,
                  &out),
              0)
        << out;
    ASSERT_EQ(
        RunCommand(Bin() + " amo dataset --out " + root_ + "/amo.h5 --samples 120 --hold 0.3 --arm-motions " + arms_,
                   &out),
        0)
        << out;
    ASSERT_EQ(RunCommand(Bin() + " amo fit --data " + root_ + "/amo.h5 --out " + root_ + "/module --epochs 3", &out), 0)
        << out;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static std::string Bin() { return std::string(MIMICPOOL_BINARY) + " -j2"; }
  static std::string Task() {
    return " 'task.module=\"" + root_ + "/module/module.h5\"' 'task.arm_motions=[\"" + arms_ +
           "\"]' ppo.num_envs=8 ppo.steps_per_env=8 run.checkpoint_every=1";
  }
  static std::string root_, arms_;
};
std::string AmoCli::root_, AmoCli::arms_;

TEST_F(AmoCli, TeacherStudentExportAndEval) {
  std::string out;
  const std::string cfg = ResolveDataPath("configs/tasks/amo_g1.toml");
  ASSERT_EQ(RunCommand(Bin() + " train --config " + cfg + " --runs-root " + root_ + " --run teacher" + Task() +
                           " run.iterations=2",
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("actor 'teacher' (125 obs)"), std::string::npos) << out;
  // play draws a command task too: no clip, the commands and errors in the overlay.
  ASSERT_EQ(RunCommand(Bin() + " play --policy " + root_ +
                           "/teacher --seconds 0.5 --width 160 --height 120 --frames 2 "
                           "--sheet " +
                           root_ + "/teacher.png",
                       &out),
            0)
      << out;
  EXPECT_TRUE(fs::exists(root_ + "/teacher.png"));
  EXPECT_NE(out.find("play amo commands"), std::string::npos) << out;
  ASSERT_EQ(RunCommand(Bin() + " distill --teacher " + root_ + "/teacher --method dagger --config " +
                           ResolveDataPath("configs/tasks/amo_student.toml") + " --runs-root " + root_ +
                           " --run student" + Task() + " run.iterations=1",
                       &out),
            0)
      << out;
  ASSERT_EQ(RunCommand(Bin() + " export " + root_ + "/student", &out), 0) << out;
  const nlohmann::json spec = nlohmann::json::parse(ReadFile(root_ + "/student/policy.json"));
  EXPECT_EQ(spec["observation"]["dim"], 2416) << spec.dump();
  ASSERT_EQ(
      RunCommand(Bin() + " eval --policy " + root_ + "/student/policy.pt --steps 30 --envs 4 --out " + root_ + "/eval",
                 &out),
      0)
      << out;
  EXPECT_NE(out.find("| e_yaw_rad | e_pitch_rad | e_roll_rad | e_height_m | e_vel_mps |"), std::string::npos) << out;
  const nlohmann::json e = nlohmann::json::parse(ReadFile(root_ + "/eval/eval.json"));
  for (const char* mode : {"standing", "walking"}) {
    EXPECT_GT(e[mode]["env_steps"].get<long>(), 0) << mode;
    EXPECT_GE(e[mode]["e_height_m"].get<double>(), 0.0);
  }
  EXPECT_EQ(e["standing"]["env_steps"].get<long>() + e["walking"]["env_steps"].get<long>(), 4 * 30);
}

TEST_F(AmoCli, TheBaselineWithoutTheModuleTrains) {
  std::string out;
  ASSERT_EQ(RunCommand(Bin() + " train --config " + ResolveDataPath("configs/tasks/amo_g1_no_module.toml") +
                           " --runs-root " + root_ + " --run without" + Task() + " 'task.module=\"\"' run.iterations=1",
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("actor 'teacher' (110 obs)"), std::string::npos) << out;
}

TEST_F(AmoCli, BadInputsAreNamed) {
  std::string out;
  EXPECT_NE(RunCommand(Bin() + " amo dataset --out " + root_ + "/x.h5 --height 0.9 0.5", &out), 0);
  EXPECT_NE(out.find("--height: MIN 0.900000 is above MAX 0.500000"), std::string::npos) << out;
  EXPECT_NE(RunCommand(Bin() + " amo fit --data " + arms_ + " --out " + root_ + "/m2", &out), 0);
  EXPECT_NE(out.find("mimicpool-amo-dataset"), std::string::npos) << out;
  EXPECT_NE(RunCommand(Bin() + " train --config " + ResolveDataPath("configs/tasks/amo_g1.toml") + " --runs-root " +
                           root_ + " --run nomodule 'task.module=\"" + root_ + "/none.h5\"' run.iterations=1",
                       &out),
            0);
  EXPECT_NE(out.find("none.h5"), std::string::npos) << out;
}

}  // namespace
}  // namespace mimicpool
