// The on-policy training loop: rollouts from the env pool, PPO updates, metrics, checkpoints, resume,
// signals. One runner for every task and for teacher and student training (the student adds a frozen
// teacher). Its parts: runner.cc (the loop), runner_checkpoint.cc, runner_distill.cc (teacher labels and
// the distillation loss), runner_mining.cc (hard-negative mining), episode_stats.cc (metrics.csv); the run
// directory, its policy and checkpoint.pt's file format are run_dir.h's.
#pragma once

#include <torch/torch.h>

#include <atomic>
#include <chrono>
#include <deque>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "envs/tasks/task.h"
#include "trainer/torch/episode_stats.h"
#include "trainer/torch/ppo.h"
#include "trainer/torch/run_dir.h"
#include "trainer/train_config.h"

namespace mimicpool {

class Distributed;

// Optional distillation: a frozen teacher labels each state with its action distribution.
struct Distillation {
  // The teacher's mean action, normaliser inside (a run directory's actor, or an exported policy.pt as is).
  torch::jit::Module teacher;
  torch::Tensor teacher_std;  // (actions)
  int teacher_group = 0;      // observation group the teacher reads
  DistillConfig config;
};
// Loads the frozen teacher of `config.distill.teacher` (a run directory or an exported policy.pt) and checks
// that the student's task gives it the observations it was trained on.
std::unique_ptr<Distillation> LoadDistillation(const DistillConfig& config, const Task& student);
// lambda of TWIST's equation 1 at an iteration: a function of the iteration only (0 for rl).
double KlLambda(const DistillConfig& d, int iteration);

class Runner {
 public:
  // Distils a student when setup.train.distill.teacher names a teacher run.
  Runner(RunSetup setup, std::string run_dir);
  // Trains until run.iterations (or a signal); resumes from RUN_DIR/checkpoint.pt when `resume`.
  int Run(bool resume);
  // One iteration's parts, for `bench train`.
  double CollectOnly();
  UpdateStats UpdateOnly();
  const Task& task() const { return *task_; }
  ActorCritic model() { return model_; }
  // Over all ranks of a multi-process run.
  long samples_per_iteration() const;
  int world() const;
  bool is_root() const;
  // The last rollout, and the teacher's labels of it when distilling (for tests).
  const RolloutStorage& storage() const { return ppo_->storage(); }
  const torch::Tensor& teacher_mu() const { return teacher_mu_; }
  EnvPool& pool() { return *pool_.pool; }

  static std::atomic<bool>& StopRequested();

 private:
  // The steps of Run. OpenRun: the run directory, the resume or run.init_from, metrics.csv and the signal
  // handlers; returns the iteration to start at.
  int OpenRun(bool resume);
  void LogRunStart(long samples);
  // run.max_minutes is spent (counted over resumes).
  bool BudgetSpent() const;
  // One rollout and update (`it`: the iterations done before it), with their durations.
  UpdateStats CollectAndUpdate(int it, EpisodeStats* stats, double* collect_s, double* learn_s, double* lambda);
  // Whether every rank stops after this iteration; completes `stats` with the recent episodes.
  bool StopAfterIteration(EpisodeStats* stats);
  // Mines when run.mining's period is due at `it`; returns how many clips failed (NaN when not due).
  double MineIfDue(int it);
  // Writes the iteration's metrics.csv row; returns the mean action std in it.
  double WriteMetricsRow(int it, long samples, double collect_s, double learn_s, const EpisodeStats& stats,
                         const UpdateStats& us, double lambda, double mined);
  void LogProgress(int it, int start, long samples, double collect_s, double learn_s, const EpisodeStats& stats,
                   const UpdateStats& us, double lambda, double action_std);
  // Waits for the other ranks, restores the signal handlers and logs how the run ended.
  void FinishRun(bool stop, int it, long physics_total);

  void Collect(EpisodeStats* stats);
  // Folds the observations collected since the last fold into the normalisers (a collective over ranks).
  void FoldNormalizers();
  // The teacher's labels of the current observations (distillation), and the loss term of the update.
  void LabelWithTeacher(int t, const BatchView& v);
  ExtraLoss DistillationLoss(int iteration, double* lambda, double* rl_scale) const;
  // Hard-negative mining: plays every training clip, boosts the failed ones; returns how many failed.
  int Mine();
  // Sampling weights from mining_failures_ (PHC's soft mode).
  void ApplyMiningBoost();
  // Sums this iteration's episode statistics over the ranks; returns whether any rank asked to stop.
  bool AggregateOverRanks(EpisodeStats* stats, bool stop);
  // Collective in a multi-process run (every rank calls it; rank 0 writes).
  void SaveCheckpoint(int iteration);
  int LoadCheckpoint();
  void InitFrom(const std::string& run_or_checkpoint);  // run.init_from
  // The file's bytes on every rank (rank 0 reads, the others receive); `missing`: the error when it is absent.
  std::string ReadCheckpointOnRanks(const std::string& path, const std::string& missing);
  void Log(const std::string& line);

  RunSetup setup_;
  std::string run_dir_;
  std::unique_ptr<Distillation> distill_;
  Distributed* dist_ = nullptr;  // null in a single-process run
  std::shared_ptr<Task> task_;
  InfoSlots info_;
  TaskPool pool_;
  ActorCritic model_{nullptr};
  std::unique_ptr<Ppo> ppo_;
  torch::Tensor teacher_mu_, teacher_sigma_;  // [T, N, a] labels when distilling
  int actor_group_ = 0, critic_group_ = 0;
  bool update_normalizer_ = true;
  bool tc_symmetry_ = false;  // ppo.symmetry is on: metrics.csv has a symmetry_loss column
  long env_steps_ = 0;
  double earlier_train_s_ = 0;  // training wall-clock of the invocations before this one (from the checkpoint)
  std::chrono::steady_clock::time_point run_start_ = std::chrono::steady_clock::now();  // this invocation's start
  std::deque<double> recent_lengths_, recent_returns_;
  std::shared_ptr<Task> mining_task_;    // the training clips in evaluation mode
  std::vector<double> mining_failures_;  // per training clip: evaluations it failed
  std::ofstream log_;
  std::unique_ptr<MetricsLog> metrics_;
};

}  // namespace mimicpool
