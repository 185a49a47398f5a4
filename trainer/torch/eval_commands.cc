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
  const int g = spec.GroupIndex(policy.group);
  if (g < 0)
    throw Error(o.policy + ": the policy reads observation group '" + policy.group + "', which the task does not have");
  const torch::Tensor probe = policy.module.forward({torch::zeros({1, spec.obs_groups[g].dim})}).toTensor();
  if (probe.dim() != 2 || probe.size(1) != spec.action_dim)
    throw Error(o.policy + ": the policy gives " + std::to_string(probe.size(-1)) + " actions, the task expects " +
                std::to_string(spec.action_dim));
  std::vector<int> metrics;  // info slots of eval/<metric>
  std::vector<std::string> names;
  for (size_t k = 0; k < spec.info_names.size(); ++k) {
    const std::string& n = spec.info_names[k];
    if (n.rfind("eval/", 0) == 0 && n != "eval/walking") {
      metrics.push_back(static_cast<int>(k));
      names.push_back(n.substr(5));
    }
  }
  if (metrics.empty())
    throw Error(o.policy + ": the " + task->name() +
                " task plays no reference clips and reports no eval/ metrics of commands: eval has nothing to measure");
  const int walking = spec.InfoIndex("eval/walking"), done = spec.InfoIndex("done");
  const int time_out = spec.InfoIndex("time_out");
  const int n = o.num_envs > 0 ? o.num_envs : 64, steps = o.steps > 0 ? o.steps : 1500;
  TaskPool tp = MakeTaskPool(task, n, ConfiguredThreads(), 12345);
  EnvPool* pool = tp.pool.get();
  const BatchView v = pool->view();
  const int modes = walking >= 0 ? 2 : 1;
  const char* mode_names[2] = {walking >= 0 ? "standing" : "all", "walking"};
  std::vector<std::vector<double>> sums(modes, std::vector<double>(metrics.size(), 0.0));
  std::vector<long> count(modes, 0), falls(modes, 0);
  pool->Reset();
  Progress progress("eval", steps, "steps");
  for (int s = 0; s < steps; ++s) {
    const torch::Tensor obs = torch::from_blob(const_cast<float*>(v.obs[g]), {n, v.obs_dim[g]});
    const torch::Tensor actions = policy.module.forward({obs}).toTensor().contiguous();
    pool->Step(actions.data_ptr<float>());
    for (int i = 0; i < n; ++i) {
      const float* info = v.info + static_cast<size_t>(i) * v.info_dim;
      const int m = walking >= 0 && info[walking] > 0.5 ? 1 : 0;
      for (size_t k = 0; k < metrics.size(); ++k) sums[m][k] += info[metrics[k]];
      ++count[m];
      falls[m] += info[done] > 0.5 && info[time_out] < 0.5;
    }
    progress.Update(s + 1);
  }
  progress.Finish();

  nlohmann::json j;
  j["policy"] = o.policy;
  j["task"] = task->name();
  j["envs"] = n;
  j["steps"] = steps;
  j["domain_randomization"] = o.dr;
  j["robot"] = o.robot_config.empty() ? "as trained" : o.robot_config;
  std::string csv = "mode,env_steps,falls";
  for (const std::string& name : names) csv += "," + name;
  csv += "\n";
  for (int m = 0; m < modes; ++m) {
    nlohmann::json& r = j[mode_names[m]];
    r["env_steps"] = count[m];
    r["falls"] = falls[m];
    csv += std::string(mode_names[m]) + "," + std::to_string(count[m]) + "," + std::to_string(falls[m]);
    for (size_t k = 0; k < metrics.size(); ++k) {
      const double mean = count[m] ? sums[m][k] / count[m] : 0.0;
      r[names[k]] = mean;
      char t[32];
      std::snprintf(t, sizeof t, ",%.5f", mean);
      csv += t;
    }
    csv += "\n";
  }
  fs::create_directories(out_dir);
  WriteTextAtomically(out_dir + "/eval.csv", csv);
  WriteTextAtomically(out_dir + "/eval.json", j.dump(2));

  const std::string label = o.label.empty() ? fs::path(o.policy).filename().string() : o.label;
  std::printf("\n%s task, %d envs x %d steps (%.0f s), DR %s; results in %s/eval.csv and eval.json\n\n",
              task->name().c_str(), n, steps, steps * task->robot().config().control_dt(), o.dr ? "on" : "off",
              out_dir.c_str());
  std::printf("| Method | mode | falls / 1000 steps |");
  for (const std::string& name : names) std::printf(" %s |", name.c_str());
  std::printf("\n|---|---|---|");
  for (size_t k = 0; k < names.size(); ++k) std::printf("---|");
  std::printf("\n");
  for (int m = 0; m < modes; ++m) {
    std::printf("| %s | %s | %.2f |", label.c_str(), mode_names[m], count[m] ? 1000.0 * falls[m] / count[m] : 0.0);
    for (size_t k = 0; k < metrics.size(); ++k) std::printf(" %.4f |", count[m] ? sums[m][k] / count[m] : 0.0);
    std::printf("\n");
  }
  return 0;
}

}  // namespace mimicpool
