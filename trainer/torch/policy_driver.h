// A trained policy acting on a pool's batch, for the measurements that need the state distribution of a
// policy's rollouts rather than a robot standing still (bench env --policy, its contact census and the
// callgrind profile of docs/benchmarks.md). The header is torch-free so that the command layer can hold it.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "envs/core/env_pool.h"
#include "envs/tasks/task.h"

namespace mimicpool {

struct PolicyDriver {
  // The policy's training task in training mode (clip starts drawn, its own randomisation and pushes).
  std::shared_ptr<Task> task;
  // Writes num_envs x action_dim actions for the batch's current observations (the policy's mean action).
  std::function<void(const BatchView& batch, float* actions)> act;
};

// `path`: a run directory or an exported policy.pt with its .json. `motions`: datasets instead of the
// config's; `overrides`: KEY=VALUE applied to the policy's config first.
PolicyDriver LoadPolicyDriver(const std::string& path, const std::vector<std::string>& motions,
                              const std::vector<std::string>& overrides);

}  // namespace mimicpool
