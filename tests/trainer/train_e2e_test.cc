// End to end through the binary: training, resume, export (C++ and Python TorchScript), eval.
#include <gtest/gtest.h>
#include <torch/script.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "envs/common/files.h"
#include "test_util.h"
#include "trainer/metrics_csv.h"
#include "trainer/torch/export.h"
#include "trainer/torch/runner.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::DeterministicRows;
using ::mimicpool::testing::RunCommand;

// One dataset and one short teacher run, shared by the tests of this file.
class TrainE2E : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = ::mimicpool::testing::FreshSuiteDir("e2e");
    dataset_ = root_ + "/motions.h5";
    std::string out;
    ASSERT_EQ(RunCommand(Bin() + " motion synth --clips-per-kind 1 --infeasible-per-kind 1 --out " + dataset_, &out), 0)
        << out;
    ASSERT_EQ(RunCommand(Bin() + " -j2 train --config " + Config() + " --runs-root " + root_ + " --run full " +
                             Common() + " run.iterations=10",
                         &out),
              0)
        << out;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static std::string Bin() { return MIMICPOOL_BINARY; }
  static std::string Config() { return ResolveDataPath("tests/testdata/teacher_smoke.toml"); }
  static std::string Common() {
    return "'motion.datasets=[\"" + dataset_ +
           "\"]' ppo.num_envs=16 ppo.steps_per_env=8 motion.segment_bin_s=0.5 ppo.symmetry=both";
  }
  static std::string root_, dataset_;
};
std::string TrainE2E::root_, TrainE2E::dataset_;

TEST_F(TrainE2E, RunDirectoryHoldsConfigMetricsCheckpointAndLog) {
  for (const char* f : {"config.toml", "metrics.csv", "checkpoint.pt", "train.log"})
    EXPECT_TRUE(fs::exists(root_ + "/full/" + f)) << f;
  const auto rows = DeterministicRows(root_ + "/full/metrics.csv");
  EXPECT_EQ(rows.size(), 11u);  // header + 10 iterations
  EXPECT_NE(ReadText(root_ + "/full/metrics.csv").find("rew/key_body"), std::string::npos);
  EXPECT_NE(ReadText(root_ + "/full/metrics.csv").find(",symmetry_loss\n"), std::string::npos);
}

TEST_F(TrainE2E, FivePlusResumePlusFiveEqualsTenInOneGo) {
  std::string out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 train --config " + Config() + " --runs-root " + root_ + " --run half " + Common() +
                           " run.iterations=5",
                       &out),
            0)
      << out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 train --resume " + root_ + "/half run.iterations=10", &out), 0) << out;
  EXPECT_NE(out.find("resumed"), std::string::npos) << out;
  const auto full = DeterministicRows(root_ + "/full/metrics.csv");
  const auto resumed = DeterministicRows(root_ + "/half/metrics.csv");
  ASSERT_EQ(full.size(), resumed.size());
  for (size_t i = 0; i < full.size(); ++i) EXPECT_EQ(full[i], resumed[i]) << "row " << i;
}

// The deterministic mode through the binary, with OpenBLAS free to start its own threads (the suite's
// environment pins OPENBLAS_NUM_THREADS=1, which would hide a regression of the runner's BLAS pinning), on a
// network large enough for OpenBLAS to split its products over threads.
TEST_F(TrainE2E, TwoDeterministicRunsOnTwoThreadsWriteIdenticalMetrics) {
  std::string out;
  const std::string big =
      " network.actor_hidden=[256,256] network.critic_hidden=[256,256] ppo.num_envs=32 run.iterations=4";
  for (const char* run : {"det_a", "det_b"})
    ASSERT_EQ(
        RunCommand("env -u OPENBLAS_NUM_THREADS -u OMP_NUM_THREADS " + Bin() + " -j2 train --config " + Config() +
                       " --runs-root " + root_ + " --run " + run + " " + Common() + big + " run.deterministic=true",
                   &out),
        0)
        << out;
  const auto a = DeterministicRows(root_ + "/det_a/metrics.csv"), b = DeterministicRows(root_ + "/det_b/metrics.csv");
  ASSERT_EQ(a.size(), 5u);
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[i]) << "row " << i;
  // The fast mode (BLAS on every thread) runs too; its numbers may differ from run to run.
  ASSERT_EQ(RunCommand("env -u OPENBLAS_NUM_THREADS -u OMP_NUM_THREADS " + Bin() + " -j2 train --config " + Config() +
                           " --runs-root " + root_ + " --run fast " + Common() + big + " run.deterministic=false",
                       &out),
            0)
      << out;
  const auto m = ::mimicpool::testing::ReadMetrics(root_ + "/fast/metrics.csv");
  ASSERT_EQ(m.at("iteration").size(), 4u);
  for (double v : m.at("value_loss")) EXPECT_TRUE(std::isfinite(v));
}

