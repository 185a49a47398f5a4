#include "trainer/torch/runner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/common/seed.h"
#include "envs/common/threads.h"
#include "motion_data/motion_library.h"
#include "trainer/torch/distributed.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

constexpr size_t kRecentEpisodes = 200;

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void OnSignal(int) { Runner::StopRequested() = true; }

double MeanOf(const std::deque<double>& d) {
  if (d.empty()) return std::nan("");
  double s = 0;
  for (double v : d) s += v;
  return s / d.size();
}

}  // namespace

std::atomic<bool>& Runner::StopRequested() {
  static std::atomic<bool> stop{false};
  return stop;
}

Runner::Runner(RunSetup setup, std::string run_dir) : setup_(std::move(setup)), run_dir_(std::move(run_dir)) {
  const TrainConfig& tc = setup_.train;
  task_ = MakeTask(setup_.config, setup_.task_options);
  info_ = InfoSlots::Of(task_->spec());
  // The teacher is built before the seed is set: its initialisation draws from torch's generator.
  if (!tc.distill.teacher.empty()) distill_ = LoadDistillation(tc.distill, *task_);
  const int threads = tc.run.threads > 0 ? tc.run.threads : ConfiguredThreads();
  torch::set_num_threads(threads);
  if (tc.run.deterministic) SetBlasThreads(1);  // see SetBlasThreads: reproducible numbers first
  torch::manual_seed(tc.run.seed);
  dist_ = World();
  const int rank = dist_ ? dist_->rank() : 0;
  pool_ = MakeTaskPool(task_, tc.ppo.num_envs, threads, tc.run.seed, rank * tc.ppo.num_envs);
  model_ = MakeActorCritic(*task_, tc);
  if (dist_) {
    // One set of weights for all ranks (rank 0's), then a random stream per rank for actions and minibatches.
    torch::NoGradGuard ng;
    for (torch::Tensor p : model_->parameters()) dist_->Broadcast(p);
    for (torch::Tensor b : model_->buffers()) dist_->Broadcast(b);
    torch::manual_seed(MixSeed(tc.run.seed, static_cast<uint64_t>(rank)));
  }
  const EnvSpec& spec = task_->spec();
  actor_group_ = spec.GroupIndex(tc.run.actor_group);
  critic_group_ = spec.GroupIndex(tc.run.critic_group);
  ppo_ = std::make_unique<Ppo>(model_, tc.ppo, dist_);
  tc_symmetry_ = tc.ppo.symmetry != Symmetry::kNone;
  if (tc_symmetry_) {
    const SignedPermutation &am = spec.obs_groups[actor_group_].mirror, &cm = spec.obs_groups[critic_group_].mirror;
    if (am.empty() || cm.empty() || spec.action_mirror.empty())
      throw Error(std::string("ppo.symmetry = \"") + kSymmetryNames.Name(tc.ppo.symmetry) + "\": the " + task_->name() +
                  " task has no left-right mirror (" +
                  (spec.no_mirror_reason.empty() ? "it defines none" : spec.no_mirror_reason) + ")");
    ppo_->SetMirror(am, cm, spec.action_mirror);
    // Mirror-symmetric statistics: a mirrored normalised row is then the same signed permutation.
    model_->actor_norm->set_mirror(am);
    model_->critic_norm->set_mirror(cm);
  }
  ppo_->InitStorage(tc.ppo.steps_per_env, tc.ppo.num_envs, spec.obs_groups[actor_group_].dim,
                    spec.obs_groups[critic_group_].dim, spec.action_dim, actor_group_ == critic_group_);
  if (distill_) {
    teacher_mu_ = torch::zeros_like(ppo_->storage().mu);
    teacher_sigma_ = torch::zeros_like(ppo_->storage().mu);
  }
  pool_.pool->Reset();
}

long Runner::samples_per_iteration() const {
  return static_cast<long>(setup_.train.ppo.num_envs) * setup_.train.ppo.steps_per_env * world();
}

