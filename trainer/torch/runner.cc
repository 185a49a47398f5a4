#include "trainer/torch/runner.h"

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/common/seed.h"
#include "envs/common/threads.h"
#include "trainer/torch/clip_player.h"
#include "trainer/torch/distributed.h"
#include "trainer/torch/export.h"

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

std::string Fmt(double v) {
  if (!std::isfinite(v)) return "nan";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

struct Runner::EpisodeStats {
  int episodes = 0, time_outs = 0;
  double length = 0, ret = 0;
  std::vector<double> terms, reasons;
  double reward_sum = 0;
  long reward_count = 0;
  double body_error_sum = 0;  // m, over the steps of the rollout (a per-step tracking measure)
  long body_error_count = 0;
  long physics_resets = 0;
  double recent_length = 0, recent_return = 0;  // means over the last episodes (of every rank)
};

std::atomic<bool>& Runner::StopRequested() {
  static std::atomic<bool> stop{false};
  return stop;
}

namespace {
RunSetup SetupFrom(Config config, const std::vector<std::string>& overrides) {
  RunSetup s{std::move(config), {}, {}};
  s.config.ApplyOverrides(overrides);
  s.task = ParseTrackingConfig(s.config);
  s.train = ParseTrainConfig(s.config);
  s.config.CheckAllUsed();
  return s;
}
}  // namespace

RunSetup LoadRunSetup(const std::string& path, const std::vector<std::string>& overrides) {
  return SetupFrom(Config::Load(ResolveDataPath(path)), overrides);
}

RunSetup RunSetupFromText(const std::string& text, const std::string& name) { return SetupFrom(Config::FromString(text, name), {}); }

ActorCritic MakeActorCritic(const TrackingShared& shared, const TrainConfig& train) {
  const int a = shared.spec.GroupIndex(train.run.actor_group), c = shared.spec.GroupIndex(train.run.critic_group);
  if (a < 0) throw Error("run.actor_group: no observation group \"" + train.run.actor_group + "\" (teacher, student)");
  if (c < 0) throw Error("run.critic_group: no observation group \"" + train.run.critic_group + "\" (teacher, student)");
  ActorCritic m(shared.spec.obs_groups[a].dim, shared.spec.obs_groups[c].dim, shared.spec.action_dim, train.network);
  m->shared_normalizer = a == c;
  return m;
}

LoadedPolicy LoadRunPolicy(const std::string& run_dir, std::shared_ptr<MotionLibrary> motions) {
  const std::string cfg = run_dir + "/config.toml";
  const std::string ckpt = run_dir + "/checkpoint.pt";
  if (!fs::exists(cfg)) throw Error(run_dir + ": not a run directory (no config.toml)");
  if (!fs::exists(ckpt)) throw Error(run_dir + ": no checkpoint.pt (the run saved none yet)");
  LoadedPolicy p{LoadRunSetup(cfg, {}), nullptr, nullptr, 0};
  p.shared = MakeTrackingShared(p.setup.task, motions, /*load_motions=*/false);
  p.model = MakeActorCritic(*p.shared, p.setup.train);
  torch::serialize::InputArchive ar;
  try {
    ar.load_from(ckpt);
    torch::serialize::InputArchive m;
    ar.read("model", m);
    p.model->load(m);
    torch::Tensor it;
    ar.read("iteration", it);
    p.iteration = static_cast<int>(it.item<int64_t>());
  } catch (const c10::Error& e) {
    throw Error(ckpt + ": cannot read the checkpoint (" + std::string(e.what_without_backtrace()).substr(0, 200) + ")");
  }
  p.model->eval();
  return p;
}

double KlLambda(const DistillConfig& d, int iteration) {
  if (d.method == "rl") return 0.0;
  const double s = std::clamp(static_cast<double>(iteration) / std::max(1, d.lambda_iterations), 0.0, 1.0);
  const double w = d.lambda_schedule == "linear" ? 1.0 - s : 0.5 * (1.0 + std::cos(M_PI * s));
  return d.lambda_end + (d.lambda_start - d.lambda_end) * w;
}

std::unique_ptr<Distillation> LoadDistillation(const RunSetup& student) {
  const DistillConfig& dc = student.train.distill;
  auto d = std::make_unique<Distillation>();
  d->config = dc;
  LoadedPolicy teacher = LoadRunPolicy(dc.teacher);
  d->teacher = teacher.model;
  const std::string& group = teacher.setup.train.run.actor_group;
  d->teacher_group = teacher.shared->spec.GroupIndex(group);
  // The teacher reads its group from the student's envs: the two task configs must agree on it.
  const auto robot = Robot::Load(student.task.robot);
  const int student_dim =
      MakeObsLayout(student.task, static_cast<int>(robot->key_points().size()), DrObservationDim(robot->num_joints()))
          .group(group)
          .dim;
  const int teacher_dim = teacher.shared->spec.obs_groups[d->teacher_group].dim;
  if (student_dim != teacher_dim)
    throw Error("distill: the teacher in " + dc.teacher + " reads " + std::to_string(teacher_dim) + " '" + group +
                "' observations, the student's task gives " + std::to_string(student_dim) +
                " (use the teacher's [observations] settings in the student config)");
  if (teacher.shared->spec.action_dim != robot->num_joints())
    throw Error("distill: the teacher in " + dc.teacher + " acts on " + std::to_string(teacher.shared->spec.action_dim) +
                " joints, the student's robot has " + std::to_string(robot->num_joints()));
  return d;
}

Runner::Runner(RunSetup setup, std::string run_dir) : setup_(std::move(setup)), run_dir_(std::move(run_dir)) {
  const TrainConfig& tc = setup_.train;
  if (!tc.distill.teacher.empty()) distill_ = LoadDistillation(setup_);
  const int threads = tc.run.threads > 0 ? tc.run.threads : ConfiguredThreads();
  torch::set_num_threads(threads);
  if (tc.run.deterministic) SetBlasThreads(1);  // see SetBlasThreads: reproducible numbers first
  torch::manual_seed(tc.run.seed);
  dist_ = World();
  const int rank = dist_ ? dist_->rank() : 0;
  shared_ = MakeTrackingShared(setup_.task);
  pool_ = MakeTrackingPool(shared_, tc.ppo.num_envs, threads, tc.run.seed, rank * tc.ppo.num_envs);
  model_ = MakeActorCritic(*shared_, tc);
  if (dist_) {
    // One set of weights for all ranks (rank 0's), then a random stream per rank for actions and minibatches.
    torch::NoGradGuard ng;
    for (torch::Tensor p : model_->parameters()) dist_->Broadcast(p);
    for (torch::Tensor b : model_->buffers()) dist_->Broadcast(b);
    torch::manual_seed(MixSeed(tc.run.seed, static_cast<uint64_t>(rank)));
  }
  actor_group_ = shared_->spec.GroupIndex(tc.run.actor_group);
  critic_group_ = shared_->spec.GroupIndex(tc.run.critic_group);
  ppo_ = std::make_unique<Ppo>(model_, tc.ppo, dist_);
  storage_ = std::make_unique<RolloutStorage>(tc.ppo.steps_per_env, tc.ppo.num_envs, shared_->spec.obs_groups[actor_group_].dim,
                                              shared_->spec.obs_groups[critic_group_].dim, shared_->spec.action_dim,
                                              actor_group_ == critic_group_);
  if (distill_) {
    teacher_mu_ = torch::zeros_like(storage_->mu);
    teacher_sigma_ = torch::zeros_like(storage_->mu);
  }
  pool_->Reset();
}

long Runner::samples_per_iteration() const {
  return static_cast<long>(setup_.train.ppo.num_envs) * setup_.train.ppo.steps_per_env * world();
}

int Runner::world() const { return dist_ ? dist_->world() : 1; }
bool Runner::is_root() const { return !dist_ || dist_->is_root(); }

void Runner::Collect(EpisodeStats* st) {
  torch::NoGradGuard no_grad;
  const PpoConfig& pc = setup_.train.ppo;
  const BatchView v = pool_->view();
  const int n = pc.num_envs;
  const int a_dim = v.obs_dim[actor_group_], c_dim = v.obs_dim[critic_group_];
  const bool shared_obs = actor_group_ == critic_group_;
  st->terms.assign(kNumRewardTerms, 0.0);
  st->reasons.assign(kNumTerminationReasons, 0.0);
  const TrackingShared& sh = *shared_;
  for (int t = 0; t < pc.steps_per_env; ++t) {
    // The pool's buffers are read in place (from_blob): no gather copy.
    const torch::Tensor a_obs = torch::from_blob(const_cast<float*>(v.obs[actor_group_]), {n, a_dim});
    const torch::Tensor c_obs = shared_obs ? a_obs : torch::from_blob(const_cast<float*>(v.obs[critic_group_]), {n, c_dim});
    if (update_normalizer_) {
      model_->actor_norm->Update(a_obs, dist_);
      if (!shared_obs) model_->critic_norm->Update(c_obs, dist_);
    }
    // Stored normalised with the statistics the actions were drawn with, so that the update's ratios and
    // KL compare the same inputs.
    const torch::Tensor na = model_->actor_norm->forward(a_obs);
    const torch::Tensor nc = shared_obs ? na : model_->critic_norm->forward(c_obs);
    storage_->actor_obs[t].copy_(na);
    if (!shared_obs) storage_->critic_obs[t].copy_(nc);
    const torch::Tensor mean = model_->ActionMean(na);
    const torch::Tensor std = model_->Std().expand_as(mean);
    const torch::Tensor actions = (mean + std * torch::randn_like(mean)).contiguous();
    const torch::Tensor value = model_->Value(nc);
    storage_->actions[t].copy_(actions);
    storage_->mu[t].copy_(mean);
    storage_->sigma[t].copy_(std);
    storage_->log_probs[t].copy_(model_->LogProb(mean, actions));
    storage_->values[t].copy_(value);
    if (distill_) {
      const int g = distill_->teacher_group;
      const torch::Tensor t_obs = torch::from_blob(const_cast<float*>(v.obs[g]), {n, v.obs_dim[g]});
      teacher_mu_[t].copy_(distill_->teacher->ActionMean(distill_->teacher->actor_norm->forward(t_obs)));
      teacher_sigma_[t].copy_(distill_->teacher->Std().expand({n, shared_->spec.action_dim}));
    }

    pool_->Step(actions.data_ptr<float>());
    env_steps_ += static_cast<long>(n) * world();

    const torch::Tensor reward = torch::from_blob(const_cast<float*>(v.reward), {n}).clone();
    const torch::Tensor term = torch::from_blob(const_cast<uint8_t*>(v.terminated), {n}, torch::kUInt8).to(torch::kFloat32);
    const torch::Tensor trunc = torch::from_blob(const_cast<uint8_t*>(v.truncated), {n}, torch::kUInt8).to(torch::kFloat32);
    st->reward_sum += reward.sum().item<double>();
    st->reward_count += n;
    // Time-outs are bootstrapped with the value of the state before the step (the terminal observation
    // is replaced by the reset); terminations are not.
    storage_->rewards[t].copy_(reward + pc.gamma * value * trunc);
    storage_->dones[t].copy_(torch::clamp(term + trunc, 0, 1));
    for (int i = 0; i < n; ++i) {
      const float* info = v.info + static_cast<size_t>(i) * v.info_dim;
      st->physics_resets += info[sh.info_physics] > 0;
      if (info[sh.info_physics] == 0) {
        st->body_error_sum += info[sh.info_body_error];
        ++st->body_error_count;
      }
      if (info[sh.info_done] == 0) continue;
      ++st->episodes;
      st->time_outs += info[sh.info_time_out] > 0;
      st->length += info[sh.info_length];
      st->ret += info[sh.info_return];
      for (int k = 0; k < kNumRewardTerms; ++k) st->terms[k] += info[sh.info_rew0 + k];
      for (int k = 0; k < kNumTerminationReasons; ++k) st->reasons[k] += info[sh.info_term0 + k];
      recent_lengths_.push_back(info[sh.info_length]);
      recent_returns_.push_back(info[sh.info_return]);
      if (recent_lengths_.size() > kRecentEpisodes) {
        recent_lengths_.pop_front();
        recent_returns_.pop_front();
      }
    }
  }
  const torch::Tensor a_obs = torch::from_blob(const_cast<float*>(v.obs[actor_group_]), {n, a_dim});
  const torch::Tensor last = model_->Value(
      shared_obs ? model_->actor_norm->forward(a_obs)
                 : model_->critic_norm->forward(torch::from_blob(const_cast<float*>(v.obs[critic_group_]), {n, c_dim})));
  ComputeGae(storage_->rewards, storage_->values, storage_->dones, last, pc.gamma, pc.lam, &storage_->returns,
             &storage_->advantages);
}

double Runner::CollectOnly() {
  EpisodeStats st;
  const auto t0 = std::chrono::steady_clock::now();
  Collect(&st);
  return Seconds(t0);
}

UpdateStats Runner::UpdateOnly() { return ppo_->Update(*storage_); }

int Runner::Mine() {
  const TrainConfig& tc = setup_.train;
  if (!mining_shared_) {
    mining_shared_ = MakeTrackingShared(
        EvalTaskConfig(setup_.config.Dump(), run_dir_, setup_.task.datasets, setup_.task.splits, /*dr=*/false));
    if (mining_shared_->motions->num_clips() != shared_->motions->num_clips())
      throw Error("mining: the evaluation library has a different number of clips");
  }
  const int clips = shared_->motions->num_clips();
  // Each rank plays every world()-th clip; the verdicts are summed over ranks.
  std::vector<int> mine;
  for (int c = dist_ ? dist_->rank() : 0; c < clips; c += world()) mine.push_back(c);
  torch::jit::Module module = BuildPolicyModule(model_);
  const std::vector<ClipResult> results =
      PlayClips(module, tc.run.actor_group, mining_shared_, mine, tc.mining.num_envs,
                tc.run.threads > 0 ? tc.run.threads : ConfiguredThreads());
  torch::Tensor failed_now = torch::zeros({clips}, torch::kFloat64);
  for (const ClipResult& r : results)
    if (r.sums.failed > 0) failed_now[r.clip] = 1.0;
  if (dist_) dist_->AllReduceSum(failed_now);
  mining_failures_.resize(clips, 0.0);
  int failed = 0;
  for (int c = 0; c < clips; ++c)
    if (failed_now[c].item<double>() > 0) {
      mining_failures_[c] += 1;
      ++failed;
    }
  ApplyMiningBoost();
  return failed;
}

void Runner::ApplyMiningBoost() {
  std::vector<double> boost(mining_failures_.size());
  for (size_t c = 0; c < boost.size(); ++c) boost[c] = 1.0 + setup_.train.mining.boost_per_failure * mining_failures_[c];
  shared_->motions->set_sampling_boost(boost);
}

void Runner::Log(const std::string& line) {
  if (!is_root()) return;
  std::printf("%s\n", line.c_str());
  std::fflush(stdout);
  if (log_) {
    log_ << line << "\n";
    log_.flush();
  }
}

void Runner::WriteMetricsHeader(bool resume, int iteration) {
  const std::string path = run_dir_ + "/metrics.csv";
  std::vector<std::string> header = {"iteration", "env_steps", "samples_per_s", "collect_s", "learn_s", "mean_reward",
                                     "mean_body_error_m", "episodes", "mean_episode_length", "mean_episode_return"};
  for (int k = 0; k < kNumRewardTerms; ++k) header.push_back(std::string("rew/") + RewardTermName(k));
  header.push_back("term/time_out");
  for (int k = 0; k < kNumTerminationReasons; ++k) header.push_back(std::string("term/") + TerminationName(k));
  for (const char* h : {"surrogate_loss", "value_loss", "entropy", "teacher_kl", "imitation_mse", "kl_lambda", "learning_rate", "kl",
                        "action_std", "bad_updates", "physics_resets", "mining_failed_clips"})
    header.push_back(h);
  std::string head;
  for (size_t i = 0; i < header.size(); ++i) head += (i ? "," : "") + header[i];
  if (resume && fs::exists(path)) {
    // Keep the rows up to the checkpoint: rows written after it are recomputed identically.
    std::istringstream in(ReadText(path));
    std::string line, kept;
    std::getline(in, line);
    if (line != head) throw Error(path + ": columns differ from this version's; cannot resume into it");
    kept = line + "\n";
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      char* end = nullptr;
      const long row_iteration = std::strtol(line.c_str(), &end, 10);
      if (end == line.c_str() || *end != ',') throw Error(path + ": damaged row '" + line.substr(0, 40) + "'");
      if (row_iteration <= iteration) kept += line + "\n";
    }
    WriteTextAtomically(path, kept);
    metrics_.open(path, std::ios::app);
  } else {
    metrics_.open(path, std::ios::trunc);
    metrics_ << head << "\n";
  }
  if (!metrics_) throw Error(path + ": cannot open for writing");
}

