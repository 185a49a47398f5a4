// `mimicpool bench dist`: the whole training loop's samples/s on K local processes (the same measurement as
// one process when K = 1), and what the data-parallel collectives cost per call and per iteration.
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "envs/common/error.h"
#include "envs/common/threads.h"
#include "trainer/torch/distributed.h"
#include "trainer/torch/runner.h"
#include "trainer/trainer.h"

namespace mimicpool {
namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Mean seconds of one call of `op`, over a fixed number of calls after a warm-up (every rank makes the
// same calls).
double TimeCollective(const std::function<void()>& op, int reps) {
  for (int i = 0; i < 3; ++i) op();
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < reps; ++i) op();
  return Seconds(t0) / reps;
}

}  // namespace

int BenchDist(const BenchDistOptions& o) {
  if (o.processes < 1) throw Error("bench dist --processes: expected at least 1, got " + std::to_string(o.processes));
  if (o.processes > 1) {
    if (ReadDistEnv().distributed()) throw Error("bench dist --processes: already launched as a rank");
    std::vector<std::string> args = {"bench",  "dist",         "--config",
                                     o.config, "--iterations", std::to_string(o.iterations)};
    for (const std::string& s : o.overrides) args.insert(args.end(), {"--set", s});
    return LaunchLocalRanks(o.processes, std::max(1, ConfiguredThreads() / o.processes), args, 120);
  }
  Distributed* dist = JoinWorld(120);
  RunSetup setup = LoadRunSetup(o.config, o.overrides);
  const TrainConfig tc = setup.train;
  const std::string dir = std::filesystem::temp_directory_path().string() + "/mimicpool_bench_dist";
  Runner runner(std::move(setup), dir);
  const long samples = runner.samples_per_iteration();
  runner.CollectOnly();  // warm-up
  runner.UpdateOnly();
  double collect = 0, learn = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < o.iterations; ++i) {
    collect += runner.CollectOnly();
    const auto t1 = std::chrono::steady_clock::now();
    runner.UpdateOnly();
    learn += Seconds(t1);
  }
  const double total = Seconds(t0);
  const int world = dist ? dist->world() : 1;
  const int threads = torch::get_num_threads();
  int64_t params = 0;
  for (const torch::Tensor& p : runner.model()->parameters()) params += p.numel();
  const int obs = runner.task().spec().obs_groups[runner.task().spec().GroupIndex(tc.run.actor_group)].dim;
  double grad_s = 0, norm_s = 0, tiny_s = 0;
  if (dist) {
    torch::Tensor one = torch::zeros({1});
    tiny_s = TimeCollective([&] { dist->AllReduceSum(one); }, 300);
    torch::Tensor bucket = torch::randn({params + 3});
    torch::Tensor moments = torch::randn({2 * obs + 1}, torch::kFloat64);
    grad_s = TimeCollective([&] { dist->AllReduceSum(bucket); }, 100);
    norm_s = TimeCollective([&] { dist->AllReduceSum(moments); }, 300);
  }
  if (dist && !dist->is_root()) return 0;
  std::printf(
      "bench dist: %s, %d process(es) x %d thread(s), %d envs x %d steps per process = %ld samples per "
      "iteration, %d iterations\n\n",
      o.config.c_str(), world, threads, tc.ppo.num_envs, tc.ppo.steps_per_env, samples, o.iterations);
  std::printf("| processes x threads | whole loop samples/s | collect s/it | learn s/it |\n|---|---|---|---|\n");
  std::printf("| %d x %d | %.0f | %.3f | %.3f |\n", world, threads, samples * o.iterations / total,
              collect / o.iterations, learn / o.iterations);
  if (dist) {
    const int per_it_grad = tc.ppo.epochs * tc.ppo.minibatches;
    // One all-reduce per observation group and iteration (the normalisers take in an iteration at its end).
    const int per_it_norm = tc.run.actor_group == tc.run.critic_group ? 1 : 2;
    const double comm = per_it_grad * grad_s + per_it_norm * norm_s;
    std::printf(
        "\n| collective (Gloo, loopback) | size | per call | calls per iteration | per iteration "
        "|\n|---|---|---|---|---|\n");
    std::printf("| gradient bucket all-reduce | %lld floats (%.2f MB) | %.3f ms | %d | %.1f ms |\n",
                static_cast<long long>(params + 3), (params + 3) * 4 / 1e6, 1e3 * grad_s, per_it_grad,
                1e3 * per_it_grad * grad_s);
    std::printf("| normaliser moments all-reduce | %d doubles | %.3f ms | %d | %.1f ms |\n", 2 * obs + 1, 1e3 * norm_s,
                per_it_norm, 1e3 * per_it_norm * norm_s);
    std::printf("| one float (latency) | 4 bytes | %.3f ms | | |\n", 1e3 * tiny_s);
    std::printf("\ncollectives: %.1f ms of %.1f ms per iteration (%.1f%%)\n", 1e3 * comm, 1e3 * total / o.iterations,
                100 * comm / (total / o.iterations));
  }
  return 0;
}

}  // namespace mimicpool
