// Student distillation (TWIST): DAgger's data flow, the KL falling in a short run, resume of a distillation,
// and the exported student driven frame by frame as a deployment would.
#include <gtest/gtest.h>
#include <torch/script.h>

#include <cmath>
#include <filesystem>
#include <sstream>

#include "envs/common/files.h"
#include "test_util.h"
#include "trainer/torch/runner.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::RunCommand;

// A dataset, a short teacher run and one student run per method, shared by the tests of this file.
class Distill : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = ::mimicpool::testing::FreshSuiteDir("distill");
    dataset_ = root_ + "/motions.h5";
    std::string out;
    ASSERT_EQ(RunCommand(Bin() + " motion synth --clips-per-kind 1 --no-infeasible --out " + dataset_, &out), 0) << out;
    ASSERT_EQ(RunCommand(Bin() + " -j2 train --config " + Data("teacher_smoke.toml") + " --runs-root " + root_ +
                             " --run teacher " + Motions() +
                             // A fast, fixed learning rate moves the teacher's actions well away from the student's
                             // initial ones in a few iterations, so that there is something to distil.
                             " run.iterations=15 ppo.learning_rate=0.01 ppo.adaptive_lr=false",
                         &out),
              0)
        << out;
    for (const char* m : {"rlkl", "dagger"}) ASSERT_EQ(RunCommand(Distil(m, m, " run.iterations=20"), &out), 0) << out;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static std::string Bin() { return MIMICPOOL_BINARY; }
  static std::string Data(const std::string& f) { return ResolveDataPath("tests/testdata/" + f); }
  static std::string Motions() { return "'motion.datasets=[\"" + dataset_ + "\"]'"; }
  static std::string Distil(const std::string& method, const std::string& run, const std::string& extra) {
    return Bin() + " -j2 distill --teacher " + root_ + "/teacher --method " + method + " --config " +
           Data("student_smoke.toml") + " --runs-root " + root_ + " --run " + run + " " + Motions() + extra;
  }
  // One metrics column as numbers.
  static std::vector<double> Column(const std::string& run, const std::string& name) {
    std::istringstream in(ReadText(root_ + "/" + run + "/metrics.csv"));
    std::string line, cell;
    std::getline(in, line);
    std::stringstream hs(line);
    int col = -1;
    for (int k = 0; std::getline(hs, cell, ','); ++k)
      if (cell == name) col = k;
    EXPECT_GE(col, 0) << name;
    std::vector<double> v;
    while (std::getline(in, line)) {
      std::stringstream ss(line);
      for (int k = 0; std::getline(ss, cell, ','); ++k)
        if (k == col) v.push_back(cell == "nan" ? std::nan("") : std::stod(cell));
    }
    return v;
  }
  static double Mean(const std::vector<double>& v, size_t from, size_t to) {
    double s = 0;
    for (size_t i = from; i < to; ++i) s += v[i];
    return s / (to - from);
  }
  static std::string root_, dataset_;
};
std::string Distill::root_, Distill::dataset_;

TEST_F(Distill, KlToTheTeacherFallsInAShortRlKlRun) {
  const auto kl = Column("rlkl", "teacher_kl");
  ASSERT_EQ(kl.size(), 20u);
  const double early = Mean(kl, 0, 4), late = Mean(kl, 16, 20);
  EXPECT_LT(late, 0.8 * early) << "teacher KL " << early << " -> " << late;
  const auto lambda = Column("rlkl", "kl_lambda");
  EXPECT_NEAR(lambda[0], 1.0, 1e-9);  // tests/testdata/student_smoke.toml: 1.0 -> 0.1 over 20 iterations
  EXPECT_LT(lambda[19], lambda[0]);
  EXPECT_GE(lambda[19], 0.1);
}

TEST_F(Distill, DaggerRegressesTheTeachersMeanAction) {
  const auto mse = Column("dagger", "imitation_mse");
  ASSERT_EQ(mse.size(), 20u);
  EXPECT_LT(Mean(mse, 16, 20), 0.5 * Mean(mse, 0, 4));
  EXPECT_TRUE(std::isnan(Column("dagger", "kl_lambda")[0])) << "no lambda in DAgger";
  EXPECT_TRUE(std::isnan(Column("teacher", "teacher_kl")[0])) << "a teacher run has no teacher";
}

