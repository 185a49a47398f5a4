// The interface between a task and everything that runs one (train, distill, eval, export, clean, env
// layout, bench env). A task is its config, its env spec (observation groups, action size, info names) and
// an env factory, made by name from a config's `[task] name = "..."` through the explicit list in
// task_registry.cc. The trainer reads episode statistics from the info names alone:
//   done, time_out, episode_length, episode_return, physics_reset   every task, in any order
//   step/<x>     a per-step measure, averaged over the rollout's steps (metrics.csv: mean_<x>)
//   rew/<term>   an episode's sum of one reward term (on the step the episode ends)
//   term/<why>   1 on the step an episode ends for that reason
// Anything else (clip, eval/..., eval_body/...) belongs to the task and the commands that know it.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "envs/common/config.h"
#include "envs/core/env.h"
#include "envs/core/env_pool.h"
#include "envs/core/spec.h"
#include "envs/robot/robot.h"
#include "envs/tasks/obs_layout.h"
#include "envs/tasks/policy_fields.h"

namespace mimicpool {

class MotionLibrary;

// Wall time spent in each part of an env step (filled only when the task's timing is on: bench env).
struct StepTimes {
  double physics = 0, observations = 0, rewards = 0, resets = 0;  // seconds
  double mj_step = 0;  // the part of `physics` inside mj_step itself (the rest: PD, pushes, kinematics)
};

// An env of a task: the pool's interface plus what the commands around the pool read.
class TaskEnv : public Env {
 public:
  const StepTimes& times() const { return times_; }
  // Physics blow-ups since construction (each reset the env).
  long physics_resets() const { return physics_resets_; }
  // Tasks that play reference clips: the next episode plays `clip` from `start_time` (s). Others throw.
  virtual void QueueClip(int clip, double start_time);
  // What `mimicpool play` draws after a step: the robot's simulation now (the env's own model copy when
  // randomisation writes model fields; null for an env without one) and, for tasks that play reference
  // clips, the reference pose at the episode's current time as a full qpos of that model (nq values;
  // false for other tasks). Read between steps only.
  virtual const mjModel* model() const { return nullptr; }
  virtual const mjData* data() const { return nullptr; }
  virtual bool ReferenceQpos(std::vector<double>* qpos) const { return false; }

 protected:
  StepTimes times_;
  long physics_resets_ = 0;
};

// How a command wants the task built (each task applies what concerns it).
struct TaskOptions {
  std::shared_ptr<MotionLibrary> motions;  // use this library instead of the config's datasets
  bool load_motions = true;                // false: read no dataset (layout, export, inference)
  bool evaluation = false;                 // play clips from frame 0, end episodes by H2O's criterion only
  bool randomize = true;                   // false: domain randomisation and sensor noise off
  std::optional<std::vector<std::string>> datasets, splits;  // instead of the config's
};

class Task {
 public:
  virtual ~Task() = default;
  virtual std::string name() const = 0;
  const EnvSpec& spec() const { return spec_; }
  const ObsLayout& layout() const { return layout_; }
  const Robot& robot() const { return *robot_; }
  const std::shared_ptr<const Robot>& shared_robot() const { return robot_; }
  // Env `env_index` of a pool; it seeds its random stream from (seed, env_index).
  virtual std::unique_ptr<TaskEnv> MakeEnv(uint64_t seed, int env_index) const = 0;
  // The reference clips, for tasks that track motion (null otherwise).
  virtual MotionLibrary* motions() const { return nullptr; }
  // Whether envs copy the model (model-writing randomisation on): for memory figures.
  virtual bool copies_model() const = 0;
  // What an exported policy's description (policy.json) needs beyond the robot config: the action's
  // meaning, how the observation group `group` is fed, the evaluation's failure criterion.
  virtual TaskPolicyFields PolicyFields(const std::string& group) const = 0;
  // One line on the action, for `env layout`.
  virtual std::string ActionText() const = 0;
  // Benchmark instrumentation: envs fill TaskEnv::times() when on (set before making envs).
  virtual void set_time_parts(bool on) = 0;

 protected:
  std::shared_ptr<const Robot> robot_;
  EnvSpec spec_;
  ObsLayout layout_;
};

// A pool of a task's envs with typed access to them; env i seeds from (seed, first_env_index + i). A
// training process of a multi-process run passes rank x num_envs, so every env of the run has its own stream.
struct TaskPool {
  std::unique_ptr<EnvPool> pool;
  std::vector<TaskEnv*> envs;  // owned by the pool
};
TaskPool MakeTaskPool(const std::shared_ptr<const Task>& task, int num_envs, int num_threads, uint64_t seed,
                      int first_env_index = 0);

// The registry (task_registry.cc): the task named by `[task] name` (default "tracking").
std::shared_ptr<Task> MakeTask(const Config& config, const TaskOptions& options = {});
// Reads and checks the task's sections of `config` without building anything heavy (so that
// Config::CheckAllUsed can run before datasets are loaded).
void ParseTaskSections(const Config& config);
std::string TaskName(const Config& config);
// Whether the named task plays reference clips (eval's H2O metrics) or follows commands (eval's averages).
bool TaskPlaysClips(const Config& config);
// Registered task names.
std::vector<std::string> TaskNames();

// The config the env commands use when none is given.
constexpr const char* kDefaultTaskConfig = "configs/tasks/tracking_g1.toml";

}  // namespace mimicpool
