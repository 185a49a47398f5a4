// `mimicpool eval` of a task that follows commands instead of playing reference clips (amo): envs run the
// policy's deterministic actions in the task's evaluation mode (the curriculum at its end, commands from the
// full ranges) for a fixed number of steps; every `eval/<metric>` the task reports is averaged over all env
// steps, separately for standing and walking commands when the task reports `eval/walking` (AMO's Table II).
#include "trainer/torch/eval_commands.h"

#include <torch/torch.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/common/threads.h"
#include "envs/robot/robot_compare.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

// Where a step's info row holds what the eval reads.
struct EvalSlots {
  std::vector<int> metrics;        // info slots of eval/<metric>
  std::vector<std::string> names;  // <metric>, one per slot
  int walking = -1, done = -1, time_out = -1;
};

// Env steps, falls and metric sums per mode: standing and walking, or all when the task reports no eval/walking.
struct ModeTallies {
  int modes = 1;
  const char* names[2] = {"all", "walking"};
  std::vector<std::vector<double>> sums;  // [mode][metric]
  std::vector<long> count, falls;         // [mode]
};

// The observation group the policy reads, after checking that its action count fits the task.
int CheckedPolicyGroup(const EvalOptions& o, PlayablePolicy& policy, const EnvSpec& spec) {
  const int g = spec.GroupIndex(policy.group);
  if (g < 0)
    throw Error(o.policy + ": the policy reads observation group '" + policy.group + "', which the task does not have");
  const torch::Tensor probe = policy.module.forward({torch::zeros({1, spec.obs_groups[g].dim})}).toTensor();
  if (probe.dim() != 2 || probe.size(1) != spec.action_dim)
    throw Error(o.policy + ": the policy gives " + std::to_string(probe.size(-1)) + " actions, the task expects " +
                std::to_string(spec.action_dim));
  return g;
}

// The eval/<metric> slots (an Error when there are none) and the walking, done and time_out slots.
EvalSlots ReadEvalSlots(const EvalOptions& o, const std::shared_ptr<Task>& task, const EnvSpec& spec) {
  EvalSlots slots;
  for (size_t k = 0; k < spec.info_names.size(); ++k) {
    const std::string& n = spec.info_names[k];
    if (n.rfind("eval/", 0) == 0 && n != "eval/walking") {
      slots.metrics.push_back(static_cast<int>(k));
      slots.names.push_back(n.substr(5));
    }
  }
  if (slots.metrics.empty())
    throw Error(o.policy + ": the " + task->name() +
                " task plays no reference clips and reports no eval/ metrics of commands: eval has nothing to measure");
  slots.walking = spec.InfoIndex("eval/walking");
  slots.done = spec.InfoIndex("done");
  slots.time_out = spec.InfoIndex("time_out");
  return slots;
}

// Runs `steps` steps of the `n` envs with the policy's actions on group `g`, tallying every env step.
ModeTallies RunSteps(PlayablePolicy& policy, EnvPool* pool, int g, const EvalSlots& slots, int n, int steps) {
  const BatchView v = pool->view();
  ModeTallies t;
  t.modes = slots.walking >= 0 ? 2 : 1;
  t.names[0] = slots.walking >= 0 ? "standing" : "all";
  t.sums.assign(t.modes, std::vector<double>(slots.metrics.size(), 0.0));
  t.count.assign(t.modes, 0);
  t.falls.assign(t.modes, 0);
  pool->Reset();
  Progress progress("eval", steps, "steps");
  for (int s = 0; s < steps; ++s) {
    const torch::Tensor obs = torch::from_blob(const_cast<float*>(v.obs[g]), {n, v.obs_dim[g]});
    const torch::Tensor actions = policy.module.forward({obs}).toTensor().contiguous();
    pool->Step(actions.data_ptr<float>());
    for (int i = 0; i < n; ++i) {
      const float* info = v.info + static_cast<size_t>(i) * v.info_dim;
      const int m = slots.walking >= 0 && info[slots.walking] > 0.5 ? 1 : 0;
      for (size_t k = 0; k < slots.metrics.size(); ++k) t.sums[m][k] += info[slots.metrics[k]];
      ++t.count[m];
      t.falls[m] += info[slots.done] > 0.5 && info[slots.time_out] < 0.5;
    }
    progress.Update(s + 1);
  }
  progress.Finish();
  return t;
}