TEST_F(Distill, TheStudentNotTheTeacherChoosesTheSteppedActions) {
  RunSetup setup = LoadRunSetup(Data("student_smoke.toml"),
                                {"motion.datasets=[\"" + dataset_ + "\"]", "distill.teacher=\"" + root_ + "/teacher\"",
                                 "distill.method=\"dagger\"", "ppo.num_envs=8", "ppo.steps_per_env=6"});
  Runner runner(setup, root_ + "/dataflow");
  runner.CollectOnly();
  const RolloutStorage& s = runner.storage();
  torch::NoGradGuard ng;
  // The stored means are the student's own, from the student's observations.
  const torch::Tensor student_mu = runner.model()->ActionMean(s.actor_obs.reshape({-1, s.actor_obs.size(-1)}));
  EXPECT_LT((student_mu - s.mu.reshape({-1, s.mu.size(-1)})).abs().max().item<double>(), 1e-5);
  EXPECT_GT((s.mu - runner.teacher_mu()).abs().mean().item<double>(), 1e-3) << "teacher and student differ";
  // The env stepped the student's sampled action: it reappears as last_action in the next observation.
  const Task& task = runner.task();
  const int g = task.spec().GroupIndex("student"), done = task.spec().InfoIndex("done");
  const int off = task.layout().group("student").Offset("last_action");
  const BatchView v = runner.pool().view();
  const int a = task.spec().action_dim;
  int compared = 0;
  for (int i = 0; i < 8; ++i) {
    if (v.info[static_cast<size_t>(i) * v.info_dim + done] > 0) continue;  // reset: last_action is zero
    const float* obs = v.obs[g] + static_cast<size_t>(i) * v.obs_dim[g] + off;
    const torch::Tensor stepped = torch::from_blob(const_cast<float*>(obs), {a}).clone();
    EXPECT_LT((stepped - s.actions[s.steps - 1][i]).abs().max().item<double>(), 1e-6) << "env " << i;
    EXPECT_GT((stepped - runner.teacher_mu()[s.steps - 1][i]).abs().max().item<double>(), 1e-3) << "env " << i;
    ++compared;
  }
  EXPECT_GT(compared, 0);
}

TEST_F(Distill, ResumedDistillationContinuesExactlyAndKeepsItsTeacher) {
  std::string out;
  ASSERT_EQ(RunCommand(Distil("rlkl", "half", " run.iterations=10"), &out), 0) << out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 distill --resume " + root_ + "/half run.iterations=20", &out), 0) << out;
  EXPECT_NE(out.find("distilling (rlkl)"), std::string::npos) << out;
  for (const char* col : {"teacher_kl", "imitation_mse", "kl_lambda", "mean_reward", "value_loss"}) {
    const auto full = Column("rlkl", col), resumed = Column("half", col);
    ASSERT_EQ(full.size(), resumed.size()) << col;
    for (size_t i = 0; i < full.size(); ++i) EXPECT_EQ(full[i], resumed[i]) << col << " row " << i;
  }
  EXPECT_EQ(RunCommand(Bin() + " distill --resume " + root_ + "/half --method dagger", &out), 1);
  EXPECT_NE(out.find("cannot change them"), std::string::npos) << out;
}

TEST_F(Distill, BadArgumentsGiveClearErrors) {
  std::string out;
  EXPECT_EQ(RunCommand(Distil("ppo", "bad1", ""), &out), 1);
  EXPECT_NE(out.find("distill --method: expected \"rlkl\", \"rl\" or \"dagger\", got \"ppo\""), std::string::npos) << out;
  EXPECT_EQ(
      RunCommand(Bin() + " distill --teacher " + root_ + "/nope --method rl --config " + Data("student_smoke.toml"),
                 &out),
      1);
  EXPECT_NE(out.find("not a run directory"), std::string::npos) << out;
  // A teacher trained on other observations than the student's task gives it.
  EXPECT_EQ(RunCommand(Distil("rl", "bad2", " 'observations.future_steps=[1,2]'"), &out), 1);
  EXPECT_NE(out.find("use the teacher's [observations] settings"), std::string::npos) << out;
  // The same sizes, another meaning: future frames of another spacing, the yaw rate in another frame.
  EXPECT_EQ(RunCommand(Distil("rl", "bad4", " 'observations.future_steps=[1,5,21]'"), &out), 1);
  EXPECT_NE(out.find("observations with future_steps = [1,5,20], the student's config gives [1,5,21]"),
            std::string::npos)
      << out;
  EXPECT_EQ(RunCommand(Distil("rl", "bad5", " 'observations.yaw_rate_frame=\"root\"'"), &out), 1);
  EXPECT_NE(out.find("observations with yaw_rate_frame = \"world\", the student's config gives \"root\""),
            std::string::npos)
      << out;
  // A student whose actions mean other joint targets than the teacher's (residual on the reference).
  EXPECT_EQ(RunCommand(Distil("rl", "bad3", " 'task.action_base=\"reference\"'"), &out), 1);
  EXPECT_NE(out.find("joint targets q* = default_pose"), std::string::npos) << out;
  EXPECT_NE(out.find("use the teacher's robot.action_scale and task.action_base"), std::string::npos) << out;
}

