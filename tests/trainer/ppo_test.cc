// PPO pieces on hand-computed cases: GAE, the normaliser, the Gaussian KL, the KL weight schedule, the loss
// terms, the rate rules.
#include "trainer/torch/ppo.h"

#include <gtest/gtest.h>

#include <cmath>
#include <utility>
#include <vector>

#include "envs/common/config.h"
#include "envs/common/error.h"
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

TEST(Normalizer, AccumulatedBatchesChangeNothingUntilTheFold) {
  torch::manual_seed(1);
  Normalizer n(3);
  const torch::Tensor a = torch::randn({40, 3}) * 3 + 2, b = torch::randn({25, 3}) - 1, c = torch::randn({9, 3}) * 0.1;
  n->Update(a);
  const torch::Tensor mean_a = n->mean().clone(), std_a = n->std().clone();
  n->Accumulate(b);
  n->Accumulate(c);
  EXPECT_TRUE(torch::equal(n->mean(), mean_a));
  EXPECT_TRUE(torch::equal(n->std(), std_a));
  EXPECT_DOUBLE_EQ(n->count(), 40);
  EXPECT_DOUBLE_EQ(n->pending_count(), 34);
  n->Fold();
  EXPECT_DOUBLE_EQ(n->pending_count(), 0);
  const torch::Tensor all = torch::cat({a, b, c}).to(torch::kFloat64);
  EXPECT_DOUBLE_EQ(n->count(), 74);
  EXPECT_TRUE(torch::allclose(n->mean(), all.mean(0), 1e-9, 1e-9));
  EXPECT_TRUE(torch::allclose(n->std(), (all.var(0, false) + 1e-4).sqrt(), 1e-9, 1e-9));
  n->Fold();  // nothing pending: nothing changes
  EXPECT_DOUBLE_EQ(n->count(), 74);
  try {
    n->Accumulate(torch::zeros({2, 4}));
    FAIL() << "a batch of 4 columns was taken by a 3-column normaliser";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("expected a batch of 3 columns, got 4"), std::string::npos) << e.what();
  }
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
  d.lambda_schedule = LambdaSchedule::kCosine;
  EXPECT_NEAR(KlLambda(d, 0), 0.1, 1e-12);
  EXPECT_NEAR(KlLambda(d, 500), 0.055, 1e-12);
  EXPECT_NEAR(KlLambda(d, 1000), 0.01, 1e-12);
  EXPECT_NEAR(KlLambda(d, 4000), 0.01, 1e-12) << "stays at the floor (no compounding decay)";
  d.lambda_schedule = LambdaSchedule::kLinear;
  EXPECT_NEAR(KlLambda(d, 250), 0.1 - 0.09 * 0.25, 1e-12);
  d.method = DistillMethod::kRl;
  EXPECT_EQ(KlLambda(d, 0), 0.0);
}

// Expects the entries of `t` (row-major) to be `want`.
void ExpectEntries(const torch::Tensor& t, const std::vector<double>& want) {
  const torch::Tensor flat = t.reshape({-1}).to(torch::kFloat64);
  ASSERT_EQ(flat.numel(), static_cast<int64_t>(want.size()));
  for (size_t i = 0; i < want.size(); ++i)
    EXPECT_NEAR(flat[static_cast<int64_t>(i)].item<double>(), want[i], 1e-12) << "entry " << i;
}