int Runner::world() const { return dist_ ? dist_->world() : 1; }
bool Runner::is_root() const { return !dist_ || dist_->is_root(); }

void Runner::Collect(EpisodeStats* st) {
  torch::NoGradGuard no_grad;
  const PpoConfig& pc = setup_.train.ppo;
  const BatchView v = pool_.pool->view();
  const int n = pc.num_envs;
  const int a_dim = v.obs_dim[actor_group_], c_dim = v.obs_dim[critic_group_];
  const bool shared_obs = actor_group_ == critic_group_;
  for (int t = 0; t < pc.steps_per_env; ++t) {
    // The pool's buffers are read in place (from_blob): no gather copy.
    const torch::Tensor a_obs = torch::from_blob(const_cast<float*>(v.obs[actor_group_]), {n, a_dim});
    const torch::Tensor c_obs =
        shared_obs ? a_obs : torch::from_blob(const_cast<float*>(v.obs[critic_group_]), {n, c_dim});
    if (update_normalizer_) {
      // The statistics stay fixed while an iteration collects and take in its observations at the end: one
      // all-reduce per iteration instead of one per env step (docs/benchmarks.md). A fresh normaliser takes in
      // the first batch at once, so that the first iteration is normalised too.
      const bool fresh = model_->actor_norm->count() == 0;
      model_->actor_norm->Accumulate(a_obs);
      if (!shared_obs) model_->critic_norm->Accumulate(c_obs);
      if (fresh) FoldNormalizers();
    }
    // Stored normalised with the statistics the actions were drawn with, so that the update's ratios and
    // KL compare the same inputs.
    const torch::Tensor na = model_->actor_norm->forward(a_obs);
    const torch::Tensor nc = shared_obs ? na : model_->critic_norm->forward(c_obs);
    const torch::Tensor actions = ppo_->Act(t, na, nc);
    if (distill_) LabelWithTeacher(t, v);

    pool_.pool->Step(actions.data_ptr<float>());
    env_steps_ += static_cast<long>(n) * world();

    const torch::Tensor reward = torch::from_blob(const_cast<float*>(v.reward), {n}).clone();
    const torch::Tensor term =
        torch::from_blob(const_cast<uint8_t*>(v.terminated), {n}, torch::kUInt8).to(torch::kFloat32);
    const torch::Tensor trunc =
        torch::from_blob(const_cast<uint8_t*>(v.truncated), {n}, torch::kUInt8).to(torch::kFloat32);
    st->reward_sum += reward.sum().item<double>();
    st->reward_count += n;
    ppo_->ProcessEnvStep(t, reward, term, trunc);
    for (int i = 0; i < n; ++i) {
      const float* info = v.info + static_cast<size_t>(i) * v.info_dim;
      if (!st->Add(info_, info)) continue;
      recent_lengths_.push_back(info[info_.length]);
      recent_returns_.push_back(info[info_.ret]);
      if (recent_lengths_.size() > kRecentEpisodes) {
        recent_lengths_.pop_front();
        recent_returns_.pop_front();
      }
    }
  }
  const torch::Tensor a_obs = torch::from_blob(const_cast<float*>(v.obs[actor_group_]), {n, a_dim});
  ppo_->ComputeReturns(shared_obs ? model_->actor_norm->forward(a_obs)
                                   : model_->critic_norm->forward(
                                         torch::from_blob(const_cast<float*>(v.obs[critic_group_]), {n, c_dim})));
  if (update_normalizer_) FoldNormalizers();
}

void Runner::FoldNormalizers() {
  model_->actor_norm->Fold(dist_);
  if (actor_group_ != critic_group_) model_->critic_norm->Fold(dist_);
}

double Runner::CollectOnly() {
  EpisodeStats st(info_);
  const auto t0 = std::chrono::steady_clock::now();
  Collect(&st);
  return Seconds(t0);
}