// The normaliser's statistics stay fixed while an iteration collects (one all-reduce per iteration in a
// multi-process run) and take in all of its observations at its end.
TEST_F(TrainE2E, TheNormaliserTakesInAWholeIterationAtItsEnd) {
  const int envs = 8, steps = 6;
  RunSetup setup = LoadRunSetup(Config(), {"motion.datasets=[\"" + dataset_ + "\"]", "ppo.num_envs=8",
                                           "ppo.steps_per_env=6", "ppo.symmetry=none"});
  Runner runner(setup, root_ + "/normaliser");
  const Normalizer norm = runner.model()->actor_norm;
  runner.CollectOnly();
  EXPECT_DOUBLE_EQ(norm->count(), envs * steps);
  EXPECT_DOUBLE_EQ(norm->pending_count(), 0);
  const torch::Tensor mean1 = norm->mean().clone(), std1 = norm->std().clone();
  runner.CollectOnly();
  EXPECT_DOUBLE_EQ(norm->count(), 2 * envs * steps);
  // Every stored row of the second iteration was normalised with the first iteration's statistics: undone
  // with them, they give the raw rows, whose sum the second fold added to the running mean.
  const torch::Tensor z = runner.storage().actor_obs.reshape({envs * steps, -1}).to(torch::kFloat64);
  const torch::Tensor raw = z * std1 + mean1;
  const torch::Tensor expected = (mean1 * (envs * steps) + raw.sum(0)) / (2 * envs * steps);
  const torch::Tensor unclamped = (z.abs() < 9.99).all(0);
  ASSERT_GT(unclamped.sum().item<int64_t>(), z.size(1) / 2);
  const torch::Tensor err = ((norm->mean() - expected).abs() / (std1 + 1e-3)).masked_select(unclamped);
  EXPECT_LT(err.max().item<double>(), 1e-5);
}

TEST_F(TrainE2E, ExportRoundTripsInCppAndPython) {
  std::string out;
  const std::string pt = root_ + "/policy.pt";
  ASSERT_EQ(RunCommand(Bin() + " export " + root_ + "/full --out " + pt, &out), 0) << out;
  ASSERT_TRUE(fs::exists(root_ + "/policy.json"));
  EXPECT_NE(ReadText(root_ + "/policy.json").find("\"joint_names\""), std::string::npos);
  LoadedPolicy p = LoadRunPolicy(root_ + "/full");
  torch::jit::Module m = torch::jit::load(pt);
  torch::manual_seed(5);
  const int dim = p.task->spec().obs_groups[0].dim;
  const torch::Tensor obs = torch::randn({64, dim}) * 2;
  torch::NoGradGuard ng;
  const torch::Tensor expected = p.model->ActionMean(p.model->actor_norm->forward(obs));
  const torch::Tensor got = m.forward({obs}).toTensor();
  EXPECT_LT((expected - got).abs().max().item<double>(), 1e-5);
  // The same with Debian's python3-torch.
  const std::string inputs = root_ + "/inputs.pt";
  torch::jit::Module holder("Holder");
  holder.register_buffer("obs", obs);
  holder.register_buffer("expected", expected);
  holder.save(inputs);
  const std::string py = "/usr/bin/python3";
  if (RunCommand(py + " -c 'import torch'", &out) != 0) GTEST_SKIP() << "python3-torch not installed: " << out;
  ASSERT_EQ(RunCommand(py + " -c \"import torch; m = torch.jit.load('" + pt + "'); h = torch.jit.load('" + inputs +
                           "'); print('maxdiff', float((m(h.obs) - h.expected).abs().max()))\"",
                       &out),
            0)
      << out;
  const auto pos = out.find("maxdiff ");
  ASSERT_NE(pos, std::string::npos) << out;
  EXPECT_LT(std::stod(out.substr(pos + 8)), 1e-5) << out;
}

TEST_F(TrainE2E, EvalOfPolicyFileEqualsEvalOfRunDirectory) {
  std::string out;
  const std::string pt = root_ + "/policy_eval.pt";
  ASSERT_EQ(RunCommand(Bin() + " export " + root_ + "/full --out " + pt, &out), 0) << out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 eval --policy " + root_ + "/full --motions " + dataset_ + " --split test --out " +
                           root_ + "/eval_dir",
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("| Method | Succ"), std::string::npos) << out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 eval --policy " + pt + " --motions " + dataset_ + " --split test --out " + root_ +
                           "/eval_pt",
                       &out),
            0)
      << out;
  EXPECT_EQ(ReadText(root_ + "/eval_dir/eval.csv"), ReadText(root_ + "/eval_pt/eval.csv"));
  const std::string csv = ReadText(root_ + "/eval_dir/eval.csv");
  EXPECT_NE(csv.find("e_g_mpjpe_mm"), std::string::npos);
  EXPECT_GE(std::count(csv.begin(), csv.end(), '\n'), 4) << "a header and a row per test clip";
}

