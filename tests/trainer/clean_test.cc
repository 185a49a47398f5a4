// `mimicpool clean` (H2O's sim-to-data filter) and `mimicpool motion merge`, driven through the binary
// with a known imitator: the zero-action policy, which holds the default pose (a standing clip is tracked,
// a clip whose root rises is not, from the frame where the rise passes the threshold).
#include <gtest/gtest.h>
#include <torch/script.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "envs/common/checksum.h"
#include "envs/common/config.h"
#include "envs/common/files.h"
#include "envs/mujoco/mj_util.h"
#include "envs/robot/robot.h"
#include "envs/robot/robot_checks.h"
#include "envs/tasks/tracking/tracking_env.h"
#include "motion_data/clean_report.h"
#include "motion_data/motion_dataset.h"
#include "test_util.h"
#include "trainer/torch/clip_player.h"
#include "trainer/torch/export.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::RunCommand;

constexpr double kRiseMps = 0.5;  // root rise speed of the lifted clip (m/s)

class Clean : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = ::mimicpool::testing::FreshSuiteDir("clean");
    std::string out;
    const std::string synth = root_ + "/synth.h5";
    ASSERT_EQ(
        RunCommand(Bin() +
                       " motion synth --kinds stand arm_raise_one --clips-per-kind 2 --infeasible-per-kind 1 --out " +
                       synth,
                   &out),
        0)
        << out;
    // The input: the generated clips, a clip the zero policy tracks (its own rollout, recorded: joint PD
    // at the default pose stands for about 1.5 s before it tips over) and that clip with its root rising.
    MotionDataset ds = ReadDataset(synth);
    MotionClip tracked = RecordZeroPolicyRollout(ds, 70);
    MotionClip lifted = tracked;
    lifted.name = "lifted";
    lifted.label = kLabelInfeasible;
    for (int f = 0; f < lifted.num_frames(); ++f) lifted.root_pos[3 * f + 2] += kRiseMps * f / lifted.fps;
    ds.clips.push_back(tracked);
    ds.clips.push_back(lifted);
    in_ = root_ + "/in.h5";
    WriteDataset(in_, ds);
    // The zero-action imitator, with the JSON an exported policy carries.
    torch::jit::Module zero("ZeroPolicy");
    zero.define("def forward(self, obs):\n    return torch.zeros([obs.size(0), 29], dtype=obs.dtype)\n");
    policy_ = root_ + "/zero.pt";
    zero.save(policy_);
    // Its policy.json as export writes it (the quick-start teacher's task and layout, the module's checksum).
    const Config cfg = ZeroPolicyConfig();
    TaskOptions no_data;
    no_data.load_motions = false;
    const std::shared_ptr<Task> task = MakeTask(cfg, no_data);
    const std::string bytes = ReadText(policy_);
    WriteTextAtomically(root_ + "/zero.json",
                        PolicyJson(ExportedPolicySpec(*task, "teacher", 0, std::vector<double>(29, 0.3), cfg.Dump(),
                                                      ChecksumHex(bytes.data(), bytes.size()))));
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  // The quick-start teacher's task with actions on the default pose: a zero action then holds one pose
  // whatever the clip, so the zero-action policy tracks its own recorded rollout exactly.
  static Config ZeroPolicyConfig() {
    Config cfg = Config::Load(ResolveDataPath("configs/tasks/teacher_quickstart.toml"));
    cfg.ApplyOverride("task.action_base=\"default\"");
    return cfg;
  }
  // `frames` frames of what the zero-action policy does from the default pose on the floor, at 50 Hz.
  static MotionClip RecordZeroPolicyRollout(const MotionDataset& like, int frames) {
    auto robot = Robot::Load(LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig()));
    DataPtr data = MakeData(robot->model());
    PlaceOnFloor(*robot, data.get());
    MotionClip still;
    still.name = "tracked";
    still.source = "test:zero_policy_rollout";
    still.fps = 50;
    still.label = kLabelFeasible;
    for (int f = 0; f < 4 * frames; ++f) {  // longer than the recording: its end is no time-out
      still.root_pos.insert(still.root_pos.end(), {data->qpos[0], data->qpos[1], data->qpos[2]});
      still.root_quat.insert(still.root_quat.end(), {1.0, 0.0, 0.0, 0.0});
      still.joint_pos.insert(still.joint_pos.end(), robot->config().default_pose.begin(),
                             robot->config().default_pose.end());
    }
    MotionDataset one = like;
    one.clips = {still};
    const std::string path = root_ + "/still.h5";
    WriteDataset(path, one);
    const std::string cfg = ZeroPolicyConfig().Dump();
    const std::shared_ptr<Task> task =
        EvalTask(cfg, "teacher_quickstart", std::vector<std::string>{path}, std::vector<std::string>{}, /*dr=*/false);
    TaskPool tp = MakeTaskPool(task, 1, 1, 1);
    EnvPool* pool = tp.pool.get();
    auto& env = static_cast<TrackingEnv&>(*tp.envs[0]);
    const int done = task->spec().InfoIndex("done");
    env.QueueClip(0, 0.0);
    pool->Reset();
    MotionClip rec = still;
    rec.root_pos.clear();
    rec.root_quat.clear();
    rec.joint_pos.clear();
    std::vector<float> zero(task->spec().action_dim, 0.0f);
    for (int f = 0; f < frames; ++f) {
      const TrackedState& s = env.state();
      rec.root_pos.insert(rec.root_pos.end(), s.root_pos, s.root_pos + 3);
      rec.root_quat.insert(rec.root_quat.end(), s.root_quat, s.root_quat + 4);
      rec.joint_pos.insert(rec.joint_pos.end(), s.q.begin(), s.q.end());
      pool->Step(zero.data());
      EXPECT_EQ(pool->view().info[done], 0) << "the zero policy fell before frame " << f;
    }
    return rec;
  }
  static std::string Bin() { return MIMICPOOL_BINARY; }
  // Runs clean with the zero policy; returns the exit status.
  static int RunClean(const std::string& name, const std::string& extra, std::string* out) {
    return RunCommand(Bin() + " -j2 clean --motions " + in_ + " --policy " + policy_ + " --out " + root_ + "/" + name +
                          ".h5 --report " + root_ + "/" + name + "_report" + extra,
                      out);
  }
  static std::vector<std::string> ClipNames(const std::string& path) {
    std::vector<std::string> names;
    for (const MotionClip& c : ReadDataset(path).clips) names.push_back(c.name);
    return names;
  }
  static std::string root_, in_, policy_;
};
std::string Clean::root_, Clean::in_, Clean::policy_;