UpdateStats Runner::UpdateOnly() { return ppo_->Update(ppo_->storage()); }

void Runner::Log(const std::string& line) {
  if (!is_root()) return;
  std::printf("%s\n", line.c_str());
  std::fflush(stdout);
  if (log_) {
    log_ << line << "\n";
    log_.flush();
    if (!log_) throw Error(run_dir_ + "/train.log: write failed (disk full?)");
  }
}

bool Runner::AggregateOverRanks(EpisodeStats* st, bool stop) {
  std::vector<double> v = st->Pack();
  double len_sum = 0, ret_sum = 0;
  for (double x : recent_lengths_) len_sum += x;
  for (double x : recent_returns_) ret_sum += x;
  v.insert(v.end(), {len_sum, ret_sum, static_cast<double>(recent_lengths_.size()), stop ? 1.0 : 0.0});
  torch::Tensor t = torch::tensor(v, torch::kFloat64);
  dist_->AllReduceSum(t);
  const std::vector<double> g(t.data_ptr<double>(), t.data_ptr<double>() + t.numel());
  st->Unpack(g);
  const size_t k = g.size() - 4;
  st->recent_length = g[k + 2] > 0 ? g[k] / g[k + 2] : std::nan("");
  st->recent_return = g[k + 2] > 0 ? g[k + 1] / g[k + 2] : std::nan("");
  return g[k + 3] > 0;
}

int Runner::Run(bool resume) {
  const TrainConfig& tc = setup_.train;
  const int start = OpenRun(resume);
  const long samples = samples_per_iteration();
  LogRunStart(samples);
  run_start_ = std::chrono::steady_clock::now();
  int it = start;
  long physics_total = 0;
  if (earlier_train_s_ > 0 && tc.run.max_minutes > 0)
    Log("this run has trained " + FormatDuration(earlier_train_s_) + " of its " + FormatMetric(tc.run.max_minutes) +
        " minutes (run.max_minutes counts over resumes)");
  // A resume whose budget is spent already does nothing (a pipeline run again skips a finished step).
  bool stop = resume && BudgetSpent();
  while (it < tc.run.iterations && !stop) {
    update_normalizer_ = it < tc.network.normalizer_freeze_iterations;
    EpisodeStats st(info_);
    double collect_s = 0, learn_s = 0, lambda = std::nan("");
    const UpdateStats us = CollectAndUpdate(it, &st, &collect_s, &learn_s, &lambda);
    ++it;
    stop = StopAfterIteration(&st);
    physics_total += st.physics_resets;
    const double mined = MineIfDue(it);

    // Collective in a multi-process run: every rank reaches it at the same iterations.
    const bool save = it % tc.run.checkpoint_every == 0 || it == tc.run.iterations || stop ||
                      (tc.run.snapshot_every > 0 && it % tc.run.snapshot_every == 0);
    if (!is_root()) {
      if (save) SaveCheckpoint(it);
      continue;
    }
    const double action_std = WriteMetricsRow(it, samples, collect_s, learn_s, st, us, lambda, mined);
    LogProgress(it, start, samples, collect_s, learn_s, st, us, lambda, action_std);
    if (save) SaveCheckpoint(it);
  }
  FinishRun(stop, it, physics_total);
  return 0;
}

