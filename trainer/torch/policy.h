// Networks of the trainer: running observation normaliser, MLPs, and the Gaussian actor-critic.
// The only place with torch/ headers is trainer/torch/.
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

#include "envs/common/signed_permutation.h"
#include "trainer/train_config.h"

namespace mimicpool {

class Distributed;

// A signed permutation of the columns of a batch (B x dim): the mirrored rows x[:, index] x sign.
class TensorMirror {
 public:
  TensorMirror() = default;
  explicit TensorMirror(const SignedPermutation& m);
  bool empty() const { return !index_.defined(); }
  torch::Tensor operator()(const torch::Tensor& x) const { return x.index_select(1, index_) * sign_.to(x.dtype()); }

 private:
  torch::Tensor index_, sign_;
};

// Running mean/variance of observations (Chan et al.'s parallel update), frozen on request.
class NormalizerImpl : public torch::nn::Module {
 public:
  explicit NormalizerImpl(int dim, double eps = 1e-2);
  // Adds a batch (B x dim) to the pending moments; the statistics change only at Fold, so that a trainer
  // can take in a whole rollout with one all-reduce instead of one per env step.
  void Accumulate(const torch::Tensor& batch);
  // Folds the pending moments into the statistics and clears them; with `dist`, those of all its ranks (every
  // rank calls it, with or without pending rows, and every rank ends with the same statistics).
  void Fold(Distributed* dist = nullptr);
  void Update(const torch::Tensor& batch, Distributed* dist = nullptr) {
    Accumulate(batch);
    Fold(dist);
  }
  // With a mirror, every batch is folded in together with its mirrored rows, so that the statistics are
  // mirror-symmetric and mirroring a normalised row is the same signed permutation as mirroring a raw one.
  void set_mirror(const SignedPermutation& mirror) { mirror_ = TensorMirror(mirror); }
  torch::Tensor forward(const torch::Tensor& x) const;
  torch::Tensor mean() const { return mean_; }
  torch::Tensor std() const;
  double count() const { return count_.item<double>(); }
  double pending_count() const { return pending_.empty() ? 0.0 : pending_[0]; }

 private:
  torch::Tensor mean_, var_, count_;  // float64 buffers: the statistics run for millions of samples
  double eps_;
  TensorMirror mirror_;
  // Since the last Fold: the row count, then per column the sums of (x - mean) and of (x - mean)^2. Shifted by
  // the running mean (the same on every rank, and unchanged until Fold), which is close to the data, so the
  // one-pass formula loses no precision.
  std::vector<double> pending_;
};
TORCH_MODULE(Normalizer);

// Linear layers with optional layer norm and an activation between them (none after the last).
class MlpImpl : public torch::nn::Module {
 public:
  MlpImpl(int in, const std::vector<int>& hidden, int out, Activation activation, bool layer_norm,
          double last_gain = 1.0);
  torch::Tensor forward(torch::Tensor x);
  const std::vector<torch::nn::Linear>& linears() const { return linears_; }
  const std::vector<torch::nn::LayerNorm>& norms() const { return norms_; }
  Activation activation() const { return activation_; }
  bool layer_norm() const { return layer_norm_; }
  // Multiply-adds of one forward pass per sample.
  double MacsPerSample() const;

 private:
  std::vector<torch::nn::Linear> linears_;
  std::vector<torch::nn::LayerNorm> norms_;
  Activation activation_;
  bool layer_norm_;
};
TORCH_MODULE(Mlp);

// Gaussian policy with a state-independent learnable std, and a value function; optionally a state
// estimator (NetworkConfig::estimator_targets) whose estimate joins the actor's input.
class ActorCriticImpl : public torch::nn::Module {
 public:
  // `estimator_columns`: the critic row's columns the estimator regresses (empty: no estimator).
  ActorCriticImpl(int actor_obs, int critic_obs, int actions, const NetworkConfig& config,
                  const std::vector<int64_t>& estimator_columns = {});
  // Mean action for normalised actor observations (with the estimator: from the observations and their
  // detached estimate, so that only the estimator's own loss trains it; `estimate`, if given, receives the
  // estimate with its graph, for EstimatorLoss).
  torch::Tensor ActionMean(const torch::Tensor& actor_obs, torch::Tensor* estimate = nullptr);
  torch::Tensor Value(const torch::Tensor& critic_obs) { return critic->forward(critic_obs).squeeze(-1); }
  torch::Tensor Std() const { return log_std.exp(); }
  // log N(a | mean, std), summed over action dimensions.
  torch::Tensor LogProb(const torch::Tensor& mean, const torch::Tensor& actions) const;
  torch::Tensor Entropy() const;
  bool has_estimator() const { return !estimator.is_empty(); }
  // The estimator's squared error against the critic rows' estimated columns, mean((estimate -
  // critic_obs[:, columns])^2), both normalised.
  torch::Tensor EstimatorLoss(const torch::Tensor& estimate, const torch::Tensor& critic_obs);

  Mlp actor{nullptr}, critic{nullptr};
  Normalizer actor_norm{nullptr}, critic_norm{nullptr};
  torch::Tensor log_std;
  bool shared_normalizer;  // actor and critic read the same observation group
  Mlp estimator{nullptr};  // null without one
  torch::Tensor estimator_columns;  // kLong, into the critic row
  double estimator_coef = 0;        // its loss's weight in the update
};
TORCH_MODULE(ActorCritic);

// Closed-form KL(p || q) of diagonal Gaussians, summed over the last dimension.
torch::Tensor GaussianKl(const torch::Tensor& mu_p, const torch::Tensor& std_p, const torch::Tensor& mu_q,
                         const torch::Tensor& std_q);

}  // namespace mimicpool
