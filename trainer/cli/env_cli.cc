#include "trainer/cli/env_cli.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <string>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/common/random.h"
#include "envs/common/threads.h"
#include "envs/robot/physics_bench.h"
#include "envs/tasks/task.h"
#include "trainer/torch/policy_driver.h"

namespace mimicpool {
namespace {

struct TaskArgs {
  std::string config = kDefaultTaskConfig;
  std::vector<std::string> overrides;
  std::vector<std::string> motions;
  void Add(CLI::App* cmd) {
    cmd->add_option("--task", config, "task config (TOML)")->capture_default_str();
    cmd->add_option("--set", overrides, "override a config value, e.g. --set rewards.key_body=1.5 (repeatable)");
    cmd->add_option("--motions", motions, "motion datasets (.h5), instead of the config's motion.datasets");
  }
  // The task of the config; `load_motions` = false reads no dataset.
  std::shared_ptr<Task> Load(bool load_motions) const {
    Config c = Config::Load(ResolveDataPath(config));
    c.ApplyOverrides(overrides);
    TaskOptions o;
    o.load_motions = load_motions;
    if (!motions.empty()) o.datasets = motions;
    std::shared_ptr<Task> task = MakeTask(c, o);
    // A task file may also hold the trainer's settings (configs/tasks/teacher_*.toml).
    c.CheckAllUsed({"ppo", "network", "run", "distill", "mining"});
    return task;
  }
};

int RunLayout(const TaskArgs& a) {
  const std::shared_ptr<Task> task = a.Load(false);
  std::printf("observation layout of %s (all values float32, one row per env)\n\n%s", a.config.c_str(),
              task->layout().ToText().c_str());
  std::printf("%s\n", task->ActionText().c_str());
  return 0;
}

struct BenchArgs {
  TaskArgs task;
  int envs = 64;
  int threads = 0;
  int steps = 500;
  bool random_actions = false;
  std::string policy;  // a trained policy drives the envs (its training task, state distribution and DR)
};

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Which geom pairs touch, over the sampled steps of a policy's rollouts: what collision filtering may drop.
class ContactCensus {
 public:
  void Sample(const mjModel* m, const mjData* d) {
    ++samples_;
    contacts_ += d->ncon;
    rows_ += d->nefc;
    iterations_ += d->solver_iter;
    for (int c = 0; c < d->ncon; ++c) {
      int g1 = d->contact[c].geom1, g2 = d->contact[c].geom2;
      if (g1 > g2) std::swap(g1, g2);
      ++pairs_[{g1, g2}];
    }
    model_ = m;
  }
  void Print() const {
    if (!samples_) return;
    std::printf(
        "\ncontacts over %ld sampled env-steps (the last substep of each): %.2f contacts, %.1f constraint rows, "
        "%.2f solver iterations per substep\n| geom pair | contacts per env-step | share of all contacts |\n"
        "|---|---|---|\n",
        samples_, double(contacts_) / samples_, double(rows_) / samples_, double(iterations_) / samples_);
    std::vector<std::pair<long, std::pair<int, int>>> sorted;
    for (const auto& [pair, count] : pairs_) sorted.push_back({count, pair});
    std::sort(sorted.rbegin(), sorted.rend());
    for (const auto& [count, pair] : sorted) {
      const char* n1 = mj_id2name(model_, mjOBJ_GEOM, pair.first);
      const char* n2 = mj_id2name(model_, mjOBJ_GEOM, pair.second);
      std::printf("| %s - %s | %.3f | %.1f%% |\n", n1 ? n1 : "?", n2 ? n2 : "?", double(count) / samples_,
                  100.0 * count / std::max(1L, contacts_));
    }
  }