int Runner::OpenRun(bool resume) {
  const TrainConfig& tc = setup_.train;
  // Rank 0 owns the run directory; the other ranks of a multi-process run write nothing.
  if (is_root()) {
    fs::create_directories(run_dir_);
    if (!resume) WriteTextAtomically(run_dir_ + "/config.toml", setup_.config.Dump());
    log_.open(run_dir_ + "/train.log", std::ios::app);
  }
  int start = 0;
  if (resume) {
    start = LoadCheckpoint();
    // The resume's overrides (run.iterations=...) become the run's config only once its checkpoint has
    // loaded: a refused resume leaves the run as it was.
    if (is_root() && ReadText(run_dir_ + "/config.toml") != setup_.config.Dump())
      WriteTextAtomically(run_dir_ + "/config.toml", setup_.config.Dump());
    Log("resumed " + run_dir_ + " at iteration " + std::to_string(start));
  } else if (!tc.run.init_from.empty()) {
    InitFrom(tc.run.init_from);
  }
  if (is_root()) {
    std::vector<std::string> extra_columns;
    if (tc_symmetry_) extra_columns.push_back("symmetry_loss");
    if (model_->has_estimator()) extra_columns.push_back("estimator_loss");
    metrics_ = std::make_unique<MetricsLog>(run_dir_ + "/metrics.csv", info_, extra_columns);
    metrics_->Open(resume, start);
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  StopRequested() = false;
  return start;
}

void Runner::LogRunStart(long samples) {
  const TrainConfig& tc = setup_.train;
  const std::string processes = dist_ ? std::to_string(world()) + " processes x " : std::string();
  Log("training " + run_dir_ + ": " + processes + std::to_string(tc.ppo.num_envs) + " envs x " +
      std::to_string(tc.ppo.steps_per_env) + " steps = " + std::to_string(samples) + " samples per iteration, " +
      std::to_string(tc.run.iterations) + " iterations, actor '" + tc.run.actor_group + "' (" +
      std::to_string(task_->spec().obs_groups[actor_group_].dim) + " obs), critic '" + tc.run.critic_group +
      "', threads " + std::to_string(torch::get_num_threads()) +
      (distill_ ? std::string(", distilling (") + kDistillMethodNames.Name(tc.distill.method) + ") from " + tc.distill.teacher
               : std::string()));
}

bool Runner::BudgetSpent() const {
  const TrainConfig& tc = setup_.train;
  return tc.run.max_minutes > 0 && earlier_train_s_ + Seconds(run_start_) >= 60 * tc.run.max_minutes;
}

UpdateStats Runner::CollectAndUpdate(int it, EpisodeStats* st, double* collect_s, double* learn_s, double* lambda) {
  const auto t0 = std::chrono::steady_clock::now();
  Collect(st);
  *collect_s = Seconds(t0);
  const auto t1 = std::chrono::steady_clock::now();
  double rl_scale = 1.0;
  const ExtraLoss extra = distill_ ? DistillationLoss(it, lambda, &rl_scale) : ExtraLoss();
  const UpdateStats us = ppo_->Update(ppo_->storage(), extra, rl_scale);
  *learn_s = Seconds(t1);
  return us;
}

bool Runner::StopAfterIteration(EpisodeStats* st) {
  // A stop asked of any rank (Ctrl-C, or its time budget spent) stops every rank after this iteration,
  // with one checkpoint.
  const bool stop = StopRequested() || BudgetSpent();
  if (dist_) return AggregateOverRanks(st, stop);
  st->recent_length = MeanOf(recent_lengths_);
  st->recent_return = MeanOf(recent_returns_);
  return stop;
}

double Runner::MineIfDue(int it) {
  const TrainConfig& tc = setup_.train;
  double mined = std::nan("");
  if (tc.mining.eval_every > 0 && it % tc.mining.eval_every == 0) {
    const auto tm = std::chrono::steady_clock::now();
    mined = Mine();
    Log("mining at iteration " + std::to_string(it) + ": " + FormatMetric(mined) + " of " +
        std::to_string(task_->motions()->num_clips()) + " training clips failed; their sampling weight grows (" +
        FormatMetric(Seconds(tm)) + " s)");
  }
  return mined;
}

double Runner::WriteMetricsRow(int it, long samples, double collect_s, double learn_s, const EpisodeStats& st,
                               const UpdateStats& us, double lambda, double mined) {
  std::vector<std::string> row = {std::to_string(it), std::to_string(env_steps_),
                                  FormatMetric(samples / (collect_s + learn_s)), FormatMetric(collect_s),
                                  FormatMetric(learn_s)};
  for (std::string& c : metrics_->StatsColumns(st)) row.push_back(std::move(c));
  const double action_std = model_->Std().mean().item<double>();
  const double no_teacher = std::nan("");
  for (double v : {us.surrogate_loss, us.value_loss, us.entropy, distill_ ? us.teacher_kl : no_teacher,
                   distill_ ? us.imitation_mse : no_teacher, lambda, us.learning_rate, us.kl, action_std,
                   static_cast<double>(us.bad_updates), static_cast<double>(st.physics_resets), mined})
    row.push_back(FormatMetric(v));
  if (tc_symmetry_) row.push_back(FormatMetric(us.symmetry_loss));
  if (model_->has_estimator()) row.push_back(FormatMetric(us.estimator_loss));
  metrics_->Write(row);
  return action_std;
}

void Runner::LogProgress(int it, int start, long samples, double collect_s, double learn_s, const EpisodeStats& st,
                         const UpdateStats& us, double lambda, double action_std) {
  const TrainConfig& tc = setup_.train;
  const double elapsed = Seconds(run_start_);
  const double per_it = elapsed / (it - start);
  double eta_s = per_it * (tc.run.iterations - it);
  if (tc.run.max_minutes > 0)
    eta_s = std::max(0.0, std::min(eta_s, 60 * tc.run.max_minutes - earlier_train_s_ - elapsed));
  std::string distill_text;
  if (distill_)
    distill_text = " | teacher kl " + FormatMetric(us.teacher_kl) + " mse " + FormatMetric(us.imitation_mse) +
                   (std::isnan(lambda) ? std::string() : " lambda " + FormatMetric(lambda));
  char line[640];
  std::snprintf(line, sizeof line,
                "it %d/%d | %.0f samples/s (collect %.1fs, learn %.1fs) | reward/step %.4f | ep len %.1f ret %.3f | "
                "kl %.4f lr %.2e std %.3f%s%s | ETA %s",
                it, tc.run.iterations, samples / (collect_s + learn_s), collect_s, learn_s,
                st.reward_sum / std::max(1L, st.reward_count), st.recent_length, st.recent_return, us.kl,
                us.learning_rate, action_std, distill_text.c_str(), us.bad_updates ? " | SKIPPED bad updates" : "",
                FormatDuration(eta_s).c_str());
  Log(line);
  if (us.bad_updates)
    Log("warning: " + std::to_string(us.bad_updates) + " minibatch updates skipped (NaN/inf loss or gradient)");
}

void Runner::FinishRun(bool stop, int it, long physics_total) {
  const TrainConfig& tc = setup_.train;
  if (dist_) dist_->Barrier();  // no rank leaves (and takes the store with it) while another still works
  // Ctrl-C means "stop" again for whatever the process does next (clean's evaluation pass, for example).
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  // A stop this rank did not ask for by Ctrl-C is the time budget when the budget is spent here too (the ranks
  // start together), and otherwise a Ctrl-C another rank received.
  if (stop && it < tc.run.iterations && !StopRequested() && BudgetSpent()) {
    Log("time budget reached (run.max_minutes=" + FormatMetric(tc.run.max_minutes) + ") at iteration " +
        std::to_string(it) + ", " + std::to_string(env_steps_) + " env steps in " +
        FormatDuration(Seconds(run_start_)) + ": checkpoint saved; continue with --resume " + run_dir_);
  } else if (stop && it < tc.run.iterations) {
    Log("interrupted at iteration " + std::to_string(it) + ": checkpoint saved; continue with --resume " + run_dir_);
  } else {
    Log("done: " + std::to_string(it) + " iterations, " + std::to_string(env_steps_) + " env steps in " +
        FormatDuration(Seconds(run_start_)) + "; physics resets " + std::to_string(physics_total) + "; run " +
        run_dir_);
  }
}

}  // namespace mimicpool
