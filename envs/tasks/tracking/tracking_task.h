// The tracking task behind the generic Task interface (registered as "tracking" in task_registry.cc).
#pragma once

#include <memory>

#include "envs/tasks/task.h"
#include "envs/tasks/tracking/tracking_env.h"

namespace mimicpool {

class TrackingTask : public Task {
 public:
  explicit TrackingTask(std::shared_ptr<TrackingShared> shared);
  std::string name() const override { return "tracking"; }
  std::unique_ptr<TaskEnv> MakeEnv(uint64_t seed, int env_index) const override;
  MotionLibrary* motions() const override { return shared_->motions.get(); }
  bool copies_model() const override { return shared_->config.dr.ModifiesModel(); }
  TaskPolicyFields PolicyFields(const std::string& group) const override;
  std::string ActionText() const override;
  void set_time_parts(bool on) override { shared_->time_parts = on; }
  const std::shared_ptr<TrackingShared>& shared() const { return shared_; }

 private:
  std::shared_ptr<TrackingShared> shared_;
};

// The registry's entry: parses the tracking sections of `config`, applies `options`, builds the task.
std::shared_ptr<Task> MakeTrackingTask(const Config& config, const TaskOptions& options);
// The task config with `options` applied (evaluation mode, randomisation off, other datasets).
TrackingConfig TrackingConfigFor(const Config& config, const TaskOptions& options);

}  // namespace mimicpool
