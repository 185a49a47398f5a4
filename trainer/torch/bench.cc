// `mimicpool bench train`: where a training iteration's time goes, and how close the PPO update gets to
// the machine's matrix-product rate on the same shapes.
#include <torch/csrc/autograd/profiler_legacy.h>

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "envs/common/threads.h"
#include "trainer/torch/runner.h"
#include "trainer/trainer.h"

namespace mimicpool {
namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// GFLOP/s of a plain (rows x in) @ (in x out) product, forward only.
double MatmulGflops(int64_t rows, int64_t in, int64_t out) {
  torch::NoGradGuard ng;
  const torch::Tensor x = torch::randn({rows, in}), w = torch::randn({out, in});
  torch::Tensor y = torch::matmul(x, w.t());
  int reps = 0;
  const auto t0 = std::chrono::steady_clock::now();
  while (Seconds(t0) < 0.3 || reps < 3) {
    y = torch::matmul(x, w.t());
    ++reps;
  }
  return 2.0 * rows * in * out * reps / Seconds(t0) / 1e9;
}

}  // namespace

int BenchTrain(const BenchTrainOptions& o) {
  RunSetup setup = LoadRunSetup(o.config, o.overrides);
  if (!o.motions.empty()) setup.task_options.datasets = o.motions;
  const TrainConfig tc = setup.train;
  Runner runner(std::move(setup), std::filesystem::temp_directory_path().string() + "/mimicpool_bench_train");
  const long samples = runner.samples_per_iteration();
  runner.CollectOnly();  // warm-up: caches, first-touch allocations
  runner.UpdateOnly();
  double collect = 0, learn = 0;
  for (int i = 0; i < o.iterations; ++i) {
    collect += runner.CollectOnly();
    const auto t0 = std::chrono::steady_clock::now();
    runner.UpdateOnly();
    learn += Seconds(t0);
  }
  if (!o.profile.empty()) {
    // One more update under the profiler, outside the timed ones (the profiler has a cost of its own).
    runner.CollectOnly();
    torch::autograd::profiler::RecordProfile trace(o.profile);
    runner.UpdateOnly();
  }
  const double total = collect + learn;
  const int n = o.iterations;
  ActorCritic model = runner.model();
  const double macs = model->actor->MacsPerSample() + model->critic->MacsPerSample();
  // Forward + backward of actor and critic ~ 3 forward passes; one rollout forward is in collection.
  const double update_flops = 2.0 * macs * 3.0 * tc.ppo.epochs * samples;
  const double update_gflops = update_flops * n / learn / 1e9;
  // The same shapes as plain products, weighted by their share of the work.
  const int64_t mb = samples / tc.ppo.minibatches;
  double weighted = 0, weight = 0;
  for (const Mlp& mlp : {model->actor, model->critic})
    for (const auto& l : mlp->linears()) {
      const double w = static_cast<double>(l->weight.size(0)) * l->weight.size(1);
      weighted += w / MatmulGflops(mb, l->weight.size(1), l->weight.size(0));
      weight += w;
    }
  const double matmul_gflops = weight / weighted;
  std::printf("bench train: %s, %d envs x %d steps = %ld samples per iteration, %d iterations, %d threads\n",
              o.config.c_str(), tc.ppo.num_envs, tc.ppo.steps_per_env, samples, n, torch::get_num_threads());
  std::printf(
      "actor %lld -> %s -> %lld, critic %lld inputs; %.2f M multiply-adds per sample (both nets)\n\n",
      static_cast<long long>(model->actor->linears().front()->weight.size(1)),
      [&] {
        std::string s;
        for (int h : tc.network.actor_hidden) s += (s.empty() ? "" : "x") + std::to_string(h);
        return s;
      }()
          .c_str(),
      static_cast<long long>(model->actor->linears().back()->weight.size(0)),
      static_cast<long long>(model->critic->linears().front()->weight.size(1)), macs / 1e6);
  std::printf("| part | samples/s | share of the loop | core-ms per sample |\n|---|---|---|---|\n");
  const int threads = torch::get_num_threads();
  std::printf("| collection (env pool + policy inference) | %.0f | %.0f%% | %.3f |\n", samples * n / collect,
              100 * collect / total, 1e3 * collect * threads / (samples * n));
  std::printf("| PPO update (%d epochs x %d minibatches) | %.0f | %.0f%% | %.3f |\n", tc.ppo.epochs, tc.ppo.minibatches,
              samples * n / learn, 100 * learn / total, 1e3 * learn * threads / (samples * n));
  std::printf("| whole loop | %.0f | 100%% | %.3f |\n", samples * n / total, 1e3 * total * threads / (samples * n));
  std::printf(
      "\nupdate: %.1f GFLOP/s achieved vs %.1f GFLOP/s for plain matrix products of the same shapes "
      "(minibatch %lld rows): %.0f%%\n",
      update_gflops, matmul_gflops, static_cast<long long>(mb), 100 * update_gflops / matmul_gflops);
  return 0;
}

}  // namespace mimicpool