bool Runner::AggregateOverRanks(EpisodeStats* st, bool stop) {
  std::vector<double> v = {static_cast<double>(st->episodes), static_cast<double>(st->time_outs), st->length, st->ret,
                           st->reward_sum, static_cast<double>(st->reward_count), static_cast<double>(st->physics_resets),
                           st->body_error_sum, static_cast<double>(st->body_error_count)};
  v.insert(v.end(), st->terms.begin(), st->terms.end());
  v.insert(v.end(), st->reasons.begin(), st->reasons.end());
  double len_sum = 0, ret_sum = 0;
  for (double x : recent_lengths_) len_sum += x;
  for (double x : recent_returns_) ret_sum += x;
  v.insert(v.end(), {len_sum, ret_sum, static_cast<double>(recent_lengths_.size()), stop ? 1.0 : 0.0});
  torch::Tensor t = torch::tensor(v, torch::kFloat64);
  dist_->AllReduceSum(t);
  const double* g = t.data_ptr<double>();
  st->episodes = static_cast<int>(g[0]);
  st->time_outs = static_cast<int>(g[1]);
  st->length = g[2];
  st->ret = g[3];
  st->reward_sum = g[4];
  st->reward_count = static_cast<long>(g[5]);
  st->physics_resets = static_cast<long>(g[6]);
  st->body_error_sum = g[7];
  st->body_error_count = static_cast<long>(g[8]);
  size_t k = 9;
  for (double& x : st->terms) x = g[k++];
  for (double& x : st->reasons) x = g[k++];
  st->recent_length = g[k + 2] > 0 ? g[k] / g[k + 2] : std::nan("");
  st->recent_return = g[k + 2] > 0 ? g[k + 1] / g[k + 2] : std::nan("");
  return g[k + 3] > 0;
}