TEST(PpoLosses, SurrogateKeepsThePessimisticTermOfTheClippedRatio) {
  // clip 0.2: the ratio is clamped to [0.8, 1.2]. Per sample (A, r): min(A r, A clamp(r)).
  //   (1, 1.5):  min(1.5, 1.2)   =  1.2   clipped (the ratio overshot in the advantage's favour)
  //   (2, 0.5):  min(1.0, 1.6)   =  1.0   unclipped
  //   (-1, 1.5): min(-1.5, -1.2) = -1.5   unclipped
  //   (-2, 0.5): min(-1.0, -1.6) = -1.6   clipped
  //   (3, 1.1):  min(3.3, 3.3)   =  3.3   inside the range
  // The sum is 2.4, the mean 0.48, the loss -0.48. Without the clip it would be -0.66, with max for min
  // -0.84, as a sum -2.4; with the ratio inverted (exp(old - new)) about -0.199.
  const std::vector<double> old_lp = {-0.5, -1.0, 0.3, -2.0, 0.0}, r = {1.5, 0.5, 1.5, 0.5, 1.1};
  std::vector<double> lp;
  for (size_t i = 0; i < r.size(); ++i) lp.push_back(old_lp[i] + std::log(r[i]));
  const torch::Tensor log_prob = torch::tensor(lp, torch::kFloat64).requires_grad_(true);
  const torch::Tensor advantages = torch::tensor({1.0, 2.0, -1.0, -2.0, 3.0}, torch::kFloat64);
  const torch::Tensor loss = SurrogateLoss(log_prob, torch::tensor(old_lp, torch::kFloat64), advantages, 0.2);
  EXPECT_NEAR(loss.item<double>(), -0.48, 1e-12);
  // d loss / d log_prob = -A r / 5 where the unclipped term is taken, 0 where the clipped one is (its ratio
  // no longer moves it). The in-range sample ties the two terms and is left out.
  loss.backward();
  const torch::Tensor g = log_prob.grad();
  EXPECT_NEAR(g[0].item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(g[1].item<double>(), -2.0 * 0.5 / 5, 1e-12);
  EXPECT_NEAR(g[2].item<double>(), 1.0 * 1.5 / 5, 1e-12);
  EXPECT_NEAR(g[3].item<double>(), 0.0, 1e-12);
}

TEST(PpoLosses, ClippedValueLossTakesTheLargerOfTheClippedAndUnclippedErrors) {
  // clip 0.2; per sample (V, V_old, R) -> V_c = V_old + clamp(V - V_old, -0.2, 0.2), max((V - R)^2, (V_c - R)^2):
  //   (1.1, 1.0, 2.0):   V_c = 1.1,  max(0.81, 0.81) = 0.81  inside the range: both the same
  //   (1.0, 0.0, 1.0):   V_c = 0.2,  max(0, 0.64)    = 0.64  the clipped error counts
  //   (-1.0, 0.0, 1.0):  V_c = -0.2, max(4, 1.44)    = 4     the unclipped error counts
  //   (-0.5, 0.5, -0.5): V_c = 0.3,  max(0, 0.64)    = 0.64  the clipped error counts (lower bound)
  // The mean is 6.09 / 4 = 1.5225. Unclipped (plain MSE) it is 4.81 / 4 = 1.2025; with min for max 0.5625,
  // the clipped error alone 0.8825, without the lower bound 1.3625, as a sum 6.09.
  const torch::Tensor value = torch::tensor({1.1, 1.0, -1.0, -0.5}, torch::kFloat64).requires_grad_(true);
  const torch::Tensor old_value = torch::tensor({1.0, 0.0, 0.0, 0.5}, torch::kFloat64);
  const torch::Tensor returns = torch::tensor({2.0, 1.0, 1.0, -0.5}, torch::kFloat64);
  const torch::Tensor loss = ClippedValueLoss(value, old_value, returns, 0.2);
  EXPECT_NEAR(loss.item<double>(), 1.5225, 1e-12);
  // Where the clipped error counts, the value has left the range and gets no gradient; where the unclipped
  // one does, 2 (V - R) / 4. (The first sample ties the two and is left out.)
  loss.backward();
  const torch::Tensor g = value.grad();
  EXPECT_NEAR(g[1].item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(g[2].item<double>(), 2.0 * (-1.0 - 1.0) / 4, 1e-12);
  EXPECT_NEAR(g[3].item<double>(), 0.0, 1e-12);

  // The unclipped loss: mean((V - R)^2) = (0.81 + 0 + 4 + 0) / 4, gradient (V - R) / 2.
  const torch::Tensor v = value.detach().clone().requires_grad_(true);
  const torch::Tensor mse = ValueLoss(v, returns);
  EXPECT_NEAR(mse.item<double>(), 1.2025, 1e-12);
  mse.backward();
  ExpectEntries(v.grad(), {-0.45, 0.0, -1.0, 0.0});
}

TEST(PpoLosses, MirrorLossPullsOnlyTheMirroredRows) {
  // The action mirror swaps the two entries and flips the sign of the new second one: (a, b) -> (b, -a).
  const TensorMirror mirror(SignedPermutation{{1, 0}, {1, -1}});
  const torch::Tensor mean = torch::tensor({{1.0, 2.0}, {0.0, -1.0}}, torch::kFloat64).requires_grad_(true);
  const torch::Tensor mirrored = torch::tensor({{3.0, 5.0}, {0.5, 0.0}}, torch::kFloat64).requires_grad_(true);
  // mirror(mean) = [[2, -1], [-1, 0]]; mirrored - mirror(mean) = [[1, 6], [1.5, 0]]; the squares 1, 36, 2.25, 0
  // sum to 39.25, their mean over the 4 entries is 9.8125 (over the rows of per-row sums: 19.625).
  const torch::Tensor loss = MirrorLoss(mirrored, mean, mirror);
  EXPECT_NEAR(loss.item<double>(), 9.8125, 1e-12);
  // Gradient 2 x difference / 4 into the mirrored rows, none into the target.
  loss.backward();
  ExpectEntries(mirrored.grad(), {0.5, 3.0, 0.75, 0.0});
  EXPECT_FALSE(mean.grad().defined()) << "the target mirror(mean(obs)) is detached";
}

TEST(PpoLosses, PpoLossWeighsItsTermsAndTheEntropyIsABonus) {
  PpoConfig pc;
  pc.value_coef = 0.5;
  pc.entropy_coef = 0.1;
  const torch::Tensor surrogate = torch::tensor(0.5, torch::kFloat64), value = torch::tensor(2.0, torch::kFloat64);
  const torch::Tensor entropy = torch::tensor(3.0, torch::kFloat64);
  // 2 x (0.5 + 0.5 x 2 - 0.1 x 3) = 2.4 (a penalty on the entropy would give 3.6).
  EXPECT_NEAR(PpoLoss(surrogate, value, entropy, pc, 2.0).item<double>(), 2.4, 1e-12);
  EXPECT_EQ(PpoLoss(surrogate, value, entropy, pc, 0.0).item<double>(), 0.0) << "rl_scale 0 turns PPO off";
}

TEST(PpoLosses, EntropyIsThatOfTheDiagonalGaussian) {
  NetworkConfig nc;
  nc.actor_hidden = {4};
  nc.critic_hidden = {4};
  ActorCritic model(3, 3, 2, nc);
  {
    torch::NoGradGuard ng;
    model->log_std.copy_(torch::tensor({0.0f, std::log(2.0f)}));
  }
  // Per dimension 0.5 log(2 pi e) + log std: with std 1 and 2 the sum is log(2 pi e) + log 2 = log(4 pi e).
  const torch::Tensor entropy = model->Entropy();
  EXPECT_NEAR(entropy.item<double>(), std::log(4 * M_PI * M_E), 1e-5);
  // d entropy / d log std = 1 in every dimension.
  entropy.backward();
  ExpectEntries(model->log_std.grad(), {1.0, 1.0});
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

// A small network for the update tests: one hidden layer of 16 for actor and critic.
NetworkConfig Hidden16() {
  NetworkConfig nc;
  nc.actor_hidden = {16};
  nc.critic_hidden = {16};
  return nc;
}

TEST(Ppo, FirstMinibatchSeesZeroKlAndUpdatesImproveTheSurrogate) {
  torch::manual_seed(1);
  const NetworkConfig nc = Hidden16();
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
  const NetworkConfig nc = Hidden16();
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
    pc.lr_rule = rule == 0 ? LrRule::kMinibatch : LrRule::kIteration;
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

// A mirror of 4-float observations (entries 0 and 1 swap, entry 2 flips) and 2-float actions (swap).
SignedPermutation ObsMirror4() { return {{1, 0, 2, 3}, {1, 1, -1, 1}}; }
SignedPermutation ActionMirror2() { return {{1, 0}, {1, 1}}; }

// E |mean(mirrored obs) - mirrored mean(obs)|^2 over the stored observations.
double Asymmetry(ActorCritic& model, const RolloutStorage& s) {
  torch::NoGradGuard ng;
  const TensorMirror om(ObsMirror4()), am(ActionMirror2());
  const torch::Tensor obs = s.actor_obs.reshape({-1, 4});
  return (model->ActionMean(om(obs)) - am(model->ActionMean(obs))).pow(2).mean().item<double>();
}

TEST(PpoSymmetry, TheMirrorLossMakesThePolicyMirrorSymmetric) {
  const NetworkConfig nc = Hidden16();
  PpoConfig pc;
  pc.symmetry_coef = 10.0;
  pc.learning_rate = 3e-3;
  pc.adaptive_lr = false;
  // The same updates on the same rollout, without and with the loss: PPO alone moves the policy's means
  // away from symmetry; the loss keeps them mirror-symmetric.
  double asymmetry[2];
  UpdateStats st;
  for (int with_loss = 0; with_loss < 2; ++with_loss) {
    torch::manual_seed(5);
    ActorCritic model(4, 4, 2, nc);
    RolloutStorage s = SampledRollout(model, 8, 8, 4, 2);
    pc.symmetry = with_loss ? Symmetry::kLoss : Symmetry::kNone;
    Ppo ppo(model, pc);
    ppo.SetMirror(ObsMirror4(), ObsMirror4(), ActionMirror2());
    for (int i = 0; i < 30; ++i) st = ppo.Update(s);
    asymmetry[with_loss] = Asymmetry(model, s);
  }
  EXPECT_GT(asymmetry[0], 1e-3);
  EXPECT_LT(asymmetry[1], asymmetry[0] / 10);
  EXPECT_GT(st.symmetry_loss, 0);
  torch::manual_seed(5);
  ActorCritic model(4, 4, 2, nc);
  RolloutStorage s = SampledRollout(model, 8, 8, 4, 2);
  pc.symmetry = Symmetry::kLoss;
  // Without a mirror the update refuses, naming what is missing.
  Ppo unset(model, pc);
  EXPECT_NE(::mimicpool::testing::ErrorOf([&] { unset.Update(s); }).find("no mirror was given"), std::string::npos);
  Config c = Config::FromString("[ppo]\nsymmetry = \"mirror\"\n", "t.toml");
  EXPECT_NE(::mimicpool::testing::ErrorOf([&] {
              ParseTrainConfig(c);
            }).find("ppo.symmetry: expected \"none\", \"augment\", \"loss\" or \"both\", got \"mirror\""),
            std::string::npos);
}

// Augmentation trains on each sample and its mirror with the sample's advantage, return and old
// log-probability: on a batch that already holds every sample's mirror it adds nothing (the same update
// as without it), and on another batch it changes the update.
TEST(PpoSymmetry, AugmentingAMirrorClosedBatchChangesNothing) {
  const NetworkConfig nc = Hidden16();
  PpoConfig pc;
  pc.epochs = 1;
  pc.minibatches = 1;
  pc.adaptive_lr = false;
  const TensorMirror om(ObsMirror4()), am(ActionMirror2());
  auto closed = [&](const RolloutStorage& s) {
    RolloutStorage c(s.steps, 2 * s.envs, 4, 4, 2, true);
    auto both = [&](const torch::Tensor& x, const TensorMirror* m) {
      const torch::Tensor flat = x.reshape({s.steps * s.envs, -1});
      return torch::cat({x, (m ? (*m)(flat) : flat).reshape(x.sizes())}, 1);
    };
    c.actor_obs = both(s.actor_obs, &om);
    c.actions = both(s.actions, &am);
    c.mu = both(s.mu, &am);
    c.sigma = both(s.sigma, &am);
    c.log_probs = both(s.log_probs.unsqueeze(-1), nullptr).squeeze(-1);
    c.values = both(s.values.unsqueeze(-1), nullptr).squeeze(-1);
    c.returns = both(s.returns.unsqueeze(-1), nullptr).squeeze(-1);
    c.advantages = both(s.advantages.unsqueeze(-1), nullptr).squeeze(-1);
    return c;
  };
  auto weights_after = [&](Symmetry symmetry, bool mirror_closed) {
    torch::manual_seed(9);
    ActorCritic model(4, 4, 2, nc);
    RolloutStorage s = SampledRollout(model, 4, 8, 4, 2);
    if (mirror_closed) s = closed(s);
    pc.symmetry = symmetry;
    Ppo ppo(model, pc);
    ppo.SetMirror(ObsMirror4(), ObsMirror4(), ActionMirror2());
    ppo.Update(s);
    std::vector<torch::Tensor> w;
    for (const auto& p : model->parameters()) w.push_back(p.detach().clone());
    return w;
  };
  auto max_diff = [](const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
    double d = 0;
    for (size_t i = 0; i < a.size(); ++i) d = std::max(d, (a[i] - b[i]).abs().max().item<double>());
    return d;
  };
  EXPECT_LT(max_diff(weights_after(Symmetry::kAugment, true), weights_after(Symmetry::kNone, true)), 1e-6);
  EXPECT_GT(max_diff(weights_after(Symmetry::kAugment, false), weights_after(Symmetry::kNone, false)), 1e-5);
}

TEST(PpoSymmetry, AMirroredNormaliserHasMirrorSymmetricStatistics) {
  Normalizer n(4);
  n->set_mirror(ObsMirror4());
  torch::manual_seed(2);
  n->Update(torch::randn({50, 4}) + torch::tensor({1.0f, -2.0f, 3.0f, 0.5f}));
  const torch::Tensor mean = n->mean(), std = n->std();
  EXPECT_NEAR(mean[0].item<double>(), mean[1].item<double>(), 1e-12);
  EXPECT_NEAR(mean[2].item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(std[0].item<double>(), std[1].item<double>(), 1e-12);
  EXPECT_DOUBLE_EQ(n->count(), 100);
  // So the mirror of a normalised row is the normalised mirrored row.
  const torch::Tensor x = torch::randn({5, 4});
  const TensorMirror m(ObsMirror4());
  EXPECT_LT((m(n->forward(x)) - n->forward(m(x))).abs().max().item<double>(), 1e-6);
}


// The state estimator (NetworkConfig::estimator_targets): its estimate feeds the actor detached, so only its
// own loss trains it, and that loss reaches no other network; PPO's update drives the loss down.
TEST(Estimator, OnlyItsOwnLossTrainsItAndItsEstimateFeedsTheActor) {
  torch::manual_seed(3);
  NetworkConfig nc = Hidden16();
  nc.estimator_hidden = {16};
  ActorCritic model(4, 6, 2, nc, std::vector<int64_t>{4, 5});
  ASSERT_TRUE(model->has_estimator());
  EXPECT_EQ(model->actor->linears().front()->weight.size(1), 6) << "4 observations + 2 estimated values";
  const torch::Tensor obs = torch::randn({32, 4});
  const torch::Tensor critic = torch::randn({32, 6});
  const auto untouched = [](const Mlp& net) {
    for (const auto& p : net->parameters())
      if (p.grad().defined() && p.grad().abs().sum().item<double>() > 0) return false;
    return true;
  };
  model->ActionMean(obs).pow(2).sum().backward();
  EXPECT_TRUE(untouched(model->estimator));
  EXPECT_GT(model->actor->linears().front()->weight.grad().abs().sum().item<double>(), 0);
  model->zero_grad();
  torch::Tensor estimate;
  model->ActionMean(obs, &estimate);
  model->EstimatorLoss(estimate, critic).backward();
  EXPECT_GT(model->estimator->linears().front()->weight.grad().abs().sum().item<double>(), 0);
  EXPECT_TRUE(untouched(model->actor));
  EXPECT_TRUE(untouched(model->critic));
  // The loss is the mean square against the named columns (4 and 5), nothing else.
  {
    torch::NoGradGuard ng;
    const torch::Tensor e = model->estimator->forward(obs);
    const double by_hand = (e - critic.narrow(1, 4, 2)).pow(2).mean().item<double>();
    EXPECT_NEAR(model->EstimatorLoss(e, critic).item<double>(), by_hand, 1e-6);
    // A different estimate gives a different action: the actor reads it.
    const torch::Tensor before = model->ActionMean(obs);
    model->estimator->linears().back()->bias.add_(1.0);
    EXPECT_GT((model->ActionMean(obs) - before).abs().max().item<double>(), 1e-4);
  }
  EXPECT_THROW(ActorCritic(4, 6, 2, nc, std::vector<int64_t>{6}), Error) << "column beyond the critic row";

  // PPO's update regresses the estimate on a learnable target: critic columns 4, 5 = linear in the observation.
  PpoConfig pc;
  pc.adaptive_lr = false;
  pc.learning_rate = 3e-3;
  RolloutStorage s(8, 16, 4, 6, 2, false);
  s.actor_obs = torch::randn({8, 16, 4});
  const torch::Tensor flat = s.actor_obs.reshape({128, 4});
  const torch::Tensor target = torch::stack({flat.select(1, 0) - flat.select(1, 1), 0.5 * flat.select(1, 2)}, 1);
  s.critic_obs = torch::cat({flat, target}, 1).reshape({8, 16, 6});
  {
    torch::NoGradGuard ng;
    const torch::Tensor mean = model->ActionMean(flat).reshape({8, 16, 2});
    s.mu = mean;
    s.sigma = model->Std().expand_as(mean);
    s.actions = mean + s.sigma * torch::randn_like(mean);
    s.log_probs = model->LogProb(mean, s.actions);
    s.values = model->Value(s.critic_obs.reshape({128, 6})).reshape({8, 16});
  }
  s.rewards = torch::randn({8, 16});
  s.dones = torch::zeros({8, 16});
  ComputeGae(s.rewards, s.values, s.dones, torch::zeros({16}), 0.99, 0.95, &s.returns, &s.advantages);
  Ppo ppo(model, pc);
  const double first = ppo.Update(s).estimator_loss;
  double last = first;
  for (int k = 0; k < 30; ++k) last = ppo.Update(s).estimator_loss;
  EXPECT_GT(first, 0);
  EXPECT_LT(last, 0.2 * first) << first << " -> " << last;
}

}  // namespace
}  // namespace mimicpool