TEST_F(Clean, TrackedClipPassesAndTheRisingOneFailsAtTheRightFrame) {
  const std::string before = ReadText(in_);
  std::string out;
  ASSERT_EQ(RunClean("one", "", &out), 0) << out;
  EXPECT_EQ(ReadText(in_), before) << "the input is never modified";
  EXPECT_NE(out.find("clips/s"), std::string::npos) << out;
  const auto rows = ReadCleanRows(root_ + "/one_report/report.csv");
  ASSERT_EQ(rows.size(), ReadDataset(in_).clips.size());
  const CleanRow* stand = nullptr;
  const CleanRow* lifted = nullptr;
  for (const CleanRow& r : rows) {
    if (r.clip == "tracked") stand = &r;
    if (r.clip == "lifted") lifted = &r;
  }
  ASSERT_TRUE(stand && lifted);
  EXPECT_TRUE(stand->kept);
  EXPECT_EQ(stand->fail_frame, -1);
  EXPECT_LT(stand->e_g_mpjpe_mm, 20);
  EXPECT_FALSE(lifted->kept);
  // The robot does what it did when recorded, so the mean body error is the rise (plus < 0.02 m): the
  // threshold (0.5 m) is passed at 0.5 m / rise speed, frame 50 (or 51 when the rise is just 0.5 m).
  const double fps = 50;
  EXPECT_GE(lifted->fail_frame, 49) << lifted->fail_frame;
  EXPECT_LE(lifted->fail_frame, 51) << lifted->fail_frame;
  EXPECT_NEAR(lifted->fail_time_s, lifted->fail_frame / fps, 1e-6);
  EXPECT_GT(lifted->fail_error_m, 0.5);
  EXPECT_LT(lifted->fail_error_m, 0.52);
  // The output holds exactly the kept clips, in the input's order.
  std::vector<std::string> kept;
  for (const CleanRow& r : rows)
    if (r.kept) kept.push_back(r.clip);
  EXPECT_EQ(ClipNames(root_ + "/one.h5"), kept);
  const auto summary = nlohmann::json::parse(ReadText(root_ + "/one_report/summary.json"));
  EXPECT_EQ(summary["kept_clips"].get<int>() + summary["dropped_clips"].get<int>(), static_cast<int>(rows.size()));
  EXPECT_TRUE(summary["verdicts_by_label"].contains("infeasible"));
}