int Runner::Run(bool resume) {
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
    Log("resumed " + run_dir_ + " at iteration " + std::to_string(start));
  }
  if (is_root()) WriteMetricsHeader(resume, start);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  StopRequested() = false;

  const long samples = samples_per_iteration();
  const std::string processes =
      dist_ ? std::to_string(world()) + " processes x " : std::string();
  Log("training " + run_dir_ + ": " + processes + std::to_string(tc.ppo.num_envs) + " envs x " +
      std::to_string(tc.ppo.steps_per_env) + " steps = " + std::to_string(samples) + " samples per iteration, " + std::to_string(tc.run.iterations) +
      " iterations, actor '" + tc.run.actor_group + "' (" + std::to_string(shared_->spec.obs_groups[actor_group_].dim) +
      " obs), critic '" + tc.run.critic_group + "', threads " + std::to_string(torch::get_num_threads()) +
      (distill_ ? ", distilling (" + tc.distill.method + ") from " + tc.distill.teacher : std::string()));
  const auto run_start = std::chrono::steady_clock::now();
  int it = start;
  long physics_total = 0;
  bool stop = false;
  while (it < tc.run.iterations && !stop) {
    update_normalizer_ = it < tc.network.normalizer_freeze_iterations;
    EpisodeStats st;
    const auto t0 = std::chrono::steady_clock::now();
    Collect(&st);
    const double collect_s = Seconds(t0);
    const auto t1 = std::chrono::steady_clock::now();
    ExtraLoss extra;
    double lambda = std::nan("");
    double rl_scale = 1.0;
    if (distill_) {
      const DistillConfig& dc = distill_->config;
      if (dc.method != "dagger") lambda = KlLambda(dc, it);
      const int64_t local = static_cast<int64_t>(storage_->steps) * storage_->envs;  // this rank's samples
      const torch::Tensor tmu = teacher_mu_.reshape({local, -1}), tsig = teacher_sigma_.reshape({local, -1});
      const bool dagger = dc.method == "dagger";
      if (dagger) rl_scale = 0.0;
      // Both measures are logged for every method; the loss is the method's.
      extra = [tmu, tsig, lambda, dagger](const torch::Tensor& idx, const torch::Tensor& mean, const torch::Tensor& std) {
        const torch::Tensor t_mu = tmu.index_select(0, idx), t_sig = tsig.index_select(0, idx);
        const torch::Tensor kl = GaussianKl(mean, std, t_mu, t_sig).mean();
        const torch::Tensor mse = (mean - t_mu).pow(2).mean();
        ExtraTerms e;
        e.teacher_kl = kl.item<double>();
        e.imitation_mse = mse.item<double>();
        // DAgger regresses the teacher's mean action; the std follows the teacher's too (nothing else would
        // move it without the PPO loss, and the student collects with it).
        e.loss = dagger ? mse + (std.log() - t_sig.log()).pow(2).mean() : lambda * kl;
        return e;
      };
    }
    const UpdateStats us = ppo_->Update(*storage_, extra, rl_scale);
    const double learn_s = Seconds(t1);
    ++it;
    ++iteration_;
    // A stop asked of any rank stops every rank after this iteration, with one checkpoint.
    stop = StopRequested();
    if (dist_) {
      stop = AggregateOverRanks(&st, stop);
    } else {
      st.recent_length = MeanOf(recent_lengths_);
      st.recent_return = MeanOf(recent_returns_);
    }
    physics_total += st.physics_resets;
    double mined = std::nan("");
    if (tc.mining.eval_every > 0 && it % tc.mining.eval_every == 0) {
      const auto tm = std::chrono::steady_clock::now();
      mined = Mine();
      Log("mining at iteration " + std::to_string(it) + ": " + Fmt(mined) + " of " +
          std::to_string(shared_->motions->num_clips()) + " training clips failed; their sampling weight grows (" +
          Fmt(Seconds(tm)) + " s)");
    }

    // Collective in a multi-process run: every rank reaches it at the same iterations.
    const bool save = it % tc.run.checkpoint_every == 0 || it == tc.run.iterations || stop;
    if (!is_root()) {
      if (save) SaveCheckpoint(it);
      continue;
    }
    // Metrics row.
    const double eps = std::max(1, st.episodes);
    std::vector<std::string> row = {std::to_string(it), std::to_string(env_steps_), Fmt(samples / (collect_s + learn_s)),
                                    Fmt(collect_s), Fmt(learn_s), Fmt(st.reward_sum / std::max(1L, st.reward_count)),
                                    Fmt(st.body_error_count ? st.body_error_sum / st.body_error_count : std::nan("")),
                                    std::to_string(st.episodes), Fmt(st.recent_length), Fmt(st.recent_return)};
    for (int k = 0; k < kNumRewardTerms; ++k) row.push_back(Fmt(st.episodes ? st.terms[k] / eps : std::nan("")));
    row.push_back(Fmt(st.episodes ? st.time_outs / eps : std::nan("")));
    for (int k = 0; k < kNumTerminationReasons; ++k) row.push_back(Fmt(st.episodes ? st.reasons[k] / eps : std::nan("")));
    const double action_std = model_->Std().mean().item<double>();
    const double no_teacher = std::nan("");
    for (double v : {us.surrogate_loss, us.value_loss, us.entropy, distill_ ? us.teacher_kl : no_teacher,
                     distill_ ? us.imitation_mse : no_teacher, lambda, us.learning_rate, us.kl,
                     action_std, static_cast<double>(us.bad_updates), static_cast<double>(st.physics_resets), mined})
      row.push_back(Fmt(v));
    for (size_t i = 0; i < row.size(); ++i) metrics_ << (i ? "," : "") << row[i];
    metrics_ << "\n";
    metrics_.flush();

    const double elapsed = Seconds(run_start);
    const double per_it = elapsed / (it - start);
    std::string distill_text;
    if (distill_)
      distill_text = " | teacher kl " + Fmt(us.teacher_kl) + " mse " + Fmt(us.imitation_mse) +
                     (std::isnan(lambda) ? std::string() : " lambda " + Fmt(lambda));
    char line[640];
    std::snprintf(line, sizeof line,
                  "it %d/%d | %.0f samples/s (collect %.1fs, learn %.1fs) | reward/step %.4f | ep len %.1f ret %.3f | "
                  "kl %.4f lr %.2e std %.3f%s%s | ETA %s",
                  it, tc.run.iterations, samples / (collect_s + learn_s), collect_s, learn_s,
                  st.reward_sum / std::max(1L, st.reward_count), st.recent_length, st.recent_return, us.kl,
                  us.learning_rate, action_std, distill_text.c_str(), us.bad_updates ? " | SKIPPED bad updates" : "",
                  FormatDuration(per_it * (tc.run.iterations - it)).c_str());
    Log(line);
    if (us.bad_updates) Log("warning: " + std::to_string(us.bad_updates) + " minibatch updates skipped (NaN/inf loss or gradient)");
    if (save) SaveCheckpoint(it);
  }
  if (dist_) dist_->Barrier();  // no rank leaves (and takes the store with it) while another still works
  // Ctrl-C means "stop" again for whatever the process does next (clean's evaluation pass, for example).
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  if (stop && it < tc.run.iterations) {
    Log("interrupted at iteration " + std::to_string(it) + ": checkpoint saved; continue with --resume " + run_dir_);
  } else {
    Log("done: " + std::to_string(it) + " iterations, " + std::to_string(env_steps_) + " env steps in " +
        FormatDuration(Seconds(run_start)) + "; physics resets " + std::to_string(physics_total) + "; run " + run_dir_);
  }
  return 0;
}

}  // namespace mimicpool
