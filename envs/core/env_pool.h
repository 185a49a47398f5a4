// N environments stepped in parallel on an explicitly sized TBB arena, writing into preallocated
// contiguous float32 batch buffers (one row per env). No per-step allocation, no gather copy: a
// trainer reads the buffers in place through BatchView.
#pragma once

#include <functional>
#include <string>
#include <memory>
#include <vector>

#include <tbb/task_arena.h>

#include "envs/core/env.h"
#include "envs/core/spec.h"

namespace mimicpool {

// Raw pointers and shapes of the pool's buffers (valid for the pool's lifetime).
struct BatchView {
  int num_envs = 0;
  std::vector<const float*> obs;  // per group: num_envs x dim
  std::vector<int> obs_dim;
  const float* reward = nullptr;
  const uint8_t* terminated = nullptr;
  const uint8_t* truncated = nullptr;
  const float* info = nullptr;  // num_envs x info_dim
  int info_dim = 0;
};

class EnvPool {
 public:
  using EnvFactory = std::function<std::unique_ptr<Env>(int env_index)>;
  // Creates `num_envs` envs with the factory (each seeds its RNG from (seed, env_index) itself) on
  // `num_threads` worker threads (<= 0: the configured thread count).
  EnvPool(const EnvSpec& spec, int num_envs, int num_threads, const EnvFactory& factory);
  ~EnvPool();

  const EnvSpec& spec() const { return spec_; }
  int num_envs() const { return num_envs_; }
  int num_threads() const { return num_threads_; }
  BatchView view() const;

  // Resets every env.
  void Reset();
  // Steps every env with its row of `actions` (num_envs x action_dim).
  void Step(const float* actions);

  // Every env's state and the batch buffers, for exact resume (a trainer stores it in its checkpoint).
  std::string SaveState() const;
  void LoadState(const std::string& state);

  Env& env(int i) { return *envs_[i]; }
  const Env& env(int i) const { return *envs_[i]; }

 private:
  void ParallelFor(const std::function<void(int)>& fn);
  EnvSpec spec_;
  int num_envs_, num_threads_;
  std::vector<std::unique_ptr<Env>> envs_;
  std::vector<StepSlot> slots_;
  std::vector<std::vector<float>> obs_;
  std::vector<float> reward_, info_;
  std::vector<uint8_t> terminated_, truncated_;
  std::unique_ptr<tbb::task_arena> arena_;
};

}  // namespace mimicpool
