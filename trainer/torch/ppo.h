// PPO as users know it from rsl_rl and TWIST: rollout storage, GAE with time-outs bootstrapped and
// terminations not, clipped surrogate and value losses, entropy bonus, gradient clipping, Adam with a
// learning rate adapted to the measured KL.
#pragma once

#include <torch/torch.h>

#include <functional>

#include "trainer/torch/flat_adam.h"
#include "trainer/torch/policy.h"

namespace mimicpool {

struct RolloutStorage {
  RolloutStorage(int steps, int envs, int actor_dim, int critic_dim, int action_dim, bool shared_obs);
  int steps, envs;
  bool shared_obs;  // critic reads the actor's observations
  torch::Tensor actor_obs, critic_obs;  // normalised observations [T, N, dim]
  torch::Tensor actions, log_probs, values, rewards, dones, mu, sigma;
  torch::Tensor returns, advantages;
};

// Generalised advantage estimation over [T, N] tensors. `dones` ends an episode (no bootstrap across
// it); time-outs are bootstrapped by the caller, who adds gamma x V(s) to the reward of a time-out step.
void ComputeGae(const torch::Tensor& rewards, const torch::Tensor& values, const torch::Tensor& dones,
                const torch::Tensor& last_values, double gamma, double lam, torch::Tensor* returns,
                torch::Tensor* advantages);

struct UpdateStats {
  // kl: the mean minibatch KL (lr_rule minibatch) or the KL of the whole update (lr_rule iteration).
  double value_loss = 0, surrogate_loss = 0, entropy = 0, kl = 0, learning_rate = 0;
  double teacher_kl = 0, imitation_mse = 0;  // distillation: KL(student || teacher) and mean-action MSE
  double symmetry_loss = 0;  // mean |mean(mirrored obs) - mirrored mean(obs)|^2 (logged with augment alone too)
  int bad_updates = 0;      // minibatches skipped for a NaN/inf loss or gradient
  int minibatches = 0;
};

// Extra loss for a minibatch (distillation): given flat sample indices and the policy's current mean and
// std at those samples, returns the loss to add to the (scaled) PPO loss and the values to log.
struct ExtraTerms {
  torch::Tensor loss;
  double teacher_kl = 0, imitation_mse = 0;
};
using ExtraLoss = std::function<ExtraTerms(const torch::Tensor& idx, const torch::Tensor& mean, const torch::Tensor& std)>;

class Distributed;

class Ppo {
 public:
  // With `dist`, gradients are averaged over its ranks before every step, the KL-adaptive rate follows the
  // global mean KL and advantages are normalised over all ranks' samples.
  Ppo(ActorCritic model, const PpoConfig& config, Distributed* dist = nullptr);
  // `rl_scale` multiplies the PPO loss (0 turns PPO off, as in DAgger).
  UpdateStats Update(RolloutStorage& storage, const ExtraLoss& extra = nullptr, double rl_scale = 1.0);
  // The mirrors of the stored (normalised, with mirror-symmetric statistics) actor and critic rows and of
  // the actions, for PpoConfig::symmetry.
  void SetMirror(const SignedPermutation& actor, const SignedPermutation& critic, const SignedPermutation& action);
  double learning_rate() const { return optimizer_.learning_rate(); }
  void set_learning_rate(double lr) { optimizer_.set_learning_rate(lr); }
  FlatAdam& optimizer() { return optimizer_; }
  // Consecutive bad updates so far (the run stops past PpoConfig::max_bad_updates).
  int consecutive_bad() const { return consecutive_bad_; }

 private:
  ActorCritic model_;
  PpoConfig config_;
  FlatAdam optimizer_;
  int consecutive_bad_ = 0;
  Distributed* dist_;
  static constexpr int64_t kSyncExtras = 3;  // the KL, its count, the bad flag (SyncGradients)
  TensorMirror actor_mirror_, critic_mirror_, action_mirror_;

  // The KL rule: the rate falls by 1.5 above 2 x desired_kl and rises by 1.5 below half of it.
  void AdaptRate(double kl);
  torch::Tensor NormalizeAdvantagesGlobally(const torch::Tensor& advantages);
  void SyncGradients(double* kl, bool* kl_ok, bool* bad);
};

}  // namespace mimicpool