TEST_F(TrainE2E, SignalSavesACheckpointAndTheRunResumes) {
  std::string out;
  // SIGINT once the first metrics row is written (an event, not a delay: a slow machine only waits longer):
  // the iteration in progress finishes, a checkpoint is written, exit status 0.
  const std::string metrics = root_ + "/interrupted/metrics.csv";
  const int status = RunCommand(
      "(" + Bin() + " -j2 train --config " + Config() + " --runs-root " + root_ + " --run interrupted " + Common() +
          " run.iterations=100000 & pid=$!; "
          "for i in $(seq 6000); do [ -f " +
          metrics + " ] && [ $(wc -l < " + metrics + ") -ge 2 ] && break; sleep 0.1; done; kill -INT $pid; wait $pid)",
      &out);
  EXPECT_EQ(status, 0) << out;
  EXPECT_NE(out.find("interrupted at iteration"), std::string::npos) << out;
  ASSERT_TRUE(fs::exists(root_ + "/interrupted/checkpoint.pt"));
  const auto rows = DeterministicRows(root_ + "/interrupted/metrics.csv");
  const int done = static_cast<int>(rows.size()) - 1;
  ASSERT_GT(done, 0);
  ASSERT_EQ(
      RunCommand(Bin() + " -j2 train --resume " + root_ + "/interrupted run.iterations=" + std::to_string(done + 2),
                 &out),
      0)
      << out;
  EXPECT_EQ(DeterministicRows(root_ + "/interrupted/metrics.csv").size(), rows.size() + 2);
}

TEST_F(TrainE2E, ATimeBudgetStopsAfterTheIterationThatSpendsItWithACheckpoint) {
  std::string out;
  // 6 ms: spent within the first iteration, so the run stops after exactly one, as on Ctrl-C.
  ASSERT_EQ(RunCommand(Bin() + " -j2 train --config " + Config() + " --runs-root " + root_ + " --run budget " +
                           Common() + " run.iterations=100000 run.max_minutes=0.0001",
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("time budget reached (run.max_minutes=0.0001) at iteration 1,"), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(root_ + "/budget/checkpoint.pt"));
  EXPECT_EQ(DeterministicRows(root_ + "/budget/metrics.csv").size(), 2u);  // header + 1 iteration
  // Its one iteration is the first of the uninterrupted run.
  EXPECT_EQ(DeterministicRows(root_ + "/budget/metrics.csv")[1], DeterministicRows(root_ + "/full/metrics.csv")[1]);
  // The budget counts over resumes: the checkpoint keeps the time spent, so a resume with the same budget finds
  // it spent already and trains nothing; with a larger one it goes on (the same rows as the uninterrupted run).
  ASSERT_EQ(RunCommand(Bin() + " -j2 train --resume " + root_ + "/budget run.max_minutes=0.0001", &out), 0) << out;
  EXPECT_NE(out.find("of its 0.0001 minutes (run.max_minutes counts over resumes)"), std::string::npos) << out;
  EXPECT_NE(out.find("time budget reached (run.max_minutes=0.0001) at iteration 1,"), std::string::npos) << out;
  EXPECT_EQ(DeterministicRows(root_ + "/budget/metrics.csv").size(), 2u);
  ASSERT_EQ(RunCommand(Bin() + " -j2 train --resume " + root_ + "/budget run.iterations=2 run.max_minutes=10", &out), 0)
      << out;
  const auto rows = DeterministicRows(root_ + "/budget/metrics.csv");
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[2], DeterministicRows(root_ + "/full/metrics.csv")[2]);
}

