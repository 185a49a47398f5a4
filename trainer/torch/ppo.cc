#include "trainer/torch/ppo.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "envs/common/error.h"
#include "trainer/torch/distributed.h"

namespace mimicpool {

RolloutStorage::RolloutStorage(int t, int n, int actor_dim, int critic_dim, int action_dim, bool shared)
    : steps(t), envs(n), shared_obs(shared) {
  actor_obs = torch::zeros({t, n, actor_dim});
  if (!shared) critic_obs = torch::zeros({t, n, critic_dim});
  actions = torch::zeros({t, n, action_dim});
  mu = torch::zeros({t, n, action_dim});
  sigma = torch::zeros({t, n, action_dim});
  log_probs = torch::zeros({t, n});
  values = torch::zeros({t, n});
  rewards = torch::zeros({t, n});
  dones = torch::zeros({t, n});
}

void ComputeGae(const torch::Tensor& rewards, const torch::Tensor& values, const torch::Tensor& dones,
                const torch::Tensor& last_values, double gamma, double lam, torch::Tensor* returns,
                torch::Tensor* advantages) {
  const int64_t t_max = rewards.size(0);
  *advantages = torch::zeros_like(rewards);
  torch::Tensor gae = torch::zeros_like(last_values);
  for (int64_t t = t_max - 1; t >= 0; --t) {
    const torch::Tensor next_value = t == t_max - 1 ? last_values : values[t + 1];
    const torch::Tensor not_done = 1.0 - dones[t];
    const torch::Tensor delta = rewards[t] + gamma * next_value * not_done - values[t];
    gae = delta + gamma * lam * not_done * gae;
    (*advantages)[t] = gae;
  }
  *returns = *advantages + values;
}

Ppo::Ppo(ActorCritic model, const PpoConfig& config, Distributed* dist)
    : model_(model),
      config_(config),
      // Three floats follow the gradients for SyncGradients' all-reduce.
      optimizer_(model->parameters(), config.learning_rate, kSyncExtras),
      dist_(dist) {}

void Ppo::SetMirror(const SignedPermutation& actor, const SignedPermutation& critic, const SignedPermutation& action) {
  actor_mirror_ = TensorMirror(actor);
  critic_mirror_ = TensorMirror(critic);
  action_mirror_ = TensorMirror(action);
}

torch::Tensor SurrogateLoss(const torch::Tensor& log_prob, const torch::Tensor& old_log_prob,
                            const torch::Tensor& advantages, double clip) {
  const torch::Tensor ratio = torch::exp(log_prob - old_log_prob);
  return -torch::min(advantages * ratio, advantages * torch::clamp(ratio, 1.0 - clip, 1.0 + clip)).mean();
}

torch::Tensor ValueLoss(const torch::Tensor& value, const torch::Tensor& returns) {
  return (value - returns).pow(2).mean();
}

torch::Tensor ClippedValueLoss(const torch::Tensor& value, const torch::Tensor& old_value, const torch::Tensor& returns,
                               double clip) {
  const torch::Tensor clipped = old_value + (value - old_value).clamp(-clip, clip);
  return torch::max((value - returns).pow(2), (clipped - returns).pow(2)).mean();
}

torch::Tensor MirrorLoss(const torch::Tensor& mirrored_mean, const torch::Tensor& mean,
                         const TensorMirror& action_mirror) {
  return (mirrored_mean - action_mirror(mean).detach()).pow(2).mean();
}

torch::Tensor PpoLoss(const torch::Tensor& surrogate, const torch::Tensor& value_loss, const torch::Tensor& entropy,
                      const PpoConfig& config, double rl_scale) {
  return rl_scale * (surrogate + config.value_coef * value_loss - config.entropy_coef * entropy);
}

struct Ppo::Samples {
  int64_t total = 0, mb_size = 0;
  bool shared_obs = false;
  // Observations are stored normalised (by the statistics in force when they were collected).
  torch::Tensor actor_obs, critic_obs, actions, old_log_probs, old_values, returns, advantages, old_mu, old_sigma;
};

struct Ppo::Minibatch {
  torch::Tensor obs, critic, actions, advantages, returns, old_log_probs, old_values;
};

struct Ppo::Losses {
  torch::Tensor loss, surrogate, value, entropy;
  torch::Tensor symmetry;  // undefined without a symmetry setting
  torch::Tensor estimator;  // undefined without a state estimator
  ExtraTerms extra;
  double kl = 0;  // rollout policy against the current one, for the adaptive learning rate
};

void Ppo::InitStorage(int steps, int envs, int actor_dim, int critic_dim, int action_dim, bool shared_obs) {
  storage_ = std::make_unique<RolloutStorage>(steps, envs, actor_dim, critic_dim, action_dim, shared_obs);
}

torch::Tensor Ppo::Act(int t, const torch::Tensor& actor_obs, const torch::Tensor& critic_obs) {
  torch::NoGradGuard no_grad;
  RolloutStorage& s = *storage_;
  s.actor_obs[t].copy_(actor_obs);
  if (!s.shared_obs) s.critic_obs[t].copy_(critic_obs);
  const torch::Tensor mean = model_->ActionMean(actor_obs);
  const torch::Tensor std = model_->Std().expand_as(mean);
  const torch::Tensor actions = (mean + std * torch::randn_like(mean)).contiguous();
  s.actions[t].copy_(actions);
  s.mu[t].copy_(mean);
  s.sigma[t].copy_(std);
  s.log_probs[t].copy_(model_->LogProb(mean, actions));
  s.values[t].copy_(model_->Value(critic_obs));
  return actions;
}

void Ppo::ProcessEnvStep(int t, const torch::Tensor& reward, const torch::Tensor& terminated,
                         const torch::Tensor& truncated) {
  RolloutStorage& s = *storage_;
  s.rewards[t].copy_(reward + config_.gamma * s.values[t] * truncated);
  s.dones[t].copy_(torch::clamp(terminated + truncated, 0, 1));
}

void Ppo::ComputeReturns(const torch::Tensor& last_critic_obs) {
  torch::NoGradGuard no_grad;
  RolloutStorage& s = *storage_;
  ComputeGae(s.rewards, s.values, s.dones, model_->Value(last_critic_obs), config_.gamma, config_.lam, &s.returns,
             &s.advantages);
}

UpdateStats Ppo::Update(RolloutStorage& s, const ExtraLoss& extra, double rl_scale) {
  const Samples all = Flatten(s);
  // The KL-adaptive rate is PPO's trust region; a pure regression (DAgger, rl_scale 0) keeps its rate.
  const bool adapt = config_.adaptive_lr && config_.desired_kl > 0 && rl_scale > 0;
  if (config_.symmetry != Symmetry::kNone && (actor_mirror_.empty() || critic_mirror_.empty() || action_mirror_.empty()))
    throw Error(std::string("ppo.symmetry = \"") + kSymmetryNames.Name(config_.symmetry) +
                "\" but no mirror was given (Ppo::SetMirror)");
  UpdateStats stats;
  for (int epoch = 0; epoch < config_.epochs; ++epoch) {
    const torch::Tensor perm = torch::randperm(all.total, torch::kLong);
    for (int b = 0; b < config_.minibatches; ++b) {
      const torch::Tensor idx = perm.slice(0, b * all.mb_size, (b + 1) * all.mb_size);
      const Losses l = MinibatchLosses(all, idx, extra, rl_scale);
      ++stats.minibatches;
      if (!Step(l.loss, l.kl, adapt, &stats)) continue;
      stats.surrogate_loss += l.surrogate.item<double>();
      stats.value_loss += l.value.item<double>();
      stats.entropy += l.entropy.item<double>();
      stats.teacher_kl += l.extra.teacher_kl;
      stats.imitation_mse += l.extra.imitation_mse;
      if (l.symmetry.defined()) stats.symmetry_loss += l.symmetry.item<double>();
      if (l.estimator.defined()) stats.estimator_loss += l.estimator.item<double>();
    }
  }
  const int good = std::max(1, stats.minibatches - stats.bad_updates);
  stats.surrogate_loss /= good;
  stats.value_loss /= good;
  stats.entropy /= good;
  stats.teacher_kl /= good;
  stats.imitation_mse /= good;
  stats.symmetry_loss /= good;
  stats.estimator_loss /= good;
  stats.kl /= std::max(1, stats.minibatches);
  stats.learning_rate = learning_rate();  // the rate this update used (the minibatch rule: the last minibatch's)
  if (adapt && config_.lr_rule == LrRule::kIteration) {
    // The KL of the whole update (rollout policy against the final one, over all samples) sets the next rate.
    stats.kl = UpdateKl(all);
    if (std::isfinite(stats.kl)) AdaptRate(stats.kl);
  }
  if (dist_) AverageOverRanks(&stats);
  return stats;
}

Ppo::Samples Ppo::Flatten(const RolloutStorage& s) {
  Samples a;
  a.total = static_cast<int64_t>(s.steps) * s.envs;
  a.mb_size = a.total / config_.minibatches;
  a.shared_obs = s.shared_obs;
  auto flat = [&](const torch::Tensor& x) { return x.reshape({a.total, -1}); };
  a.actor_obs = flat(s.actor_obs);
  a.critic_obs = s.shared_obs ? a.actor_obs : flat(s.critic_obs);
  a.actions = flat(s.actions);
  a.old_log_probs = s.log_probs.reshape({a.total});
  a.old_values = s.values.reshape({a.total});
  a.returns = s.returns.reshape({a.total});
  const torch::Tensor adv = s.advantages.reshape({a.total});
  a.advantages = dist_ ? NormalizeAdvantagesGlobally(adv) : (adv - adv.mean()) / (adv.std() + 1e-8);
  a.old_mu = flat(s.mu);
  a.old_sigma = flat(s.sigma);
  return a;
}

Ppo::Minibatch Ppo::Gather(const Samples& all, const torch::Tensor& idx) const {
  Minibatch m;
  m.obs = all.actor_obs.index_select(0, idx);
  m.actions = all.actions.index_select(0, idx);
  m.critic = all.shared_obs ? m.obs : all.critic_obs.index_select(0, idx);
  m.advantages = all.advantages.index_select(0, idx);
  m.returns = all.returns.index_select(0, idx);
  m.old_log_probs = all.old_log_probs.index_select(0, idx);
  m.old_values = all.old_values.index_select(0, idx);
  if (config_.symmetry_augment()) {
    // The mirrored half reuses the advantages, returns and old log-probabilities of its originals (a
    // mirror-symmetric task has the same ones).
    m.obs = torch::cat({m.obs, actor_mirror_(m.obs)});
    m.critic = all.shared_obs ? m.obs : torch::cat({m.critic, critic_mirror_(m.critic)});
    m.actions = torch::cat({m.actions, action_mirror_(m.actions)});
    m.advantages = m.advantages.repeat({2});
    m.returns = m.returns.repeat({2});
    m.old_log_probs = m.old_log_probs.repeat({2});
    m.old_values = m.old_values.repeat({2});
  }
  return m;
}

Ppo::Losses Ppo::MinibatchLosses(const Samples& all, const torch::Tensor& idx, const ExtraLoss& extra,
                                 double rl_scale) {
  const Minibatch m = Gather(all, idx);
  const bool augment = config_.symmetry_augment();
  // The mirror loss's pass over the mirrored rows rides in the same actor pass as the samples (one pass over
  // twice the rows: every layer works row by row, so the numbers are those of two passes).
  const bool mirror_rows = config_.symmetry_loss() && !augment;
  torch::Tensor estimate;  // the state estimator's, if the model has one
  const torch::Tensor mean_all =
      model_->ActionMean(mirror_rows ? torch::cat({m.obs, actor_mirror_(m.obs)}) : m.obs, &estimate);
  // The samples themselves (the mirrored half, if any, follows them).
  const torch::Tensor mean = augment || mirror_rows ? mean_all.narrow(0, 0, all.mb_size) : mean_all;
  const torch::Tensor std = model_->Std().expand_as(mean);
  const torch::Tensor log_prob = model_->LogProb(augment ? mean_all : mean, m.actions);
  const torch::Tensor value = model_->Value(m.critic);

  Losses l;
  {
    torch::NoGradGuard ng;
    l.kl = GaussianKl(all.old_mu.index_select(0, idx), all.old_sigma.index_select(0, idx), mean, std)
               .mean()
               .item<double>();
  }
  l.surrogate = SurrogateLoss(log_prob, m.old_log_probs, m.advantages, config_.clip);
  l.value = config_.clip_value ? ClippedValueLoss(value, m.old_values, m.returns, config_.clip)
                               : ValueLoss(value, m.returns);
  l.entropy = model_->Entropy();
  l.loss = PpoLoss(l.surrogate, l.value, l.entropy, config_, rl_scale);
  if (config_.symmetry_loss()) {
    l.symmetry = MirrorLoss(mean_all.narrow(0, all.mb_size, all.mb_size), mean, action_mirror_);
    l.loss = l.loss + config_.symmetry_coef * l.symmetry;
  } else if (augment) {
    // Logged only: how far the policy is from mirror-symmetric.
    torch::NoGradGuard ng;
    l.symmetry = MirrorLoss(mean_all.narrow(0, all.mb_size, all.mb_size), mean, action_mirror_);
  }
  if (model_->has_estimator()) {
    // Supervised on the critic's privileged rows of the same samples; with augmentation, on the mirrored ones too.
    l.estimator = model_->EstimatorLoss(mirror_rows ? estimate.narrow(0, 0, all.mb_size) : estimate, m.critic);
    l.loss = l.loss + model_->estimator_coef * l.estimator;
  }
  if (extra) {
    l.extra = extra(idx, mean, std);
    l.loss = l.loss + l.extra.loss;
  }
  return l;
}

bool Ppo::Step(const torch::Tensor& loss, double kl, bool adapt, UpdateStats* stats) {
  optimizer_.ZeroGrad();
  bool bad = !std::isfinite(loss.item<double>());
  if (!bad) loss.backward();
  bool kl_ok = std::isfinite(kl);
  // Across processes: average the gradients and agree on the KL and on skipping (one all-reduce).
  if (dist_) SyncGradients(&kl, &kl_ok, &bad);
  if (kl_ok) {
    stats->kl += kl;
    if (adapt && config_.lr_rule == LrRule::kMinibatch) AdaptRate(kl);
  }
  if (!bad) {
    const double norm = optimizer_.ClipGradNorm(config_.max_grad_norm);
    bad = !std::isfinite(norm);
  }
  if (bad) {
    // A NaN/inf never reaches the weights (or a checkpoint): skip this minibatch.
    optimizer_.ZeroGrad();
    ++stats->bad_updates;
    if (++consecutive_bad_ > config_.max_bad_updates)
      throw Error("training stopped: " + std::to_string(consecutive_bad_) +
                  " consecutive updates had a NaN or infinite loss or gradient (learning rate " +
                  std::to_string(learning_rate()) + "); the last checkpoint is intact");
    return false;
  }
  consecutive_bad_ = 0;
  optimizer_.Step();
  return true;
}

double Ppo::UpdateKl(const Samples& all) {
  torch::NoGradGuard ng;
  const int64_t mb_size = all.mb_size;
  double sum = 0;
  for (int b = 0; b < config_.minibatches; ++b) {
    // Contiguous row blocks (views, no gather) bound the forward pass's memory as the minibatches do.
    const int64_t from = static_cast<int64_t>(b) * mb_size;
    const torch::Tensor mean = model_->ActionMean(all.actor_obs.narrow(0, from, mb_size));
    sum += GaussianKl(all.old_mu.narrow(0, from, mb_size), all.old_sigma.narrow(0, from, mb_size), mean,
                      model_->Std().expand_as(mean))
               .sum()
               .item<double>();
  }
  double n = static_cast<double>(config_.minibatches * mb_size);
  if (dist_) {
    torch::Tensor v = torch::tensor({sum, n}, torch::kFloat64);
    dist_->AllReduceSum(v);
    sum = v[0].item<double>();
    n = v[1].item<double>();
  }
  return sum / n;
}

void Ppo::AverageOverRanks(UpdateStats* stats) {
  // The KL, the rate and the skips are already global.
  torch::Tensor v = torch::tensor({stats->surrogate_loss, stats->value_loss, stats->entropy, stats->teacher_kl,
                                   stats->imitation_mse, stats->symmetry_loss, stats->estimator_loss},
                                  torch::kFloat64);
  dist_->AllReduceSum(v);
  v /= dist_->world();
  stats->surrogate_loss = v[0].item<double>();
  stats->value_loss = v[1].item<double>();
  stats->entropy = v[2].item<double>();
  stats->teacher_kl = v[3].item<double>();
  stats->imitation_mse = v[4].item<double>();
  stats->symmetry_loss = v[5].item<double>();
  stats->estimator_loss = v[6].item<double>();
}

void Ppo::AdaptRate(double kl) {
  if (kl > 2.0 * config_.desired_kl)
    set_learning_rate(std::max(config_.lr_min, learning_rate() / 1.5));
  else if (kl < 0.5 * config_.desired_kl && kl > 0.0)
    set_learning_rate(std::min(config_.lr_max, learning_rate() * 1.5));
}

torch::Tensor Ppo::NormalizeAdvantagesGlobally(const torch::Tensor& a) {
  // Mean and unbiased std of all ranks' advantages together, in two exact passes.
  torch::Tensor sums = torch::stack({a.to(torch::kFloat64).sum(), torch::tensor(static_cast<double>(a.numel()), torch::kFloat64)});
  dist_->AllReduceSum(sums);
  const double n = sums[1].item<double>(), mean = sums[0].item<double>() / n;
  torch::Tensor sq = (a.to(torch::kFloat64) - mean).pow(2).sum().reshape({1});
  dist_->AllReduceSum(sq);
  const double std = std::sqrt(sq.item<double>() / std::max(1.0, n - 1));
  return (a - mean) / (std + 1e-8);
}

void Ppo::SyncGradients(double* kl, bool* kl_ok, bool* bad) {
  // The gradients are one flat buffer; the KL, whether it was finite, and whether this rank's loss or
  // gradient was bad ride in its last three floats (one all-reduce, no copies).
  torch::Tensor& bucket = optimizer_.grads();
  const int64_t n = bucket.numel();
  if (*bad) bucket.zero_();
  float* tail = bucket.data_ptr<float>() + n - kSyncExtras;
  tail[0] = *kl_ok ? static_cast<float>(*kl) : 0.0f;
  tail[1] = *kl_ok ? 1.0f : 0.0f;
  tail[2] = *bad ? 1.0f : 0.0f;
  dist_->AllReduceSum(bucket);
  const float kl_count = tail[1];
  *kl_ok = kl_count > 0;
  *kl = *kl_ok ? tail[0] / kl_count : 0.0;
  *bad = tail[2] > 0;
  if (*bad) return;
  bucket.div_(static_cast<double>(dist_->world()));
}

}  // namespace mimicpool