// A teacher exported to policy.pt teaches exactly as its run directory does (the same labels and std, so the
// same student, number for number); an export that does not record its std needs distill.teacher_std.
TEST_F(Distill, AnExportedTeacherTeachesAsItsRunDirectoryDoes) {
  std::string out;
  const std::string pt = root_ + "/teacher_export/policy.pt", json_path = root_ + "/teacher_export/policy.json";
  fs::create_directories(root_ + "/teacher_export");
  ASSERT_EQ(RunCommand(Bin() + " export " + root_ + "/teacher --out " + pt, &out), 0) << out;
  ASSERT_NE(ReadText(json_path).find("\"action_std\""), std::string::npos);
  const std::string from_pt = Bin() + " -j2 distill --teacher " + pt + " --method rlkl --config " +
                              Data("student_smoke.toml") + " --runs-root " + root_ + " " + Motions() +
                              " run.iterations=20 --run ";
  ASSERT_EQ(RunCommand(from_pt + "rlkl_from_pt", &out), 0) << out;
  for (const char* col : {"teacher_kl", "imitation_mse", "mean_reward", "value_loss"}) {
    const auto dir = Column("rlkl", col), exported = Column("rlkl_from_pt", col);
    ASSERT_EQ(dir.size(), exported.size()) << col;
    for (size_t i = 0; i < dir.size(); ++i) EXPECT_EQ(dir[i], exported[i]) << col << " row " << i;
  }
  // An older export: no action_std in its policy.json.
  std::string text = ReadText(json_path);
  const size_t at = text.find("\"action_std\"");
  text.erase(at, text.find(']', at) + 2 - at);  // the key, its array and the comma after it
  WriteTextAtomically(json_path, text);
  EXPECT_EQ(RunCommand(from_pt + "no_std", &out), 1);
  EXPECT_NE(out.find("does not record its action std"), std::string::npos) << out;
  EXPECT_NE(out.find("distill.teacher_std"), std::string::npos) << out;
  ASSERT_EQ(RunCommand(from_pt + "given_std distill.teacher_std=0.5 run.iterations=2", &out), 0) << out;
  EXPECT_EQ(RunCommand(from_pt + "bad_std distill.teacher_std=-1", &out), 1);
  EXPECT_NE(out.find("teacher_std"), std::string::npos) << out;
}

// A student with a velocity estimator (network.estimator_targets): the estimate's error falls, a resumed run
// continues exactly, and the exported module (estimator inside) gives the trainer's actions from the same
// observation a student without one reads.
TEST_F(Distill, AStudentWithAVelocityEstimatorLearnsItResumesAndExports) {
  std::string out;
  const std::string est = " 'network.estimator_targets=[\"priv_base_lin_vel\"]'";
  ASSERT_EQ(RunCommand(Distil("rlkl", "est", est + " run.iterations=20"), &out), 0) << out;
  const auto loss = Column("est", "estimator_loss");
  ASSERT_EQ(loss.size(), 20u);
  EXPECT_LT(Mean(loss, 16, 20), 0.8 * Mean(loss, 0, 4)) << Mean(loss, 0, 4) << " -> " << Mean(loss, 16, 20);
  ASSERT_EQ(RunCommand(Distil("rlkl", "est_half", est + " run.iterations=10"), &out), 0) << out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 distill --resume " + root_ + "/est_half run.iterations=20", &out), 0) << out;
  for (const char* col : {"estimator_loss", "teacher_kl", "mean_reward", "value_loss"}) {
    const auto full = Column("est", col), resumed = Column("est_half", col);
    ASSERT_EQ(full.size(), resumed.size()) << col;
    for (size_t i = 0; i < full.size(); ++i) EXPECT_EQ(full[i], resumed[i]) << col << " row " << i;
  }
  const std::string pt = root_ + "/est.pt";
  ASSERT_EQ(RunCommand(Bin() + " export " + root_ + "/est --out " + pt, &out), 0) << out;
  LoadedPolicy p = LoadRunPolicy(root_ + "/est");
  ASSERT_TRUE(p.model->has_estimator());
  const int g = p.task->spec().GroupIndex("student");
  torch::manual_seed(5);
  const torch::Tensor obs = torch::randn({16, p.task->spec().obs_groups[g].dim});
  torch::NoGradGuard ng;
  const torch::Tensor expected = p.model->ActionMean(p.model->actor_norm->forward(obs));
  const torch::Tensor got = torch::jit::load(pt).forward({obs}).toTensor();
  EXPECT_LT((expected - got).abs().max().item<double>(), 1e-5);
  // A target the critic's group does not have is named, with the terms it has.
  EXPECT_EQ(RunCommand(Distil("rlkl", "est_bad", " 'network.estimator_targets=[\"base_speed\"]'"), &out), 1);
  EXPECT_NE(out.find("has no term \"base_speed\""), std::string::npos) << out;
  EXPECT_NE(out.find("priv_base_lin_vel"), std::string::npos) << out;
}