TEST_F(TrainE2E, ANewRunInitialisedFromAnotherStartsFromItsNetworks) {
  std::string out;
  for (const std::string run : {"fresh1", "init1"})
    ASSERT_EQ(RunCommand(Bin() + " -j2 train --config " + Config() + " --runs-root " + root_ + " --run " + run + " " +
                             Common() + " run.iterations=1" +
                             (run == "init1" ? " run.init_from=\"" + root_ + "/full\"" : std::string()),
                         &out),
              0)
        << out;
  EXPECT_NE(out.find("initialised from " + root_ + "/full/checkpoint.pt: its networks, normaliser and optimiser after "
                     "10 iterations"),
            std::string::npos)
      << out;
  // One update away from the run it started from, far from a fresh start.
  auto distance = [](const LoadedPolicy& a, const LoadedPolicy& b) {
    double d = 0;
    const auto pa = a.model->parameters(), pb = b.model->parameters();
    for (size_t i = 0; i < pa.size(); ++i) d += (pa[i] - pb[i]).pow(2).sum().item<double>();
    return std::sqrt(d);
  };
  const LoadedPolicy full = LoadRunPolicy(root_ + "/full");
  const double from_init = distance(LoadRunPolicy(root_ + "/init1"), full);
  const double from_fresh = distance(LoadRunPolicy(root_ + "/fresh1"), full);
  EXPECT_LT(from_init, 0.2 * from_fresh) << from_init << " vs " << from_fresh;
  EXPECT_EQ(RunCommand(Bin() + " train --config " + Config() + " --runs-root " + root_ + " --run init_bad " + Common() +
                           " run.iterations=1 run.init_from=\"" + root_ + "/nosuch\"",
                       &out),
            1);
  EXPECT_NE(out.find("run.init_from: " + root_ + "/nosuch: no such checkpoint"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Bin() + " train --config " + Config() + " --runs-root " + root_ + " --run init_other " +
                           Common() + " run.iterations=1 network.actor_hidden=[32] run.init_from=\"" + root_ + "/full\"",
                       &out),
            1);
  EXPECT_NE(out.find("its networks do not fit this run's"), std::string::npos) << out;
}

TEST_F(TrainE2E, SnapshotsKeepCheckpointsThatExportBesideThemselves) {
  std::string out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 train --config " + Config() + " --runs-root " + root_ + " --run snapshots " +
                           Common() + " run.iterations=4 run.snapshot_every=2 run.checkpoint_every=50",
                       &out),
            0)
      << out;
  const std::string dir = root_ + "/snapshots";
  EXPECT_TRUE(fs::exists(dir + "/snapshots/iteration_2.pt"));
  EXPECT_TRUE(fs::exists(dir + "/snapshots/iteration_4.pt"));
  EXPECT_FALSE(fs::exists(dir + "/snapshots/iteration_3.pt"));
  EXPECT_EQ(ReadText(dir + "/snapshots/iteration_4.pt"), ReadText(dir + "/checkpoint.pt"));
  ASSERT_EQ(RunCommand(Bin() + " export " + dir + " --checkpoint " + dir + "/snapshots/iteration_2.pt", &out), 0) << out;
  EXPECT_NE(out.find("(iteration 2,"), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(dir + "/snapshots/iteration_2_policy.pt"));
  EXPECT_TRUE(fs::exists(dir + "/snapshots/iteration_2_policy.json"));
  EXPECT_FALSE(fs::exists(dir + "/policy.pt")) << "a snapshot never exports over the run's policy";
  EXPECT_EQ(RunCommand(Bin() + " export " + dir + " --checkpoint " + dir + "/snapshots/iteration_3.pt", &out), 1);
  EXPECT_NE(out.find("iteration_3.pt: no such file"), std::string::npos) << out;
}

TEST_F(TrainE2E, EvalWithDomainRandomizationSaysSoAndDiffersFromWithout) {
  std::string out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 eval --policy " + root_ + "/full --motions " + dataset_ +
                           " --split test --dr on --out " + root_ + "/eval_dr",
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("DR on"), std::string::npos) << out;
  const std::string json = ReadText(root_ + "/eval_dr/eval.json");
  EXPECT_NE(json.find("\"domain_randomization\": true"), std::string::npos) << json;
  ASSERT_EQ(RunCommand(Bin() + " -j2 eval --policy " + root_ + "/full --motions " + dataset_ + " --split test --out " +
                           root_ + "/eval_nodr",
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("DR off"), std::string::npos) << out;
  // Same clips, other physics: the rows differ (randomised masses, gains, pushes, delays).
  EXPECT_NE(ReadText(root_ + "/eval_dr/eval.csv"), ReadText(root_ + "/eval_nodr/eval.csv"));
}

TEST_F(TrainE2E, BadArgumentsGiveClearErrors) {
  std::string out;
  EXPECT_EQ(RunCommand(Bin() + " eval --policy " + root_ + "/nope --motions " + dataset_, &out), 1);
  EXPECT_NE(out.find("policy not found"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Bin() + " train --config " + Config() + " --runs-root " + root_ + " ppo.num_envz=3", &out), 1);
  EXPECT_NE(out.find("unknown key 'ppo.num_envz'"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Bin() + " train --config " + Config() + " --runs-root " + root_ + " run.max_minutes=-1", &out),
            1);
  EXPECT_NE(out.find("max_minutes: expected minutes >= 0"), std::string::npos) << out;
  EXPECT_EQ(
      RunCommand(Bin() + " train --config " + Config() + " --runs-root " + root_ + " --run full " + Common(), &out), 1);
  EXPECT_NE(out.find("already holds a run"), std::string::npos) << out;
}

}  // namespace
}  // namespace mimicpool
