#include "trainer/torch/policy_driver.h"

#include <torch/script.h>

#include <cstring>

#include "envs/common/error.h"
#include "trainer/torch/clip_player.h"

namespace mimicpool {

PolicyDriver LoadPolicyDriver(const std::string& path, const std::vector<std::string>& motions,
                              const std::vector<std::string>& overrides) {
  auto policy = std::make_shared<PlayablePolicy>(LoadPlayablePolicy(path));
  Config cfg = Config::FromString(policy->config_text, path + " (training config)");
  cfg.ApplyOverrides(overrides);
  TaskOptions o;
  if (!motions.empty()) o.datasets = motions;
  PolicyDriver d;
  d.task = MakeTask(cfg, o);
  const EnvSpec& spec = d.task->spec();
  const int g = spec.GroupIndex(policy->group);
  if (g < 0) throw Error(path + ": the policy reads observation group '" + policy->group + "', which the task lacks");
  const int action_dim = spec.action_dim;
  d.act = [policy, g, action_dim, path](const BatchView& v, float* actions) {
    torch::NoGradGuard ng;
    const torch::Tensor obs = torch::from_blob(const_cast<float*>(v.obs[g]), {v.num_envs, v.obs_dim[g]});
    const torch::Tensor a = policy->module.forward({obs}).toTensor().contiguous();
    if (a.dim() != 2 || a.size(0) != v.num_envs || a.size(1) != action_dim)
      throw Error(path + ": the policy gives " + std::to_string(a.size(-1)) + " actions, the task expects " +
                  std::to_string(action_dim));
    std::memcpy(actions, a.data_ptr<float>(), sizeof(float) * v.num_envs * action_dim);
  };
  return d;
}

}  // namespace mimicpool