 private:
  const mjModel* model_ = nullptr;
  long samples_ = 0, contacts_ = 0, rows_ = 0, iterations_ = 0;
  std::map<std::pair<int, int>, long> pairs_;
};

void PrintTimeShares(const TaskPool& tp, const std::vector<StepTimes>& t0s, int envs, int steps, int threads) {
  StepTimes sum;
  long resets = 0;
  for (int i = 0; i < envs; ++i) {
    const TaskEnv& env = *tp.envs[i];
    sum.physics += env.times().physics - t0s[i].physics;
    sum.observations += env.times().observations - t0s[i].observations;
    sum.rewards += env.times().rewards - t0s[i].rewards;
    sum.resets += env.times().resets - t0s[i].resets;
    sum.mj_step += env.times().mj_step - t0s[i].mj_step;
    resets += env.physics_resets();
  }
  const double total = sum.physics + sum.observations + sum.rewards + sum.resets;
  std::printf(
      "\nwhere the time goes (%d threads, share of env time): physics %.1f%%, observations %.1f%%, "
      "rewards+terminations %.1f%%, resets %.1f%%; %.1f us per env-step in total\n",
      threads, 100 * sum.physics / total, 100 * sum.observations / total, 100 * sum.rewards / total,
      100 * sum.resets / total, 1e6 * total / (static_cast<double>(envs) * steps));
  std::printf(
      "MuJoCo's mj_step itself: %.1f%% of env time, so the task (PD control, observations, rewards, DR, "
      "resets) adds %.1f%% on top of MuJoCo (in-task efficiency %.2f)\n",
      100 * sum.mj_step / total, 100 * (total - sum.mj_step) / sum.mj_step, sum.mj_step / total);
  std::printf("physics resets (blow-ups): %ld\n", resets);
}

int RunBench(const BenchArgs& a) {
  PolicyDriver driver;
  if (!a.policy.empty()) driver = LoadPolicyDriver(a.policy, a.task.motions, a.task.overrides);
  const std::shared_ptr<Task> task = driver.task ? driver.task : a.task.Load(true);
  task->set_time_parts(true);
  const RobotConfig& rc = task->robot().config();
  const int max_threads = a.threads > 0 ? a.threads : ConfiguredThreads();
  const int nj = task->robot().num_joints();
  const char* actions_kind = driver.act ? "the policy's" : a.random_actions ? "random" : "zero";
  std::printf("env bench: %d envs, %d steps per measurement, %s actions, DR %s, %d substeps of %.4f s per step\n",
              a.envs, a.steps, actions_kind, task->copies_model() ? "on (model)" : "off/partial", rc.decimation,
              rc.timestep);
  if (driver.act) std::printf("(env-steps/s count the pool's step only, not the policy's forward pass)\n");
  std::printf("\n| threads | env-steps/s | raw physics steps/s / substeps | efficiency | vs 1 thread |\n");
  std::printf("|---|---|---|---|---|\n");
  double one = 0;
  for (int t = 1; t <= max_threads; ++t) {
    TaskPool tp = MakeTaskPool(task, a.envs, t, 1);
    EnvPool* pool = tp.pool.get();
    const BatchView view = pool->view();
    pool->Reset();
    std::vector<float> actions(static_cast<size_t>(a.envs) * nj, 0.f);
    std::mt19937_64 rng(3);
    auto next_actions = [&] {
      if (driver.act)
        driver.act(view, actions.data());
      else if (a.random_actions)
        for (float& x : actions) x = static_cast<float>(2 * Uniform01(rng) - 1);
    };
    for (int s = 0; s < 20; ++s) {  // warm-up
      next_actions();
      pool->Step(actions.data());
    }
    std::vector<StepTimes> t0s(a.envs);
    for (int i = 0; i < a.envs; ++i) t0s[i] = tp.envs[i]->times();
    const bool census = t == max_threads && driver.act;
    ContactCensus contacts;
    double wall = 0;
    for (int s = 0; s < a.steps; ++s) {
      next_actions();
      const auto start = std::chrono::steady_clock::now();
      pool->Step(actions.data());
      wall += Seconds(start);
      if (census)
        for (int i = 0; i < a.envs; ++i)
          if (tp.envs[i]->data()) contacts.Sample(tp.envs[i]->model() ? tp.envs[i]->model() : task->robot().model(),
                                                  tp.envs[i]->data());
    }
    const double rate = static_cast<double>(a.envs) * a.steps / wall;
    // Raw physics of the same model on the same number of threads, in the same run.
    const auto phys = BenchPhysics(task->robot(), t, 1.0);
    const double raw = phys.back().steps_per_second / rc.decimation;
    if (t == 1) one = rate;
    std::printf("| %d | %.0f | %.0f | %.2f | %.2fx |\n", t, rate, raw, rate / raw, rate / one);
    if (t == max_threads) {
      PrintTimeShares(tp, t0s, a.envs, a.steps, t);
      std::printf(
          "(the raw rate above is a robot standing still with its pelvis held; a tracking robot in motion costs "
          "MuJoCo more per step: more solver work and contacts)\n");
      const mjModel* model = task->robot().model();
      const size_t model_bytes = task->copies_model() ? static_cast<size_t>(mj_sizeModel(model)) : 0;
      std::printf("memory per env: mjData %.0f KB + own mjModel copy %.0f KB = %.2f MB\n",
                  DataBytes(model) / 1024.0, model_bytes / 1024.0, (DataBytes(model) + model_bytes) / 1048576.0);
      contacts.Print();
    }
  }
  return 0;
}

struct SoakArgs {
  TaskArgs task;
  int envs = 64;
  double minutes = 1;
  uint64_t seed = 1;
  double max_growth_mb = 32;
};

// Resident memory of this process (MB), from /proc/self/status; 0 where there is none.
double ResidentMb() {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
}

// Hours of hostile actions over every DR term: each env switches every 1-3 s between uniform random
// actions, saturating ones (+-50 x the action scale: PD targets far past the joint limits, so the torque
// limits bind) and bang-bang chatter (sign flips every step). Checks every buffer for NaN/inf after every
// step, counts the physics resets (blow-ups the envs caught and reset), and samples resident memory: after
// a warm-up minute it must not grow by more than --max-growth-mb. Exit status 1 on any NaN or growth.
int RunSoak(const SoakArgs& a) {
  const std::shared_ptr<Task> task = a.task.Load(true);
  TaskPool tp = MakeTaskPool(task, a.envs, ConfiguredThreads(), a.seed);
  EnvPool* pool = tp.pool.get();
  pool->Reset();
  const int nj = task->robot().num_joints();
  const int steps_per_s = static_cast<int>(std::lround(1.0 / task->robot().config().control_dt()));
  std::mt19937_64 rng(a.seed);
  std::vector<int> mode(a.envs, 0), until(a.envs, 0);
  std::vector<float> actions(static_cast<size_t>(a.envs) * nj, 0.f);
  const BatchView v = pool->view();
  const double seconds = a.minutes * 60;
  std::printf("env soak: %d envs on %d threads for %.1f min, seed %llu, the DR terms of %s with %zu overrides\n",
              a.envs, pool->num_threads(), a.minutes, static_cast<unsigned long long>(a.seed), a.task.config.c_str(),
              a.task.overrides.size());
  Progress progress("soak", static_cast<int64_t>(seconds), "s");
  const auto start = std::chrono::steady_clock::now();
  long steps = 0, episodes = 0, non_finite = 0;
  double rss_base = 0, rss_max = 0, rss = ResidentMb(), warm_s = std::min(60.0, seconds / 4);
  for (double t = 0; t < seconds; t = Seconds(start)) {
    for (int e = 0; e < a.envs; ++e) {
      if (steps >= until[e]) {
        mode[e] = static_cast<int>(rng() % 3);
        until[e] = static_cast<int>(steps + steps_per_s * UniformRange(rng, 1.0, 3.0));
      }
      float* row = actions.data() + static_cast<size_t>(e) * nj;
      for (int j = 0; j < nj; ++j)
        row[j] = mode[e] == 0   ? static_cast<float>(UniformRange(rng, -1, 1))
                 : mode[e] == 1 ? (rng() & 1 ? 50.f : -50.f)
                                : ((steps + j) & 1 ? 1.f : -1.f);
    }
    pool->Step(actions.data());
    ++steps;
    auto scan = [&](const float* p, size_t n) {
      for (size_t i = 0; i < n; ++i) non_finite += !std::isfinite(p[i]);
    };
    for (size_t g = 0; g < v.obs.size(); ++g) scan(v.obs[g], static_cast<size_t>(a.envs) * v.obs_dim[g]);
    scan(v.reward, a.envs);
    scan(v.info, static_cast<size_t>(a.envs) * v.info_dim);
    for (int e = 0; e < a.envs; ++e) episodes += v.terminated[e] || v.truncated[e];
    if (non_finite) break;
    if (steps % 50 == 0) {
      rss = ResidentMb();
      if (t >= warm_s && rss_base == 0) rss_base = rss;
      rss_max = std::max(rss_max, rss);
      progress.Update(static_cast<int64_t>(t));
    }
  }
  progress.Finish();
  long resets = 0;
  for (int e = 0; e < a.envs; ++e) resets += tp.envs[e]->physics_resets();
  const double wall = Seconds(start);
  const double growth = rss_base > 0 ? rss - rss_base : 0;
  char per_reset[64] = "";
  if (resets) std::snprintf(per_reset, sizeof per_reset, " (1 per %.3g env-steps)", double(steps) * a.envs / resets);
  std::printf(
      "soak: %ld steps x %d envs = %.3g env-steps in %.0f s (%.0f env-steps/s), %ld episodes, %ld physics resets%s, "
      "%ld non-finite values in the buffers\n",
      steps, a.envs, static_cast<double>(steps) * a.envs, wall, steps * a.envs / wall, episodes, resets, per_reset,
      non_finite);
  std::printf(
      "soak: resident memory %.1f MB after the warm-up, %.1f MB at the end (growth %+.1f MB, limit %.0f), peak %.1f "
      "MB\n",
      rss_base, rss, growth, a.max_growth_mb, rss_max);
  if (non_finite) std::fprintf(stderr, "soak: FAILED: a buffer held NaN or inf after step %ld\n", steps);
  if (growth > a.max_growth_mb)
    std::fprintf(stderr, "soak: FAILED: resident memory grew by %.1f MB after the warm-up (limit %.0f MB)\n", growth,
                 a.max_growth_mb);
  return non_finite || growth > a.max_growth_mb ? 1 : 0;
}

}  // namespace

void AddEnvCommands(CLI::App& app, CLI::App& bench, Commands& commands) {
  CLI::App* env = app.add_subcommand("env", "the task's environment (the task named by the config's [task] name)");
  env->require_subcommand(1);
  auto layout = std::make_shared<TaskArgs>();
  CLI::App* c = env->add_subcommand("layout", "print every observation group's terms with offsets and sizes");
  layout->Add(c);
  commands.push_back({c, [layout] { return RunLayout(*layout); }});

  auto b = std::make_shared<BenchArgs>();
  c = bench.add_subcommand("env", "env-steps/s of the full task on 1..T threads beside the raw physics rate");
  b->task.Add(c);
  c->add_option("--envs", b->envs, "number of envs")->capture_default_str();
  c->add_option("--threads", b->threads, "largest thread count (default: mimicpool --threads)");
  c->add_option("--steps", b->steps, "steps per measurement")->capture_default_str();
  c->add_flag("--random-actions", b->random_actions, "uniform random actions in [-1, 1] instead of zeros");
  c->add_option("--policy", b->policy,
                "a run directory or exported policy.pt acts instead (its training task and DR; --task is not "
                "read); adds the census of touching geom pairs");
  commands.push_back({c, [b] { return RunBench(*b); }});

  auto s = std::make_shared<SoakArgs>();
  c = env->add_subcommand("soak", "hostile actions over every DR term for a long time: NaN, blow-ups, memory growth");
  s->task.Add(c);
  c->add_option("--envs", s->envs, "number of envs")->capture_default_str();
  c->add_option("--minutes", s->minutes, "how long to run")->capture_default_str();
  c->add_option("--seed", s->seed, "random seed (envs and actions)")->capture_default_str();
  c->add_option("--max-growth-mb", s->max_growth_mb, "MB: resident memory may grow this much after the warm-up")
      ->capture_default_str();
  commands.push_back({c, [s] { return RunSoak(*s); }});
}

}  // namespace mimicpool
