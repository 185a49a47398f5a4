// The interface between the generic pool and a task. The pool knows nothing of the task: it hands each
// env a StepSlot pointing into the pool's contiguous batch buffers, and the env writes its row there.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mimicpool {

// Where one env writes its results for the current step: rows of the pool's batch buffers.
struct StepSlot {
  std::vector<float*> obs;  // one row per observation group (EnvSpec order)
  float* reward = nullptr;
  uint8_t* terminated = nullptr;  // the episode ended by failure (no bootstrap)
  uint8_t* truncated = nullptr;   // the episode ended by time-out (bootstrap)
  float* info = nullptr;          // EnvSpec::info_names row
};

class Env {
 public:
  virtual ~Env() = default;
  // Starts a new episode and writes its first observation (reward 0, flags clear).
  virtual void Reset(const StepSlot& slot) = 0;
  // Applies one action (EnvSpec::action_dim floats) and writes the results. An episode that ends is
  // reset inside the same call: the flags say why the last one ended, the observation is the new
  // episode's first, the info row carries the finished episode's sums.
  virtual void Step(const float* action, const StepSlot& slot) = 0;
  // Called after every parallel Step/Reset, sequentially in env order: the place for updates of state
  // shared between envs (e.g. motion sampling weights), so that results do not depend on threads.
  virtual void AfterStep() {}
  // Serialisable state for exact resume (RNG and episode state); empty if not supported.
  virtual std::string SaveState() const { return {}; }
  virtual void LoadState(const std::string& state) {}
};

}  // namespace mimicpool
