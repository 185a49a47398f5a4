#include "envs/tasks/task.h"

#include "envs/common/error.h"

namespace mimicpool {

void TaskEnv::QueueClip(int, double) { throw Error("this task plays no reference clips"); }

TaskPool MakeTaskPool(const std::shared_ptr<const Task>& task, int num_envs, int num_threads, uint64_t seed,
                      int first_env_index) {
  TaskPool p;
  p.envs.assign(std::max(0, num_envs), nullptr);
  TaskEnv** envs = p.envs.data();
  p.pool = std::make_unique<EnvPool>(task->spec(), num_envs, num_threads, [&task, envs, seed, first_env_index](int i) {
    std::unique_ptr<TaskEnv> env = task->MakeEnv(seed, first_env_index + i);
    envs[i] = env.get();
    return std::unique_ptr<Env>(std::move(env));
  });
  return p;
}

}  // namespace mimicpool