TEST_F(Clean, ShardsPartitionTheClipsAndMergeEqualsOneRun) {
  std::string out;
  ASSERT_EQ(RunClean("whole", "", &out), 0) << out;
  std::string shard_outs, shard_reports;
  std::vector<int> seen(ReadDataset(in_).clips.size(), 0);
  for (int i = 1; i <= 3; ++i) {
    const std::string name = "shard" + std::to_string(i);
    ASSERT_EQ(RunClean(name, " --shard " + std::to_string(i) + "/3", &out), 0) << out;
    for (const CleanRow& r : ReadCleanRows(root_ + "/" + name + "_report/report.csv")) {
      ASSERT_LT(r.index, static_cast<int>(seen.size()));
      EXPECT_EQ(r.index % 3, i - 1);
      ++seen[r.index];
    }
    shard_outs += " " + root_ + "/" + name + ".h5";
    shard_reports += " " + root_ + "/" + name + "_report";
  }
  for (size_t c = 0; c < seen.size(); ++c) EXPECT_EQ(seen[c], 1) << "clip " << c << " in exactly one shard";
  ASSERT_EQ(RunCommand(Bin() + " motion merge" + shard_outs + " --out " + root_ + "/merged.h5 --reports" +
                           shard_reports + " --report-out " + root_ + "/merged_report",
                       &out),
            0)
      << out;
  EXPECT_EQ(ReadText(root_ + "/merged_report/report.csv"), ReadText(root_ + "/whole_report/report.csv"));
  const MotionDataset a = ReadDataset(root_ + "/whole.h5"), b = ReadDataset(root_ + "/merged.h5");
  ASSERT_EQ(a.clips.size(), b.clips.size());
  for (size_t c = 0; c < a.clips.size(); ++c) {
    EXPECT_EQ(a.clips[c].name, b.clips[c].name);
    EXPECT_EQ(a.clips[c].root_pos, b.clips[c].root_pos);
    EXPECT_EQ(a.clips[c].joint_pos, b.clips[c].joint_pos);
    EXPECT_EQ(a.clips[c].label, b.clips[c].label);
  }
  // A clip in two reports is refused.
  EXPECT_EQ(RunCommand(Bin() + " motion merge" + shard_outs + " --out " + root_ + "/m2.h5 --reports" + shard_reports +
                           " " + root_ + "/shard1_report --report-out " + root_ + "/m2_report",
                       &out),
            1);
  EXPECT_NE(out.find("is also in"), std::string::npos) << out;
}

TEST_F(Clean, RestartSkipsFinishedClipsAndGivesTheSameOutput) {
  std::string out;
  ASSERT_EQ(RunClean("full", "", &out), 0) << out;
  ASSERT_EQ(RunClean("again", "", &out), 0) << out;
  // Interrupted: the journal holds two finished clips and half a line; no output yet.
  const std::string journal = root_ + "/again_report/progress.csv";
  std::istringstream in(ReadText(journal));
  std::string line, cut;
  for (int k = 0; k < 3 && std::getline(in, line); ++k) cut += line + "\n";
  std::getline(in, line);
  cut += line.substr(0, line.size() / 2);
  WriteTextAtomically(journal, cut);
  fs::remove(root_ + "/again.h5");
  fs::remove(root_ + "/again_report/report.csv");
  ASSERT_EQ(RunClean("again", "", &out), 0) << out;
  EXPECT_NE(out.find("2 of "), std::string::npos) << out;
  EXPECT_NE(out.find("are in"), std::string::npos) << out;
  EXPECT_EQ(ReadText(root_ + "/again_report/report.csv"), ReadText(root_ + "/full_report/report.csv"));
  EXPECT_EQ(ClipNames(root_ + "/again.h5"), ClipNames(root_ + "/full.h5"));
  // A finished job run again plays nothing.
  ASSERT_EQ(RunClean("again", "", &out), 0) << out;
  EXPECT_NE(out.find("played 0 clips"), std::string::npos) << out;
}

TEST_F(Clean, TrainsTheImitatorWithMiningWhenNoPolicyIsGiven) {
  std::string out;
  const std::string small = root_ + "/small.h5";
  MotionDataset ds = ReadDataset(in_);
  ds.clips.resize(3);
  WriteDataset(small, ds);
  const std::string cmd =
      Bin() + " -j2 clean --motions " + small + " --out " + root_ + "/trained.h5 --train-iterations 2 " + "--config " +
      ResolveDataPath("configs/imitator_privileged.toml") + " ppo.num_envs=8 ppo.steps_per_env=8 mining.eval_every=1";
  ASSERT_EQ(RunCommand(cmd, &out), 0) << out;
  EXPECT_NE(out.find("training the privileged imitator"), std::string::npos) << out;
  EXPECT_NE(out.find("mining at iteration 2"), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(root_ + "/trained_report/imitator/checkpoint.pt"));
  const std::string cfg = ReadText(root_ + "/trained_report/imitator/config.toml");
  EXPECT_NE(cfg.find("max_body_error = 0.25"), std::string::npos) << "PHC's termination";
  EXPECT_EQ(ReadCleanRows(root_ + "/trained_report/report.csv").size(), 3u);
  // Run again: the imitator is complete and every clip is in the report.
  ASSERT_EQ(RunCommand(cmd, &out), 0) << out;
  EXPECT_NE(out.find("continuing the imitator"), std::string::npos) << out;
  EXPECT_NE(out.find("played 0 clips"), std::string::npos) << out;
}

