#include "trainer/torch/clip_player.h"

#include <algorithm>
#include <filesystem>
#include <sstream>

#include "envs/common/checksum.h"
#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/robot/robot_compare.h"
#include "motion_data/motion_library.h"
#include "trainer/deploy/policy_spec.h"
#include "trainer/torch/export.h"

namespace fs = std::filesystem;

namespace mimicpool {

PlayablePolicy LoadPlayablePolicy(const std::string& path) {
  PlayablePolicy p;
  p.source = path;
  if (fs::is_directory(path)) {
    LoadedPolicy lp = LoadRunPolicy(path);
    p.module = BuildPolicyModule(lp.model);
    p.config_text = lp.setup.config.Dump();
    p.group = lp.setup.train.run.actor_group;
    p.run_dir = path;
    p.action_std = ActionStd(lp.model);
    return p;
  }
  if (!fs::exists(path)) throw Error(path + ": policy not found (a run directory or an exported policy.pt)");
  const std::string json_path = fs::path(path).replace_extension(".json").string();
  if (!fs::exists(json_path)) throw Error(json_path + ": the JSON written beside an exported policy is missing");
  const PolicySpec spec = ReadPolicySpec(json_path);
  p.config_text = spec.config_toml;
  p.group = spec.observation_group;
  p.action_std = spec.action_std;
  const std::string bytes = ReadText(path);
  if (!spec.module_checksum.empty() && ChecksumHex(bytes.data(), bytes.size()) != spec.module_checksum)
    throw Error(path + ": damaged, or not the module " + json_path +
                " describes (its checksum differs; export the run again to write both)");
  try {
    std::istringstream in(bytes);
    p.module = torch::jit::load(in);
  } catch (const c10::Error& e) {
    throw Error(path + ": cannot load TorchScript (" + std::string(e.what_without_backtrace()).substr(0, 200) + ")");
  }
  return p;
}

std::shared_ptr<Task> EvalTask(const std::string& config_text, const std::string& source,
                               const std::optional<std::vector<std::string>>& datasets,
                               const std::optional<std::vector<std::string>>& splits, bool dr,
                               const std::vector<std::string>& overrides, const std::string& robot_config) {
  Config cfg = Config::FromString(config_text, source + " (training config)");
  // The robot file first (its model and physics), then the caller's overrides, which have the last word.
  if (!robot_config.empty()) SwitchRobot(&cfg, robot_config, source);
  cfg.ApplyOverrides(overrides);
  TaskOptions o;
  o.evaluation = true;
  o.randomize = dr;
  o.datasets = datasets;
  o.splits = splits;
  std::shared_ptr<Task> task = MakeTask(cfg, o);
  if (!task->motions())
    throw Error(source + ": the " + task->name() +
                " task plays no reference clips; eval, clean and mining need a task that does");
  return task;
}

std::vector<ClipResult> PlayClips(torch::jit::Module& module, const std::string& group,
                                  const std::shared_ptr<Task>& task, const std::vector<int>& clips, int num_envs,
                                  int threads, const std::function<void(const ClipResult&)>& on_result) {
  torch::NoGradGuard ng;
  std::vector<ClipResult> results;
  const int total = static_cast<int>(clips.size());
  if (total == 0) return results;
  const EnvSpec& spec = task->spec();
  const MotionLibrary& lib = *task->motions();
  const int g = spec.GroupIndex(group);
  if (g < 0) throw Error("the policy reads observation group '" + group + "', which the task does not have");
  {
    const torch::Tensor probe = module.forward({torch::zeros({1, spec.obs_groups[g].dim})}).toTensor();
    if (probe.dim() != 2 || probe.size(1) != spec.action_dim)
      throw Error("the policy gives " + std::to_string(probe.size(-1)) + " actions, the task expects " +
                  std::to_string(spec.action_dim));
  }
  for (int c : clips)
    if (c < 0 || c >= lib.num_clips()) throw Error("clip index " + std::to_string(c) + " out of range");
  const int n = std::min(total, std::max(1, num_envs));
  TaskPool tp = MakeTaskPool(task, n, threads, 12345);
  EnvPool* pool = tp.pool.get();
  const BatchView v = pool->view();
  // What the info row holds, by name (envs/tasks/task.h and h2o_metrics.h).
  const int info_done = spec.InfoIndex("done"), info_clip = spec.InfoIndex("clip"),
            info_eval0 = spec.InfoIndex(std::string("eval/") + EvalSums::kNames[0]);
  const int nb = task->robot().model()->nbody - 1;
  const int info_body0 = spec.InfoIndex(std::string("eval_body/") + mj_id2name(task->robot().model(), mjOBJ_BODY, 1));
  if (info_clip < 0 || info_eval0 < 0 || info_body0 < 0)
    throw Error("the " + task->name() +
                " task does not report clips and H2O metrics (info clip, eval/..., eval_body/...)");
  // Env i plays list entries i, i + n, i + 2n, ...
  std::vector<int> next(n);
  std::vector<bool> active(n, true);
  for (int i = 0; i < n; ++i) {
    tp.envs[i]->QueueClip(clips[i], 0.0);
    next[i] = i + n;
  }
  pool->Reset();
  for (int i = 0; i < n; ++i)
    if (next[i] < total) tp.envs[i]->QueueClip(clips[next[i]], 0.0);
  while (std::any_of(active.begin(), active.end(), [](bool a) { return a; })) {
    const torch::Tensor obs = torch::from_blob(const_cast<float*>(v.obs[g]), {n, v.obs_dim[g]});
    const torch::Tensor actions = module.forward({obs}).toTensor().contiguous();
    pool->Step(actions.data_ptr<float>());
    for (int i = 0; i < n; ++i) {
      const float* info = v.info + static_cast<size_t>(i) * v.info_dim;
      if (!active[i] || info[info_done] == 0) continue;
      ClipResult r;
      r.clip = static_cast<int>(info[info_clip]);
      r.sums = EvalSums::Read(info + info_eval0);
      r.body.assign(info + info_body0, info + info_body0 + nb);
      results.push_back(r);
      if (on_result) on_result(results.back());
      // The finished env has started its queued clip (if any); queue the one after.
      if (next[i] >= total) {
        active[i] = false;
      } else {
        next[i] += n;
        if (next[i] < total) tp.envs[i]->QueueClip(clips[next[i]], 0.0);
      }
    }
  }
  std::sort(results.begin(), results.end(), [](const ClipResult& a, const ClipResult& b) { return a.clip < b.clip; });
  return results;
}

}  // namespace mimicpool
