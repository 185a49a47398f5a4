#include "trainer/torch/policy.h"

#include <cmath>

#include "envs/common/error.h"
#include "trainer/torch/distributed.h"

namespace mimicpool {

NormalizerImpl::NormalizerImpl(int dim, double eps) : eps_(eps) {
  mean_ = register_buffer("mean", torch::zeros({dim}, torch::kFloat64));
  var_ = register_buffer("var", torch::ones({dim}, torch::kFloat64));
  count_ = register_buffer("count", torch::zeros({1}, torch::kFloat64));
}

namespace {

// Chan et al.'s combination of the (count, mean, variance) of two sets, in place into a.
void CombineMoments(double* n_a, torch::Tensor& mean_a, torch::Tensor& var_a, double n_b, const torch::Tensor& mean_b,
                    const torch::Tensor& var_b) {
  const double n = *n_a + n_b;
  const torch::Tensor delta = mean_b - mean_a;
  const torch::Tensor m2 = var_a * *n_a + var_b * n_b + delta * delta * (*n_a * n_b / n);
  mean_a.add_(delta * (n_b / n));
  var_a.copy_(m2 / n);
  *n_a = n;
}

}  // namespace

TensorMirror::TensorMirror(const SignedPermutation& m) {
  if (m.empty()) return;
  index_ = torch::tensor(std::vector<int64_t>(m.index.begin(), m.index.end()), torch::kLong);
  sign_ = torch::tensor(m.sign, torch::kFloat32);
}

void NormalizerImpl::Accumulate(const torch::Tensor& batch) {
  torch::NoGradGuard no_grad;
  const int64_t dim = mean_.size(0);
  if (batch.dim() != 2 || batch.size(1) != dim)
    throw Error("normaliser: expected a batch of " + std::to_string(dim) + " columns, got " +
                std::to_string(batch.dim() == 2 ? batch.size(1) : -1));
  torch::Tensor x = batch.to(torch::kFloat64).contiguous();
  if (!mirror_.empty() && x.size(0) > 0) x = torch::cat({x, mirror_(x)}).contiguous();
  if (pending_.empty()) pending_.assign(1 + 2 * dim, 0.0);
  // Plain loops in a fixed order: ATen's parallel reductions round differently from one process to the
  // next for wide batches, and a resumed run must continue bit for bit.
  const int64_t rows = x.size(0);
  const double* px = x.data_ptr<double>();
  const double* shift = mean_.data_ptr<double>();
  double* s1 = pending_.data() + 1;
  double* s2 = s1 + dim;
  for (int64_t r = 0; r < rows; ++r)
    for (int64_t k = 0; k < dim; ++k) {
      const double d = px[r * dim + k] - shift[k];
      s1[k] += d;
      s2[k] += d * d;
    }
  pending_[0] += static_cast<double>(rows);
}

void NormalizerImpl::Fold(Distributed* dist) {
  torch::NoGradGuard no_grad;
  const int64_t dim = mean_.size(0);
  if (pending_.empty()) pending_.assign(1 + 2 * dim, 0.0);
  // One all-reduce of 1 + 2 dim numbers whatever the number of ranks; its sums are bitwise the same on every rank.
  torch::Tensor sums = torch::from_blob(pending_.data(), {1 + 2 * dim}, torch::kFloat64).clone();
  pending_.clear();
  if (dist) dist->AllReduceSum(sums);
  const double n_b = sums[0].item<double>();
  if (n_b == 0) return;
  const torch::Tensor mean_d = sums.slice(0, 1, 1 + dim) / n_b;  // batch mean - running mean
  const torch::Tensor mean_b = mean_ + mean_d;
  const torch::Tensor var_b = (sums.slice(0, 1 + dim) / n_b - mean_d * mean_d).clamp_min(0.0);
  double n_a = count_.item<double>();
  CombineMoments(&n_a, mean_, var_, n_b, mean_b, var_b);
  count_.fill_(n_a);
}

torch::Tensor NormalizerImpl::std() const { return (var_ + eps_ * eps_).sqrt(); }

torch::Tensor NormalizerImpl::forward(const torch::Tensor& x) const {
  return ((x - mean_.to(x.dtype())) / std().to(x.dtype())).clamp(-10.0, 10.0);
}

MlpImpl::MlpImpl(int in, const std::vector<int>& hidden, int out, Activation activation, bool layer_norm,
                 double last_gain)
    : activation_(activation), layer_norm_(layer_norm) {
  int prev = in;
  std::vector<int> sizes = hidden;
  sizes.push_back(out);
  for (size_t i = 0; i < sizes.size(); ++i) {
    auto lin = register_module("linear" + std::to_string(i), torch::nn::Linear(prev, sizes[i]));
    // Orthogonal init (as rsl_rl-style PPO code): sqrt(2) on hidden layers, a small gain on the output.
    torch::NoGradGuard g;
    torch::nn::init::orthogonal_(lin->weight, i + 1 < sizes.size() ? std::sqrt(2.0) : last_gain);
    lin->bias.zero_();
    linears_.push_back(lin);
    if (layer_norm && i + 1 < sizes.size())
      norms_.push_back(register_module("norm" + std::to_string(i), torch::nn::LayerNorm(torch::nn::LayerNormOptions({sizes[i]}))));
    prev = sizes[i];
  }
}

torch::Tensor MlpImpl::forward(torch::Tensor x) {
  for (size_t i = 0; i < linears_.size(); ++i) {
    x = linears_[i]->forward(x);
    if (i + 1 == linears_.size()) break;
    if (layer_norm_) x = norms_[i]->forward(x);
    switch (activation_) {
      case Activation::kSilu: x = torch::silu(x); break;
      case Activation::kElu: x = torch::elu(x); break;
      case Activation::kRelu: x = torch::relu(x); break;
      case Activation::kTanh: x = torch::tanh(x); break;
    }
  }
  return x;
}

double MlpImpl::MacsPerSample() const {
  double macs = 0;
  for (const auto& l : linears_) macs += static_cast<double>(l->weight.size(0)) * l->weight.size(1);
  return macs;
}

ActorCriticImpl::ActorCriticImpl(int actor_obs, int critic_obs, int actions, const NetworkConfig& c,
                                 const std::vector<int64_t>& estimator_columns)
    : shared_normalizer(false) {
  const int estimated = static_cast<int>(estimator_columns.size());
  actor = register_module("actor",
                          Mlp(actor_obs + estimated, c.actor_hidden, actions, c.activation, c.layer_norm, 0.01));
  critic = register_module("critic", Mlp(critic_obs, c.critic_hidden, 1, c.activation, c.layer_norm, 1.0));
  actor_norm = register_module("actor_norm", Normalizer(actor_obs));
  critic_norm = register_module("critic_norm", Normalizer(critic_obs));
  log_std = register_parameter("log_std", torch::full({actions}, std::log(c.init_std)));
  // Registered last: the other networks draw the same initial weights with or without an estimator.
  if (estimated > 0) {
    for (int64_t col : estimator_columns)
      if (col < 0 || col >= critic_obs)
        throw Error("network.estimator_targets: column " + std::to_string(col) + " is outside the critic's " +
                    std::to_string(critic_obs) + " columns");
    estimator = register_module(
        "estimator", Mlp(actor_obs, c.estimator_hidden, estimated, c.activation, c.layer_norm, 1.0));
    this->estimator_columns = torch::tensor(estimator_columns, torch::kLong);
    estimator_coef = c.estimator_coef;
  }
}

torch::Tensor ActorCriticImpl::ActionMean(const torch::Tensor& actor_obs, torch::Tensor* estimate) {
  if (!has_estimator()) return actor->forward(actor_obs);
  const torch::Tensor e = estimator->forward(actor_obs);
  if (estimate) *estimate = e;
  return actor->forward(torch::cat({actor_obs, e.detach()}, -1));
}

torch::Tensor ActorCriticImpl::EstimatorLoss(const torch::Tensor& estimate, const torch::Tensor& critic_obs) {
  return (estimate - critic_obs.index_select(-1, estimator_columns).detach()).pow(2).mean();
}

torch::Tensor ActorCriticImpl::LogProb(const torch::Tensor& mean, const torch::Tensor& actions) const {
  const torch::Tensor var = (2 * log_std).exp();
  return (-(actions - mean).pow(2) / (2 * var) - log_std - 0.5 * std::log(2 * M_PI)).sum(-1);
}

torch::Tensor ActorCriticImpl::Entropy() const { return (log_std + 0.5 * std::log(2 * M_PI * M_E)).sum(); }

torch::Tensor GaussianKl(const torch::Tensor& mu_p, const torch::Tensor& std_p, const torch::Tensor& mu_q,
                         const torch::Tensor& std_q) {
  return (torch::log(std_q / std_p) + (std_p.pow(2) + (mu_p - mu_q).pow(2)) / (2 * std_q.pow(2)) - 0.5).sum(-1);
}

}  // namespace mimicpool
