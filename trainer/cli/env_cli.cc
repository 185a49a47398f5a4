#include "trainer/cli/env_cli.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/common/random.h"
#include "envs/common/threads.h"
#include "envs/robot/physics_bench.h"
#include "envs/tasks/task.h"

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
};

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

int RunBench(const BenchArgs& a) {
  const std::shared_ptr<Task> task = a.task.Load(true);
  task->set_time_parts(true);
  const RobotConfig& rc = task->robot().config();
  const int max_threads = a.threads > 0 ? a.threads : ConfiguredThreads();
  const int nj = task->robot().num_joints();
  std::printf("env bench: %d envs, %d steps per measurement, %s actions, DR %s, %d substeps of %.4f s per step\n\n",
              a.envs, a.steps, a.random_actions ? "random" : "zero",
              task->copies_model() ? "on (model)" : "off/partial", rc.decimation, rc.timestep);
  std::printf("| threads | env-steps/s | raw physics steps/s / substeps | efficiency | vs 1 thread |\n");
  std::printf("|---|---|---|---|---|\n");
  double one = 0;
  for (int t = 1; t <= max_threads; ++t) {
    TaskPool tp = MakeTaskPool(task, a.envs, t, 1);
    EnvPool* pool = tp.pool.get();
    pool->Reset();
    std::vector<float> actions(static_cast<size_t>(a.envs) * nj, 0.f);
    std::mt19937_64 rng(3);
    for (int s = 0; s < 20; ++s) pool->Step(actions.data());  // warm-up
    std::vector<StepTimes> t0s(a.envs);
    for (int i = 0; i < a.envs; ++i) t0s[i] = tp.envs[i]->times();
    const auto start = std::chrono::steady_clock::now();
    for (int s = 0; s < a.steps; ++s) {
      if (a.random_actions)
        for (float& x : actions) x = static_cast<float>(2 * Uniform01(rng) - 1);
      pool->Step(actions.data());
    }
    const double wall = Seconds(start);
    const double rate = static_cast<double>(a.envs) * a.steps / wall;
    // Raw physics of the same model on the same number of threads, in the same run.
    const auto phys = BenchPhysics(task->robot(), t, 1.0);
    const double raw = phys.back().steps_per_second / rc.decimation;
    if (t == 1) one = rate;
    std::printf("| %d | %.0f | %.0f | %.2f | %.2fx |\n", t, rate, raw, rate / raw, rate / one);
    if (t == max_threads) {
      StepTimes sum;
      long resets = 0;
      for (int i = 0; i < a.envs; ++i) {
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
          t, 100 * sum.physics / total, 100 * sum.observations / total, 100 * sum.rewards / total,
          100 * sum.resets / total, 1e6 * total / (static_cast<double>(a.envs) * a.steps));
      std::printf(
          "MuJoCo's mj_step itself: %.1f%% of env time, so the task (PD control, observations, rewards, DR, "
          "resets) adds %.1f%% on top of MuJoCo (in-task efficiency %.2f)\n",
          100 * sum.mj_step / total, 100 * (total - sum.mj_step) / sum.mj_step, sum.mj_step / total);
      std::printf(
          "(the raw rate above is a robot standing still with its pelvis held; a tracking robot in motion costs "
          "MuJoCo more per step: more solver work and contacts)\n");
      const mjModel* model = task->robot().model();
      const size_t model_bytes = task->copies_model() ? static_cast<size_t>(mj_sizeModel(model)) : 0;
      std::printf(
          "memory per env: mjData %.0f KB + own mjModel copy %.0f KB = %.2f MB; physics resets (blow-ups): %ld\n",
          DataBytes(model) / 1024.0, model_bytes / 1024.0, (DataBytes(model) + model_bytes) / 1048576.0, resets);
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
