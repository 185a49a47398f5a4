// Trainer settings, read from the same TOML file as the task ([ppo], [network], [run] sections).
// Torch-free so that command-line code can include it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "envs/common/config.h"

namespace mimicpool {

// The enum settings; each table holds the names the config files use.
enum class Activation { kSilu, kElu, kRelu, kTanh };
inline const EnumNames<Activation> kActivationNames{
    {{Activation::kSilu, "silu"}, {Activation::kElu, "elu"}, {Activation::kRelu, "relu"}, {Activation::kTanh, "tanh"}}};
enum class LrRule { kMinibatch, kIteration };
inline const EnumNames<LrRule> kLrRuleNames{{{LrRule::kMinibatch, "minibatch"}, {LrRule::kIteration, "iteration"}}};
enum class Symmetry { kNone, kAugment, kLoss, kBoth };
inline const EnumNames<Symmetry> kSymmetryNames{{{Symmetry::kNone, "none"},
                                                 {Symmetry::kAugment, "augment"},
                                                 {Symmetry::kLoss, "loss"},
                                                 {Symmetry::kBoth, "both"}}};
enum class DistillMethod { kRlKl, kRl, kDagger };
inline const EnumNames<DistillMethod> kDistillMethodNames{
    {{DistillMethod::kRlKl, "rlkl"}, {DistillMethod::kRl, "rl"}, {DistillMethod::kDagger, "dagger"}}};
enum class LambdaSchedule { kCosine, kLinear };
inline const EnumNames<LambdaSchedule> kLambdaScheduleNames{
    {{LambdaSchedule::kCosine, "cosine"}, {LambdaSchedule::kLinear, "linear"}}};

struct NetworkConfig {
  std::vector<int> actor_hidden = {512, 256, 128};
  std::vector<int> critic_hidden = {512, 256, 128};
  Activation activation = Activation::kSilu;
  bool layer_norm = true;
  double init_std = 1.0;            // initial action standard deviation (state independent, learnable)
  int normalizer_freeze_iterations = 1000000;  // running obs normalisation stops updating after this
  // A state estimator trained beside the policy (Ji et al. 2022, "concurrent training"): an MLP from the
  // actor's normalised observation to the named terms of the critic's group (e.g. priv_base_lin_vel, which
  // the robot cannot measure), regressed on their normalised values with weight estimator_coef; its
  // estimate, detached, is appended to the actor's input and rides inside the exported module, so that a
  // deployment feeds the same observation as without it. Empty: none.
  std::vector<std::string> estimator_targets;
  std::vector<int> estimator_hidden = {128, 64};  // half the student actor's widths: a cheap regression
  double estimator_coef = 1.0;
};

struct PpoConfig {
  int num_envs = 64;
  int steps_per_env = 24;           // rollout length T
  int epochs = 5;
  int minibatches = 4;
  double gamma = 0.99, lam = 0.95;
  double clip = 0.2;
  bool clip_value = true;
  double value_coef = 1.0;
  double entropy_coef = 0.005;
  double max_grad_norm = 1.0;
  double learning_rate = 2e-4;
  bool adaptive_lr = true;
  double desired_kl = 0.008;
  double lr_min = 1e-5, lr_max = 1e-2;
  // When the KL-adaptive rate changes: "minibatch" (rsl_rl: after every minibatch, on the KL from the rollout
  // policy so far, which only grows within an update, so the rate falls to lr_min by the last epochs and has
  // to climb back each iteration) or "iteration" (once per update, on the KL of the whole update; the rate
  // is constant within an update).
  LrRule lr_rule = LrRule::kMinibatch;
  // Left <-> right mirror symmetry (rsl_rl's two forms; needs the robot's mirror data): "none"; "augment"
  // (every minibatch also trains on its mirrored samples, with the same advantages and old log-probabilities);
  // "loss" (adds symmetry_coef x |mean(mirrored obs) - mirrored mean(obs)|^2); "both".
  Symmetry symmetry = Symmetry::kNone;
  double symmetry_coef = 1.0;
  bool symmetry_augment() const { return symmetry == Symmetry::kAugment || symmetry == Symmetry::kBoth; }
  bool symmetry_loss() const { return symmetry == Symmetry::kLoss || symmetry == Symmetry::kBoth; }
  int max_bad_updates = 10;         // consecutive NaN/inf updates before the run stops
};

struct RunConfig {
  int iterations = 1000;
  uint64_t seed = 1;
  int threads = 0;                  // 0: mimicpool --threads
  int checkpoint_every = 50;        // iterations
  // Wall-clock budget of the run, minutes, summed over its resumes (the checkpoint keeps the time spent); 0: none.
  // The run stops after the iteration that reaches it, with a checkpoint, as on Ctrl-C: equal-time comparisons
  // and "at most 2 hours" jobs that span sessions.
  double max_minutes = 0.0;
  // Every this many iterations a copy of the checkpoint is kept as snapshots/iteration_<N>.pt (0: none), for
  // learning curves on held-out clips (export --checkpoint).
  int snapshot_every = 0;
  // A new run may start from another run's networks: a run directory (its checkpoint.pt) or a checkpoint file.
  // Its weights, normaliser, optimiser state and learning rate carry over; the envs, the clips' sampling state
  // and the iteration count start afresh (e.g. the teacher continued on the clips its imitator kept).
  std::string init_from;
  bool deterministic = true;        // fixed seeds and thread count give identical numbers
  std::string actor_group = "teacher";
  std::string critic_group = "teacher";
};

// Student distillation ([distill]); an empty teacher means plain PPO. `mimicpool distill --teacher
// --method` writes teacher and method here, so a resumed run keeps them.
struct DistillConfig {
  std::string teacher;              // the frozen teacher: a run directory or an exported policy.pt
  // The teacher's action std in the KL term, for an exported teacher whose policy.json has none (exports
  // before action_std was written); 0: the teacher's own (its checkpoint's or its policy.json's).
  double teacher_std = 0.0;
  DistillMethod method = DistillMethod::kRlKl;  // rlkl: PPO + lambda KL(student || teacher); rl: lambda = 0; dagger: MSE only
  // lambda(iteration) falls from lambda_start to lambda_end over lambda_iterations, then stays there.
  double lambda_start = 0.1, lambda_end = 0.01;
  int lambda_iterations = 1000;
  LambdaSchedule lambda_schedule = LambdaSchedule::kCosine;
};

// Hard-negative mining (PHC, soft mode): every `eval_every` iterations all training clips are played in
// evaluation mode; a clip's sampling weight becomes 1 + boost_per_failure x (evaluations it failed).
struct MiningConfig {
  int eval_every = 0;               // iterations; 0: off
  double boost_per_failure = 1.0;
  int num_envs = 64;                // envs of the evaluation pass
};

struct TrainConfig {
  NetworkConfig network;
  PpoConfig ppo;
  RunConfig run;
  DistillConfig distill;
  MiningConfig mining;
};

TrainConfig ParseTrainConfig(const Config& config);

}  // namespace mimicpool
