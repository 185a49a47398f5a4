#include "trainer/torch/ppo.h"

#include <cmath>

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

UpdateStats Ppo::Update(RolloutStorage& s, const ExtraLoss& extra, double rl_scale) {
  UpdateStats stats;
  const int64_t total = static_cast<int64_t>(s.steps) * s.envs;
  const int64_t mb_size = total / config_.minibatches;
  auto flat = [&](const torch::Tensor& x) { return x.reshape({total, -1}); };
  // Observations are stored normalised (by the statistics in force when they were collected).
  const torch::Tensor actor_obs = flat(s.actor_obs);
  const torch::Tensor critic_obs = s.shared_obs ? actor_obs : flat(s.critic_obs);
  const torch::Tensor actions = flat(s.actions);
  const torch::Tensor old_log_probs = s.log_probs.reshape({total});
  const torch::Tensor old_values = s.values.reshape({total});
  const torch::Tensor returns = s.returns.reshape({total});
  torch::Tensor advantages = s.advantages.reshape({total});
  advantages = dist_ ? NormalizeAdvantagesGlobally(advantages) : (advantages - advantages.mean()) / (advantages.std() + 1e-8);
  const torch::Tensor old_mu = flat(s.mu), old_sigma = flat(s.sigma);

  // The KL-adaptive rate is PPO's trust region; a pure regression (DAgger, rl_scale 0) keeps its rate.
  const bool adapt = config_.adaptive_lr && config_.desired_kl > 0 && rl_scale > 0;
  const bool augment = config_.symmetry_augment();
  if (config_.symmetry != "none" && (actor_mirror_.empty() || critic_mirror_.empty() || action_mirror_.empty()))
    throw Error("ppo.symmetry = \"" + config_.symmetry + "\" but no mirror was given (Ppo::SetMirror)");
  for (int epoch = 0; epoch < config_.epochs; ++epoch) {
    const torch::Tensor perm = torch::randperm(total, torch::kLong);
    for (int b = 0; b < config_.minibatches; ++b) {
      const torch::Tensor idx = perm.slice(0, b * mb_size, (b + 1) * mb_size);
      torch::Tensor obs_b = actor_obs.index_select(0, idx), act_b = actions.index_select(0, idx);
      torch::Tensor critic_b = s.shared_obs ? obs_b : critic_obs.index_select(0, idx);
      torch::Tensor adv = advantages.index_select(0, idx), ret = returns.index_select(0, idx);
      torch::Tensor old_lp = old_log_probs.index_select(0, idx), ov = old_values.index_select(0, idx);
      if (augment) {
        // The mirrored half reuses the advantages, returns and old log-probabilities of its originals (a
        // mirror-symmetric task has the same ones).
        obs_b = torch::cat({obs_b, actor_mirror_(obs_b)});
        critic_b = s.shared_obs ? obs_b : torch::cat({critic_b, critic_mirror_(critic_b)});
        act_b = torch::cat({act_b, action_mirror_(act_b)});
        adv = adv.repeat({2});
        ret = ret.repeat({2});
        old_lp = old_lp.repeat({2});
        ov = ov.repeat({2});
      }
      // The mirror loss's pass over the mirrored rows rides in the same actor pass as the samples (one pass
      // over twice the rows: every layer works row by row, so the numbers are those of two passes).
      const bool mirror_rows = config_.symmetry_loss() && !augment;
      const torch::Tensor mean_all =
          model_->ActionMean(mirror_rows ? torch::cat({obs_b, actor_mirror_(obs_b)}) : obs_b);
      // The samples themselves (the mirrored half, if any, follows them).
      const torch::Tensor mean = augment || mirror_rows ? mean_all.narrow(0, 0, mb_size) : mean_all;
      const torch::Tensor std = model_->Std().expand_as(mean);
      const torch::Tensor log_prob = model_->LogProb(augment ? mean_all : mean, act_b);
      const torch::Tensor value = model_->Value(critic_b);

      // KL between the rollout policy and the current one, for the adaptive learning rate.
      double kl = 0;
      {
        torch::NoGradGuard ng;
        kl = GaussianKl(old_mu.index_select(0, idx), old_sigma.index_select(0, idx), mean, std).mean().item<double>();
      }

      const torch::Tensor ratio = torch::exp(log_prob - old_lp);
      const torch::Tensor surrogate =
          -torch::min(adv * ratio, adv * torch::clamp(ratio, 1.0 - config_.clip, 1.0 + config_.clip)).mean();
      torch::Tensor value_loss;
      if (config_.clip_value) {
        const torch::Tensor clipped = ov + (value - ov).clamp(-config_.clip, config_.clip);
        value_loss = torch::max((value - ret).pow(2), (clipped - ret).pow(2)).mean();
      } else {
        value_loss = (value - ret).pow(2).mean();
      }
      const torch::Tensor entropy = model_->Entropy();
      torch::Tensor loss = rl_scale * (surrogate + config_.value_coef * value_loss - config_.entropy_coef * entropy);
      torch::Tensor symmetry_loss;
      if (config_.symmetry_loss()) {
        // rsl_rl's mirror loss: the action for the mirrored observation should be the mirrored action (the
        // target is detached, so the loss pulls the mirrored half towards the original's mirror).
        const torch::Tensor mirrored_mean = mean_all.narrow(0, mb_size, mb_size);
        symmetry_loss = (mirrored_mean - action_mirror_(mean).detach()).pow(2).mean();
        loss = loss + config_.symmetry_coef * symmetry_loss;
      } else if (augment) {
        // Logged only: how far the policy is from mirror-symmetric.
        torch::NoGradGuard ng;
        symmetry_loss = (mean_all.narrow(0, mb_size, mb_size) - action_mirror_(mean)).pow(2).mean();
      }
      ExtraTerms terms;
      if (extra) {
        terms = extra(idx, mean, std);
        loss = loss + terms.loss;
      }
      ++stats.minibatches;
      optimizer_.ZeroGrad();
      bool bad = !std::isfinite(loss.item<double>());
      if (!bad) loss.backward();
      bool kl_ok = std::isfinite(kl);
      // Across processes: average the gradients and agree on the KL and on skipping (one all-reduce).
      if (dist_) SyncGradients(&kl, &kl_ok, &bad);
      if (kl_ok) {
        stats.kl += kl;
        if (adapt && config_.lr_rule == "minibatch") AdaptRate(kl);
      }
      if (!bad) {
        const double norm = optimizer_.ClipGradNorm(config_.max_grad_norm);
        bad = !std::isfinite(norm);
      }
      if (bad) {
        // A NaN/inf never reaches the weights (or a checkpoint): skip this minibatch.
        optimizer_.ZeroGrad();
        ++stats.bad_updates;
        if (++consecutive_bad_ > config_.max_bad_updates)
          throw Error("training stopped: " + std::to_string(consecutive_bad_) +
                      " consecutive updates had a NaN or infinite loss or gradient (learning rate " +
                      std::to_string(learning_rate()) + "); the last checkpoint is intact");
        continue;
      }
      consecutive_bad_ = 0;
      optimizer_.Step();
      stats.surrogate_loss += surrogate.item<double>();
      stats.value_loss += value_loss.item<double>();
      stats.entropy += entropy.item<double>();
      stats.teacher_kl += terms.teacher_kl;
      stats.imitation_mse += terms.imitation_mse;
      if (symmetry_loss.defined()) stats.symmetry_loss += symmetry_loss.item<double>();
    }
  }
  const int good = std::max(1, stats.minibatches - stats.bad_updates);
  stats.surrogate_loss /= good;
  stats.value_loss /= good;
  stats.entropy /= good;
  stats.teacher_kl /= good;
  stats.imitation_mse /= good;
  stats.symmetry_loss /= good;
  stats.kl /= std::max(1, stats.minibatches);
  stats.learning_rate = learning_rate();  // the rate this update used (the minibatch rule: the last minibatch's)
  if (adapt && config_.lr_rule == "iteration") {
    // The KL of the whole update (rollout policy against the final one, over all samples) sets the next rate.
    torch::NoGradGuard ng;
    double sum = 0;
    for (int b = 0; b < config_.minibatches; ++b) {
      // Contiguous row blocks (views, no gather) bound the forward pass's memory as the minibatches do.
      const int64_t from = static_cast<int64_t>(b) * mb_size;
      const torch::Tensor mean = model_->ActionMean(actor_obs.narrow(0, from, mb_size));
      sum += GaussianKl(old_mu.narrow(0, from, mb_size), old_sigma.narrow(0, from, mb_size), mean,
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
    stats.kl = sum / n;
    if (std::isfinite(stats.kl)) AdaptRate(stats.kl);
  }
  if (dist_) {
    // The logged losses are the means over ranks (KL, rate and skips are already global).
    torch::Tensor v = torch::tensor({stats.surrogate_loss, stats.value_loss, stats.entropy, stats.teacher_kl,
                                     stats.imitation_mse, stats.symmetry_loss},
                                    torch::kFloat64);
    dist_->AllReduceSum(v);
    v /= dist_->world();
    stats.surrogate_loss = v[0].item<double>();
    stats.value_loss = v[1].item<double>();
    stats.entropy = v[2].item<double>();
    stats.teacher_kl = v[3].item<double>();
    stats.imitation_mse = v[4].item<double>();
    stats.symmetry_loss = v[5].item<double>();
  }
  return stats;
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
