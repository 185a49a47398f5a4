#include "trainer/train_config.h"

#include <cmath>

#include "envs/common/error.h"

namespace mimicpool {
namespace {

// [network]: the actor's and critic's layers, activation, initial action std, normaliser freeze.
void ReadNetwork(const ConfigSection& n, NetworkConfig* net) {
  net->actor_hidden = n.GetPositiveInts("actor_hidden", net->actor_hidden, "layer sizes");
  net->critic_hidden = n.GetPositiveInts("critic_hidden", net->critic_hidden, "layer sizes");
  net->activation = n.GetEnum("activation", net->activation, kActivationNames);
  net->layer_norm = n.GetBool("layer_norm", net->layer_norm);
  net->init_std = n.GetDouble("init_std", net->init_std);
  net->normalizer_freeze_iterations = n.GetInt("normalizer_freeze_iterations", net->normalizer_freeze_iterations);
  // The estimator's settings are read (and recorded) only when it is asked for.
  if (n.Has("estimator_targets")) net->estimator_targets = n.GetStrings("estimator_targets");
  if (!net->estimator_targets.empty()) {
    net->estimator_hidden = n.GetPositiveInts("estimator_hidden", net->estimator_hidden, "layer sizes");
    net->estimator_coef = n.GetDouble("estimator_coef", net->estimator_coef);
    if (!(net->estimator_coef > 0)) throw Error(n.Where("estimator_coef") + ": expected a weight > 0");
  }
}

// [ppo]: the rollout size, the update's epochs, minibatches and losses, the learning rate rule, symmetry.
void ReadPpo(const ConfigSection& p, PpoConfig* o) {
  o->num_envs = p.GetInt("num_envs", o->num_envs);
  o->steps_per_env = p.GetInt("steps_per_env", o->steps_per_env);
  o->epochs = p.GetInt("epochs", o->epochs);
  o->minibatches = p.GetInt("minibatches", o->minibatches);
  o->gamma = p.GetDouble("gamma", o->gamma);
  o->lam = p.GetDouble("lam", o->lam);
  o->clip = p.GetDouble("clip", o->clip);
  o->clip_value = p.GetBool("clip_value", o->clip_value);
  o->value_coef = p.GetDouble("value_coef", o->value_coef);
  o->entropy_coef = p.GetDouble("entropy_coef", o->entropy_coef);
  o->max_grad_norm = p.GetDouble("max_grad_norm", o->max_grad_norm);
  o->learning_rate = p.GetDouble("learning_rate", o->learning_rate);
  o->adaptive_lr = p.GetBool("adaptive_lr", o->adaptive_lr);
  o->desired_kl = p.GetDouble("desired_kl", o->desired_kl);
  o->lr_min = p.GetDouble("lr_min", o->lr_min);
  o->lr_max = p.GetDouble("lr_max", o->lr_max);
  o->lr_rule = p.GetEnum("lr_rule", o->lr_rule, kLrRuleNames);
  o->symmetry = p.GetEnum("symmetry", o->symmetry, kSymmetryNames);
  o->symmetry_coef = p.GetDouble("symmetry_coef", o->symmetry_coef);
  if (!(o->symmetry_coef >= 0)) throw Error(p.Where("symmetry_coef") + ": expected a weight >= 0");
  o->max_bad_updates = p.GetInt("max_bad_updates", o->max_bad_updates);
  if (o->num_envs < 1) throw Error(p.Where("num_envs") + ": expected >= 1");
  if (o->steps_per_env < 1) throw Error(p.Where("steps_per_env") + ": expected >= 1");
  if (o->epochs < 1) throw Error(p.Where("epochs") + ": expected >= 1");
  if (o->minibatches < 1 || o->minibatches > o->num_envs * o->steps_per_env)
    throw Error(p.Where("minibatches") + ": expected 1 .. num_envs x steps_per_env");
}

// [run]: iterations, seed, threads, checkpoints, time budget, snapshots, the run to start from, groups.
void ReadRun(const ConfigSection& r, RunConfig* run) {
  run->iterations = r.GetInt("iterations", run->iterations);
  run->seed = static_cast<uint64_t>(r.GetInt("seed", static_cast<int>(run->seed)));
  run->threads = r.GetInt("threads", run->threads);
  run->checkpoint_every = r.GetInt("checkpoint_every", run->checkpoint_every);
  run->max_minutes = r.GetDouble("max_minutes", run->max_minutes);
  if (!(run->max_minutes >= 0) || !std::isfinite(run->max_minutes))
    throw Error(r.Where("max_minutes") + ": expected minutes >= 0 (0: no time budget)");
  run->snapshot_every = r.GetInt("snapshot_every", run->snapshot_every);
  run->init_from = r.GetString("init_from", run->init_from);
  if (run->snapshot_every < 0) throw Error(r.Where("snapshot_every") + ": expected iterations >= 0 (0: none)");
  run->deterministic = r.GetBool("deterministic", run->deterministic);
  run->actor_group = r.GetString("actor_group", run->actor_group);
  run->critic_group = r.GetString("critic_group", run->critic_group);
}

// [distill]: the teacher, the method and the KL weight's schedule.
void ReadDistill(const ConfigSection& d, DistillConfig* dc) {
  dc->teacher = d.GetString("teacher", dc->teacher);
  dc->method = d.GetEnum("method", dc->method, kDistillMethodNames);
  dc->teacher_std = d.GetDouble("teacher_std", dc->teacher_std);
  if (dc->teacher_std < 0) throw Error(d.Where("teacher_std") + ": expected a std > 0 (0: the teacher's own)");
  dc->lambda_start = d.GetDouble("lambda_start", dc->lambda_start);
  dc->lambda_end = d.GetDouble("lambda_end", dc->lambda_end);
  dc->lambda_iterations = d.GetInt("lambda_iterations", dc->lambda_iterations);
  dc->lambda_schedule = d.GetEnum("lambda_schedule", dc->lambda_schedule, kLambdaScheduleNames);
  if (dc->lambda_start < 0 || dc->lambda_end < 0) throw Error(d.Where("lambda_start") + ": lambda must be >= 0");
  if (dc->lambda_iterations < 1) throw Error(d.Where("lambda_iterations") + ": expected >= 1");
}

// [mining]: how often the training clips are evaluated, the boost per failure, the evaluation's envs.
void ReadMining(const ConfigSection& m, MiningConfig* mining) {
  mining->eval_every = m.GetInt("eval_every", mining->eval_every);
  mining->boost_per_failure = m.GetDouble("boost_per_failure", mining->boost_per_failure);
  mining->num_envs = m.GetInt("num_envs", mining->num_envs);
  if (mining->eval_every < 0) throw Error(m.Where("eval_every") + ": expected >= 0 (0: off)");
  if (mining->boost_per_failure < 0) throw Error(m.Where("boost_per_failure") + ": expected >= 0");
  if (mining->num_envs < 1) throw Error(m.Where("num_envs") + ": expected >= 1");
}

}  // namespace

TrainConfig ParseTrainConfig(const Config& config) {
  TrainConfig c;
  ReadNetwork(config.Section("network"), &c.network);
  ReadPpo(config.Section("ppo"), &c.ppo);
  ReadRun(config.Section("run"), &c.run);
  ReadDistill(config.Section("distill"), &c.distill);
  ReadMining(config.Section("mining"), &c.mining);
  return c;
}

}  // namespace mimicpool
