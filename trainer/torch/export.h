// TorchScript export of a trained actor, normaliser inside, and the JSON a deployment needs.
#pragma once

#include <torch/script.h>

#include <string>
#include <vector>

#include "trainer/deploy/policy_spec.h"
#include "trainer/torch/run_dir.h"

namespace mimicpool {

// A TorchScript module: forward(obs[B, dim]) -> action[B, a], with the observation normaliser inside.
// Built with torch::jit::Module::define from registered parameters and buffers.
torch::jit::Module BuildPolicyModule(ActorCritic model);
// The Gaussian's std per action (policy units).
std::vector<double> ActionStd(const ActorCritic& model);

// Everything a deployment needs beside the module (policy.json: PolicyJson writes it): joints, default pose,
// action scale, gains, control period, the task's fields for `group` (the action's meaning, the observation
// layout, the evaluation's failure criterion).
// The resolved run config is embedded so that `mimicpool eval --policy policy.pt` rebuilds the same task;
// `module_checksum` (FNV-1a 64 of policy.pt's bytes, hex) ties the description to its module.
PolicySpec ExportedPolicySpec(const Task& task, const std::string& group, int iteration,
                              const std::vector<double>& action_std, const std::string& config_toml,
                              const std::string& module_checksum);

}  // namespace mimicpool