// eval.csv and eval.json in `out_dir`: per mode the env steps, falls and mean of every metric.
void WriteCommandEval(const EvalOptions& o, const std::shared_ptr<Task>& task, const std::string& out_dir, int n,
                      int steps, const EvalSlots& slots, const ModeTallies& t) {
  nlohmann::json j;
  j["policy"] = o.policy;
  j["task"] = task->name();
  j["envs"] = n;
  j["steps"] = steps;
  j["domain_randomization"] = o.dr;
  j["robot"] = o.robot_config.empty() ? "as trained" : o.robot_config;
  std::string csv = "mode,env_steps,falls";
  for (const std::string& name : slots.names) csv += "," + name;
  csv += "\n";
  for (int m = 0; m < t.modes; ++m) {
    nlohmann::json& r = j[t.names[m]];
    r["env_steps"] = t.count[m];
    r["falls"] = t.falls[m];
    csv += std::string(t.names[m]) + "," + std::to_string(t.count[m]) + "," + std::to_string(t.falls[m]);
    for (size_t k = 0; k < slots.metrics.size(); ++k) {
      const double mean = t.count[m] ? t.sums[m][k] / t.count[m] : 0.0;
      r[slots.names[k]] = mean;
      char c[32];
      std::snprintf(c, sizeof c, ",%.5f", mean);
      csv += c;
    }
    csv += "\n";
  }
  fs::create_directories(out_dir);
  WriteTextAtomically(out_dir + "/eval.csv", csv);
  WriteTextAtomically(out_dir + "/eval.json", j.dump(2));
}

// The console summary: a table row per mode with the falls per 1000 env steps and the metrics' means.
void PrintCommandTable(const EvalOptions& o, const std::shared_ptr<Task>& task, const std::string& out_dir, int n,
                       int steps, const EvalSlots& slots, const ModeTallies& t) {
  const std::string label = o.label.empty() ? fs::path(o.policy).filename().string() : o.label;
  std::printf("\n%s task, %d envs x %d steps (%.0f s), DR %s; results in %s/eval.csv and eval.json\n\n",
              task->name().c_str(), n, steps, steps * task->robot().config().control_dt(), o.dr ? "on" : "off",
              out_dir.c_str());
  std::printf("| Method | mode | falls / 1000 steps |");
  for (const std::string& name : slots.names) std::printf(" %s |", name.c_str());
  std::printf("\n|---|---|---|");
  for (size_t k = 0; k < slots.names.size(); ++k) std::printf("---|");
  std::printf("\n");
  for (int m = 0; m < t.modes; ++m) {
    std::printf("| %s | %s | %.2f |", label.c_str(), t.names[m], t.count[m] ? 1000.0 * t.falls[m] / t.count[m] : 0.0);
    for (size_t k = 0; k < slots.metrics.size(); ++k)
      std::printf(" %.4f |", t.count[m] ? t.sums[m][k] / t.count[m] : 0.0);
    std::printf("\n");
  }
}

}  // namespace

std::shared_ptr<Task> CommandEvalTask(const PlayablePolicy& policy, const std::vector<std::string>& motions, bool dr,
                                      const std::string& robot_config) {
  Config cfg = Config::FromString(policy.config_text, policy.source + " (training config)");
  if (!robot_config.empty()) SwitchRobot(&cfg, robot_config, policy.source);
  TaskOptions to;
  to.evaluation = true;
  to.randomize = dr;
  if (!motions.empty()) to.datasets = motions;
  return MakeTask(cfg, to);
}

int EvaluateCommandTask(const EvalOptions& o, PlayablePolicy& policy, const std::string& out_dir) {
  torch::NoGradGuard ng;
  const std::shared_ptr<Task> task = CommandEvalTask(policy, o.motions, o.dr, o.robot_config);
  const EnvSpec& spec = task->spec();
  const int g = CheckedPolicyGroup(o, policy, spec);
  const EvalSlots slots = ReadEvalSlots(o, task, spec);
  const int n = o.num_envs > 0 ? o.num_envs : 64, steps = o.steps > 0 ? o.steps : 1500;
  TaskPool tp = MakeTaskPool(task, n, ConfiguredThreads(), 12345);
  const ModeTallies t = RunSteps(policy, tp.pool.get(), g, slots, n, steps);
  WriteCommandEval(o, task, out_dir, n, steps, slots, t);
  PrintCommandTable(o, task, out_dir, n, steps, slots, t);
  return 0;
}

}  // namespace mimicpool
