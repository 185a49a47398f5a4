// Plays clips from their first frame to their last with a policy's deterministic actions, in the task's
// evaluation mode (H2O's failure criterion, metric sums per clip): the pass behind `mimicpool eval`,
// `mimicpool clean` and the trainer's hard-negative mining.
#pragma once

#include <torch/script.h>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "envs/tasks/h2o_metrics.h"
#include "envs/tasks/task.h"

namespace mimicpool {

struct ClipResult {
  int clip = 0;  // index into the library the clips were played from
  EvalSums sums;
  std::vector<double> body;  // per-body error sums (m x frames), body 1 .. nbody-1
};

// A policy to play: the TorchScript module (normaliser inside), the config it was trained with and the
// observation group it reads.
struct PlayablePolicy {
  torch::jit::Module module;
  std::string config_text, group, source;
  std::string run_dir;  // when loaded from a run directory
  std::vector<double> action_std;  // the Gaussian's std per action; empty for an export that does not say
};
// From a run directory (config.toml + checkpoint.pt) or an exported policy.pt with its .json.
PlayablePolicy LoadPlayablePolicy(const std::string& path);

// The policy's training task in evaluation mode on `datasets` (all clips of `splits`; empty = every split;
// nullopt = the config's). Without `dr`, domain randomisation and observation noise are off, so every clip's
// result depends on the clip and the policy only. `overrides` (KEY=VALUE) are applied to the config first.
// With `robot_config` (a robot config file), the policy runs on that robot instead of the one it was
// trained on (sim2sim): what differs is printed, and joints that do not match are an Error.
// The task must play reference clips (Task::motions()).
std::shared_ptr<Task> EvalTask(const std::string& config_text, const std::string& source,
                               const std::optional<std::vector<std::string>>& datasets,
                               const std::optional<std::vector<std::string>>& splits, bool dr,
                               const std::vector<std::string>& overrides = {}, const std::string& robot_config = "");

// Plays `clips` on up to `num_envs` envs; `on_result` sees each clip as it finishes (completion order).
// Returns the results sorted by clip. Checks that the module fits the task's group and action sizes.
std::vector<ClipResult> PlayClips(torch::jit::Module& module, const std::string& group,
                                  const std::shared_ptr<Task>& task, const std::vector<int>& clips, int num_envs,
                                  int threads, const std::function<void(const ClipResult&)>& on_result = nullptr);

}  // namespace mimicpool