// The exported student with its history kept by the caller, as policy.json describes: fed frame by frame
// (reference frame + current proprioception), it reproduces the trainer's observations and actions.
TEST_F(Distill, ExportedStudentDrivenFrameByFrameMatchesTheTrainer) {
  std::string out;
  const std::string pt = root_ + "/student.pt";
  ASSERT_EQ(RunCommand(Bin() + " export " + root_ + "/rlkl --group student --out " + pt, &out), 0) << out;
  EXPECT_NE(ReadText(root_ + "/student.json").find("proprio_history"), std::string::npos);
  torch::jit::Module module = torch::jit::load(pt);
  LoadedPolicy p = LoadRunPolicy(root_ + "/rlkl");
  TaskOptions options;
  options.datasets = std::vector<std::string>{dataset_};
  const std::shared_ptr<Task> task = MakeTask(p.setup.config, options);
  const int n = 4;
  TaskPool tp = MakeTaskPool(task, n, 1, 7);
  EnvPool* pool = tp.pool.get();
  pool->Reset();
  const ObsGroup& sg = task->layout().group("student");
  const int g = task->spec().GroupIndex("student"), done = task->spec().InfoIndex("done");
  const int hist_off = sg.Offset("proprio_history"), pd = hist_off - sg.Offset("base_ang_vel"), dim = sg.dim;
  const int history = (dim - hist_off) / pd;
  ASSERT_EQ(hist_off + history * pd, dim);
  const int frame_dim = hist_off, proprio_off = hist_off - pd;  // the current proprio frame ends the frame part
  std::vector<std::vector<float>> hist(n);
  std::vector<bool> fresh(n, true);
  const BatchView v = pool->view();
  torch::NoGradGuard ng;
  int resets = 0;
  for (int t = 0; t < 120; ++t) {
    torch::Tensor fed = torch::zeros({n, dim});
    for (int i = 0; i < n; ++i) {
      const float* obs = v.obs[g] + static_cast<size_t>(i) * dim;
      const float* frame = obs;  // what the robot's sensors and the reference give now
      if (fresh[i]) {            // start of an episode: every slot holds the first frame
        hist[i].clear();
        for (int h = 0; h < history; ++h) hist[i].insert(hist[i].end(), frame + proprio_off, frame + proprio_off + pd);
        fresh[i] = false;
      }
      float* f = fed[i].data_ptr<float>();
      std::copy(frame, frame + frame_dim, f);
      std::copy(hist[i].begin(), hist[i].end(), f + hist_off);
      for (int k = 0; k < dim; ++k) ASSERT_EQ(f[k], obs[k]) << "t " << t << " env " << i << " index " << k;
      // After the step the current frame joins the history (oldest dropped).
      hist[i].erase(hist[i].begin(), hist[i].begin() + pd);
      hist[i].insert(hist[i].end(), frame + proprio_off, frame + proprio_off + pd);
    }
    const torch::Tensor deployed = module.forward({fed}).toTensor();
    const torch::Tensor pool_obs = torch::from_blob(const_cast<float*>(v.obs[g]), {n, dim});
    const torch::Tensor trainer = p.model->ActionMean(p.model->actor_norm->forward(pool_obs));
    ASSERT_LT((deployed - trainer).abs().max().item<double>(), 1e-5) << "t " << t;
    const torch::Tensor action = trainer.contiguous();
    pool->Step(action.data_ptr<float>());
    for (int i = 0; i < n; ++i)
      if (v.info[static_cast<size_t>(i) * v.info_dim + done] > 0) {
        fresh[i] = true;
        ++resets;
      }
  }
  std::printf("frame-by-frame: 120 steps x %d envs, %d episode starts after the first\n", n, resets);
  EXPECT_GE(resets, 1) << "no episode restarted: the history-refill branch above went untested";
}

}  // namespace
}  // namespace mimicpool
