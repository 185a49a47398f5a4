// PPO as users know it from rsl_rl and TWIST: rollout storage, GAE with time-outs bootstrapped and
// terminations not, clipped surrogate and value losses, entropy bonus, gradient clipping, Adam with a
// learning rate adapted to the measured KL.
#pragma once

#include <torch/torch.h>

#include <functional>
#include <memory>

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
  double estimator_loss = 0;  // the state estimator's squared error (normalised units), with network.estimator_targets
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

// ---- The loss terms of a minibatch (each a mean over its samples; PpoLoss weighs them) ----

// PPO's clipped surrogate, to be minimised: -mean(min(A r, A clamp(r, 1 - clip, 1 + clip))) with the ratio
// r = exp(log_prob - old_log_prob). The min keeps the pessimistic of the two, so a sample whose ratio has left
// the clip range in the direction its advantage favours gives no gradient.
torch::Tensor SurrogateLoss(const torch::Tensor& log_prob, const torch::Tensor& old_log_prob,
                            const torch::Tensor& advantages, double clip);

// The value function's squared error against the returns: mean((V - R)^2).
torch::Tensor ValueLoss(const torch::Tensor& value, const torch::Tensor& returns);

// The clipped form (rsl_rl, PpoConfig::clip_value): the value moves at most `clip` from the rollout's value
// V_old, V_c = V_old + clamp(V - V_old, -clip, clip), and the larger error counts:
// mean(max((V - R)^2, (V_c - R)^2)).
torch::Tensor ClippedValueLoss(const torch::Tensor& value, const torch::Tensor& old_value, const torch::Tensor& returns,
                               double clip);

// rsl_rl's mirror loss: mean |mean(mirrored obs) - mirror(mean(obs))|^2 over samples and action dimensions.
// The target mirror(mean(obs)) is detached: only the mirrored rows are pulled.
torch::Tensor MirrorLoss(const torch::Tensor& mirrored_mean, const torch::Tensor& mean,
                         const TensorMirror& action_mirror);

// The PPO loss from its terms: rl_scale x (surrogate + value_coef x value loss - entropy_coef x entropy); the
// entropy (ActorCriticImpl::Entropy) is a bonus.
torch::Tensor PpoLoss(const torch::Tensor& surrogate, const torch::Tensor& value_loss, const torch::Tensor& entropy,
                      const PpoConfig& config, double rl_scale);

class Distributed;

class Ppo {
 public:
  // With `dist`, gradients are averaged over its ranks before every step, the KL-adaptive rate follows the
  // global mean KL and advantages are normalised over all ranks' samples.
  Ppo(ActorCritic model, const PpoConfig& config, Distributed* dist = nullptr);
  // The rollout this algorithm collects into (rsl_rl's act / process_env_step / compute_returns): sized once.
  void InitStorage(int steps, int envs, int actor_dim, int critic_dim, int action_dim, bool shared_obs);
  RolloutStorage& storage() { return *storage_; }
  const RolloutStorage& storage() const { return *storage_; }
  // The policy's side of rollout step `t` on the normalised observations: actions sampled from the policy and
  // stored with their mean, std and log-probability and the critic's value. Returns the actions.
  torch::Tensor Act(int t, const torch::Tensor& actor_obs, const torch::Tensor& critic_obs);
  // The env's answer to step `t` ([N] each): a time-out is bootstrapped with the value of the state before
  // the step (the terminal observation is replaced by the reset), a termination is not.
  void ProcessEnvStep(int t, const torch::Tensor& reward, const torch::Tensor& terminated,
                      const torch::Tensor& truncated);
  // The returns and advantages (GAE) of the full rollout, from the critic's value of the state after it.
  void ComputeReturns(const torch::Tensor& last_critic_obs);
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
  std::unique_ptr<RolloutStorage> storage_;
  int consecutive_bad_ = 0;
  Distributed* dist_;
  static constexpr int64_t kSyncExtras = 3;  // the KL, its count, the bad flag (SyncGradients)
  TensorMirror actor_mirror_, critic_mirror_, action_mirror_;

  struct Samples;    // the rollout as rows, advantages normalised
  struct Minibatch;  // one minibatch's rows (and, with augmentation, their mirrors)
  struct Losses;     // one minibatch's loss and its terms

  Samples Flatten(const RolloutStorage& storage);
  Minibatch Gather(const Samples& all, const torch::Tensor& idx) const;
  // The forward passes and the loss of the minibatch at rows `idx`, and the KL from the rollout policy.
  Losses MinibatchLosses(const Samples& all, const torch::Tensor& idx, const ExtraLoss& extra, double rl_scale);
  // Backward, gradient clipping and the optimiser step (the KL goes to stats->kl and the minibatch rate rule);
  // false when the minibatch was skipped for a NaN/inf loss or gradient.
  bool Step(const torch::Tensor& loss, double kl, bool adapt, UpdateStats* stats);
  // The mean KL of the rollout policy against the current one over all samples (and ranks).
  double UpdateKl(const Samples& all);
  // The logged losses become their means over the ranks.
  void AverageOverRanks(UpdateStats* stats);
  // The KL rule: the rate falls by 1.5 above 2 x desired_kl and rises by 1.5 below half of it.
  void AdaptRate(double kl);
  torch::Tensor NormalizeAdvantagesGlobally(const torch::Tensor& advantages);
  void SyncGradients(double* kl, bool* kl_ok, bool* bad);
};

}  // namespace mimicpool