// results.md's "verdicts identical on 1 and 2 threads", with a trained network (not the zero policy): the
// env pool and LibTorch both run on the -j threads.
TEST_F(Clean, OneAndTwoThreadsGiveTheSameReport) {
  std::string out;
  const std::string imitator = root_ + "/threads_imitator";
  ASSERT_EQ(RunCommand(Bin() + " -j2 train --config " + ResolveDataPath("tests/testdata/teacher_smoke.toml") +
                           " --runs-root " + root_ + " --run threads_imitator 'motion.datasets=[\"" + in_ +
                           "\"]' run.iterations=3 ppo.num_envs=8",
                       &out),
            0)
      << out;
  for (const char* j : {"1", "2"})
    ASSERT_EQ(RunCommand(Bin() + " -j" + j + " clean --motions " + in_ + " --policy " + imitator + " --out " + root_ +
                             "/threads" + j + ".h5 --report " + root_ + "/threads" + j + "_report",
                         &out),
              0)
        << out;
  const std::string one = ReadText(root_ + "/threads1_report/report.csv"),
                    two = ReadText(root_ + "/threads2_report/report.csv");
  ASSERT_EQ(ReadCleanRows(root_ + "/threads1_report/report.csv").size(), ReadDataset(in_).clips.size());
  EXPECT_EQ(one, two);
  EXPECT_EQ(ClipNames(root_ + "/threads1.h5"), ClipNames(root_ + "/threads2.h5"));
}

TEST_F(Clean, ASplitIsJudgedAloneAndTheOthersAreNeitherJudgedNorWritten) {
  const MotionDataset in = ReadDataset(in_);
  std::vector<std::string> train, test;
  for (const MotionClip& c : in.clips) (c.split == "train" ? train : test).push_back(c.name);
  ASSERT_FALSE(train.empty());
  ASSERT_FALSE(test.empty()) << "the generated clips hold a test split";
  std::string out;
  ASSERT_EQ(RunClean("train_only", " --split train", &out), 0) << out;
  const auto rows = ReadCleanRows(root_ + "/train_only_report/report.csv");
  std::vector<std::string> judged, kept;
  for (const CleanRow& r : rows) {
    EXPECT_EQ(r.split, "train") << r.clip;
    judged.push_back(r.clip);
    if (r.kept) kept.push_back(r.clip);
  }
  EXPECT_EQ(judged, train);
  EXPECT_EQ(ClipNames(root_ + "/train_only.h5"), kept);
  // The verdicts on the training clips are the whole input's.
  ASSERT_EQ(RunClean("all_splits", "", &out), 0) << out;
  for (const CleanRow& r : ReadCleanRows(root_ + "/all_splits_report/report.csv"))
    for (const CleanRow& t : rows) {
      if (t.clip == r.clip) {
        EXPECT_EQ(t.kept, r.kept) << r.clip;
      }
    }
  EXPECT_EQ(RunClean("no_split", " --split nosuch", &out), 1);
  EXPECT_NE(out.find("no clip of split 'nosuch'"), std::string::npos) << out;
}

TEST_F(Clean, BadArgumentsGiveClearErrors) {
  std::string out;
  EXPECT_EQ(RunClean("bad", " --shard 3/2", &out), 1);
  EXPECT_NE(out.find("expected 1 <= i <= n"), std::string::npos) << out;
  EXPECT_EQ(RunClean("bad", " --shard two", &out), 1);
  EXPECT_NE(out.find("expected i/n"), std::string::npos) << out;
  EXPECT_EQ(
      RunCommand(Bin() + " clean --motions " + in_ + " --policy " + root_ + "/missing.pt --out " + root_ + "/x.h5",
                 &out),
      1);
  EXPECT_NE(out.find("policy not found"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Bin() + " clean --motions " + in_ + " --policy " + policy_ + " --out " + in_, &out), 1);
  EXPECT_NE(out.find("the input is never modified"), std::string::npos) << out;
  MotionDataset other = ReadDataset(in_);
  other.robot = "h1";
  WriteDataset(root_ + "/h1.h5", other);
  EXPECT_EQ(RunCommand(Bin() + " clean --motions " + root_ + "/h1.h5 --policy " + policy_ + " --out " + root_ + "/y.h5",
                       &out),
            1);
  EXPECT_NE(out.find("h1.h5: the dataset is for robot 'h1', not 'g1'"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(root_ + "/y.h5"));
  EXPECT_EQ(RunCommand(Bin() + " clean --motions " + in_ + " --out " + root_ + "/z.h5 --shard 1/2", &out), 1);
  EXPECT_NE(out.find("shards must share one imitator"), std::string::npos) << out;
}

}  // namespace
}  // namespace mimicpool
