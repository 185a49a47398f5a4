// PPO pieces on hand-computed cases: GAE, the normaliser, the Gaussian KL, the KL weight schedule, the rate rules.
#include "trainer/torch/ppo.h"

#include <gtest/gtest.h>

#include <cmath>
#include <utility>

#include "envs/common/config.h"
#include "test_util.h"
#include "trainer/torch/policy.h"
#include "trainer/torch/runner.h"
#include "trainer/train_config.h"

namespace mimicpool {
namespace {

TEST(Gae, MatchesAHandComputedExample) {
  // One env, three steps; a termination after step 1 (index 1) cuts the bootstrap.
  const double g = 0.9, l = 0.8;
  torch::Tensor rewards = torch::tensor({1.0f, 2.0f, 3.0f}).reshape({3, 1});
  torch::Tensor values = torch::tensor({0.5f, 1.0f, 1.5f}).reshape({3, 1});
  torch::Tensor dones = torch::tensor({0.0f, 1.0f, 0.0f}).reshape({3, 1});
  torch::Tensor last = torch::tensor({2.0f});
  torch::Tensor ret, adv;
  ComputeGae(rewards, values, dones, last, g, l, &ret, &adv);
  const double d2 = 3 + g * 2.0 - 1.5;          // step 2 bootstraps from the last value
  const double a2 = d2;
  const double d1 = 2 + 0 - 1.0;                // done: no bootstrap
  const double a1 = d1;                         // and no carry from step 2
  const double d0 = 1 + g * 1.0 - 0.5;
  const double a0 = d0 + g * l * a1;
  EXPECT_NEAR(adv[0][0].item<double>(), a0, 1e-6);
  EXPECT_NEAR(adv[1][0].item<double>(), a1, 1e-6);
  EXPECT_NEAR(adv[2][0].item<double>(), a2, 1e-6);
  EXPECT_NEAR(ret[0][0].item<double>(), a0 + 0.5, 1e-6);
}

TEST(Normalizer, ChanUpdateEqualsTheStatisticsOfAllSamples) {
  torch::manual_seed(0);
  Normalizer n(3);
  const torch::Tensor a = torch::randn({100, 3}) * 2 + 1, b = torch::randn({37, 3}) * 0.5 - 3;
  n->Update(a);
  n->Update(b);
  const torch::Tensor all = torch::cat({a, b}).to(torch::kFloat64);
  EXPECT_TRUE(torch::allclose(n->mean(), all.mean(0), 1e-9, 1e-9));
  EXPECT_TRUE(torch::allclose(n->std(), (all.var(0, false) + 1e-4).sqrt(), 1e-9, 1e-9));
  EXPECT_DOUBLE_EQ(n->count(), 137);
  const torch::Tensor z = n->forward(all.to(torch::kFloat32));
  EXPECT_LT(z.mean(0).abs().max().item<double>(), 1e-4);
}

TEST(GaussianKl, ZeroForEqualAndMatchesTheClosedForm) {
  const torch::Tensor mu = torch::tensor({{0.1f, -0.3f}}), sd = torch::tensor({{0.5f, 2.0f}});
  EXPECT_NEAR(GaussianKl(mu, sd, mu, sd).item<double>(), 0.0, 1e-7);
  // KL(N(0,1) || N(1,2)) = log 2 + (1 + 1) / 8 - 0.5 per dim.
  const torch::Tensor kl = GaussianKl(torch::tensor({{0.0f}}), torch::tensor({{1.0f}}), torch::tensor({{1.0f}}), torch::tensor({{2.0f}}));
  EXPECT_NEAR(kl.item<double>(), std::log(2.0) + 2.0 / 8.0 - 0.5, 1e-6);
}

TEST(GaussianKl, GradientPullsTheStudentTowardsTheTeacher) {
  torch::Tensor mu = torch::tensor({0.0f, 1.0f}, torch::requires_grad());
  torch::Tensor log_std = torch::tensor({0.0f, 0.0f}, torch::requires_grad());
  const torch::Tensor t_mu = torch::tensor({0.5f, 0.5f}), t_sd = torch::tensor({0.5f, 2.0f});
  GaussianKl(mu, log_std.exp(), t_mu, t_sd).backward();
  // Gradient descent moves mu towards the teacher's mean and std towards the teacher's std.
  EXPECT_LT(mu.grad()[0].item<double>(), 0);   // mu 0 -> 0.5: increase
  EXPECT_GT(mu.grad()[1].item<double>(), 0);   // mu 1 -> 0.5: decrease
  EXPECT_GT(log_std.grad()[0].item<double>(), 0);  // std 1 -> 0.5: decrease
  EXPECT_LT(log_std.grad()[1].item<double>(), 0);  // std 1 -> 2: increase
}

TEST(KlLambda, ScheduleValues) {
  DistillConfig d;
  d.lambda_start = 0.1;
  d.lambda_end = 0.01;
  d.lambda_iterations = 1000;
  d.lambda_schedule = "cosine";
  EXPECT_NEAR(KlLambda(d, 0), 0.1, 1e-12);
  EXPECT_NEAR(KlLambda(d, 500), 0.055, 1e-12);
  EXPECT_NEAR(KlLambda(d, 1000), 0.01, 1e-12);
  EXPECT_NEAR(KlLambda(d, 4000), 0.01, 1e-12) << "stays at the floor (no compounding decay)";
  d.lambda_schedule = "linear";
  EXPECT_NEAR(KlLambda(d, 250), 0.1 - 0.09 * 0.25, 1e-12);
  d.method = "rl";
  EXPECT_EQ(KlLambda(d, 0), 0.0);
}

// The clipped surrogate and the value loss of `model` on the whole batch of `s` (advantages normalised as
// the update normalises them).
std::pair<double, double> Losses(ActorCritic& model, const RolloutStorage& s) {
  torch::NoGradGuard ng;
  const int64_t n = static_cast<int64_t>(s.steps) * s.envs;
  const torch::Tensor obs = s.actor_obs.reshape({n, -1});
  const torch::Tensor adv = (s.advantages.reshape({n}) - s.advantages.mean()) / (s.advantages.std() + 1e-8);
  const torch::Tensor ratio = torch::exp(model->LogProb(model->ActionMean(obs), s.actions.reshape({n, -1})) - s.log_probs.reshape({n}));
  const double surrogate = -torch::min(adv * ratio, adv * torch::clamp(ratio, 0.8, 1.2)).mean().item<double>();
  const double value = (model->Value(obs) - s.returns.reshape({n})).pow(2).mean().item<double>();
  return {surrogate, value};
}

TEST(Ppo, FirstMinibatchSeesZeroKlAndUpdatesImproveTheSurrogate) {
  torch::manual_seed(1);
  NetworkConfig nc;
  nc.actor_hidden = {16};
  nc.critic_hidden = {16};
  ActorCritic model(4, 4, 2, nc);
  model->shared_normalizer = true;
  PpoConfig pc;
  pc.epochs = 1;
  pc.minibatches = 1;
  pc.adaptive_lr = false;
  pc.learning_rate = 1e-3;
  pc.entropy_coef = 0;  // the actor's step follows the surrogate alone
  RolloutStorage s(8, 4, 4, 4, 2, true);
  s.actor_obs = torch::randn({8, 4, 4});
  {
    torch::NoGradGuard ng;
    const torch::Tensor mean = model->ActionMean(s.actor_obs.reshape({32, 4})).reshape({8, 4, 2});
    s.mu = mean;
    s.sigma = model->Std().expand_as(mean);
    s.actions = mean + s.sigma * torch::randn_like(mean);
    s.log_probs = model->LogProb(mean, s.actions);
    s.values = model->Value(s.actor_obs.reshape({32, 4})).reshape({8, 4});
  }
  s.rewards = torch::randn({8, 4});
  s.dones = torch::zeros({8, 4});
  ComputeGae(s.rewards, s.values, s.dones, torch::zeros({4}), 0.99, 0.95, &s.returns, &s.advantages);
  const auto [surrogate0, value0] = Losses(model, s);
  EXPECT_NEAR(surrogate0, 0.0, 1e-6) << "ratio 1 everywhere: minus the mean of normalised advantages";
  Ppo ppo(model, pc);
  const UpdateStats st = ppo.Update(s);
  EXPECT_EQ(st.bad_updates, 0);
  EXPECT_EQ(st.minibatches, 1);
  // The one minibatch is measured before its step, on the rollout policy itself.
  EXPECT_NEAR(st.kl, 0.0, 1e-9);
  EXPECT_NEAR(st.surrogate_loss, surrogate0, 1e-6);
  EXPECT_NEAR(st.value_loss, value0, 1e-5);
  // One Adam step lowers both losses on the batch it was taken on, and moves the policy away (KL > 0).
  const auto [surrogate1, value1] = Losses(model, s);
  EXPECT_LT(surrogate1, surrogate0 - 1e-4);
  EXPECT_LT(value1, value0);
  torch::NoGradGuard ng;
  const torch::Tensor mean1 = model->ActionMean(s.actor_obs.reshape({32, 4}));
  EXPECT_GT(GaussianKl(s.mu.reshape({32, 2}), s.sigma.reshape({32, 2}), mean1, model->Std().expand_as(mean1)).mean().item<double>(), 0);
}

// A rollout of `model` on random observations, with its own actions, values and GAE.
RolloutStorage SampledRollout(ActorCritic& model, int steps, int envs, int obs_dim, int act_dim) {
  RolloutStorage s(steps, envs, obs_dim, obs_dim, act_dim, true);
  s.actor_obs = torch::randn({steps, envs, obs_dim});
  {
    torch::NoGradGuard ng;
    const torch::Tensor mean =
        model->ActionMean(s.actor_obs.reshape({steps * envs, obs_dim})).reshape({steps, envs, act_dim});
    s.mu = mean;
    s.sigma = model->Std().expand_as(mean);
    s.actions = mean + s.sigma * torch::randn_like(mean);
    s.log_probs = model->LogProb(mean, s.actions);
    s.values = model->Value(s.actor_obs.reshape({steps * envs, obs_dim})).reshape({steps, envs});
  }
  s.rewards = torch::randn({steps, envs});
  s.dones = torch::zeros({steps, envs});
  ComputeGae(s.rewards, s.values, s.dones, torch::zeros({envs}), 0.99, 0.95, &s.returns, &s.advantages);
  return s;
}

TEST(Ppo, IterationRuleKeepsTheRateWithinAnUpdateAndAdaptsOnTheWholeUpdatesKl) {
  NetworkConfig nc;
  nc.actor_hidden = {16};
  nc.critic_hidden = {16};
  PpoConfig pc;
  pc.epochs = 3;
  pc.minibatches = 4;
  pc.learning_rate = 1e-3;
  pc.desired_kl = 1e-7;  // every update overshoots it: the rate falls
  double lr_after[2];
  for (int rule = 0; rule < 2; ++rule) {
    torch::manual_seed(3);
    ActorCritic model(4, 4, 2, nc);
    RolloutStorage s = SampledRollout(model, 8, 8, 4, 2);
    pc.lr_rule = rule == 0 ? "minibatch" : "iteration";
    Ppo ppo(model, pc);
    const UpdateStats st = ppo.Update(s);
    lr_after[rule] = ppo.learning_rate();
    if (rule == 1) {
      // All 12 minibatches ran at the starting rate; the update's KL (rollout policy against the final one,
      // over every sample) lowered it once.
      EXPECT_DOUBLE_EQ(st.learning_rate, 1e-3);
      EXPECT_DOUBLE_EQ(ppo.learning_rate(), 1e-3 / 1.5);
      torch::NoGradGuard ng;
      const torch::Tensor mean = model->ActionMean(s.actor_obs.reshape({64, 4}));
      const double kl = GaussianKl(s.mu.reshape({64, 2}), s.sigma.reshape({64, 2}), mean, model->Std().expand_as(mean))
                            .mean()
                            .item<double>();
      EXPECT_NEAR(st.kl, kl, 1e-6 * kl + 1e-12);
      EXPECT_GT(st.kl, 0);
    }
  }
  // The minibatch rule (rsl_rl) lowers the rate after every minibatch but the first (whose KL is 0).
  EXPECT_NEAR(lr_after[0], 1e-3 / std::pow(1.5, 11), 1e-12);
  // Bad rule names are refused with the key named.
  Config c = Config::FromString("[ppo]\nlr_rule = \"epoch\"\n", "t.toml");
  const std::string err = ::mimicpool::testing::ErrorOf([&] { ParseTrainConfig(c); });
  EXPECT_NE(err.find("ppo.lr_rule: expected \"minibatch\" or \"iteration\", got \"epoch\""), std::string::npos) << err;
}

TEST(Ppo, NanLossIsSkippedAndNeverReachesTheWeights) {
  NetworkConfig nc;
  nc.actor_hidden = {8};
  nc.critic_hidden = {8};
  ActorCritic model(3, 3, 1, nc);
  PpoConfig pc;
  pc.epochs = 2;
  pc.minibatches = 1;
  pc.max_bad_updates = 5;
  RolloutStorage s(2, 2, 3, 3, 1, true);
  s.actor_obs = torch::randn({2, 2, 3});
  s.sigma = torch::ones({2, 2, 1});
  s.rewards = torch::full({2, 2}, std::nanf(""));
  ComputeGae(s.rewards, s.values, s.dones, torch::zeros({2}), 0.99, 0.95, &s.returns, &s.advantages);
  const torch::Tensor before = model->actor->linears()[0]->weight.clone();
  Ppo ppo(model, pc);
  const UpdateStats st = ppo.Update(s);
  EXPECT_EQ(st.bad_updates, 2);
  EXPECT_TRUE(torch::equal(before, model->actor->linears()[0]->weight));
  // Repeated failures stop the run with a clear message.
  const std::string msg = ::mimicpool::testing::ErrorOf([&] {
    for (int i = 0; i < 3; ++i) ppo.Update(s);
  });
  EXPECT_NE(msg.find("training stopped: 6 consecutive updates had a NaN or infinite loss or gradient"), std::string::npos) << msg;
  EXPECT_NE(msg.find("the last checkpoint is intact"), std::string::npos) << msg;
}

}  // namespace
}  // namespace mimicpool
