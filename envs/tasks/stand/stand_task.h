// "stand": hold the default pose under base pushes. A deliberately small second task, registered beside
// tracking, that shows what a task consists of: a config, an env on the shared robot simulation, a
// one-group observation and a few reward terms.
#pragma once

#include <memory>

#include "envs/common/config.h"
#include "envs/tasks/task.h"

namespace mimicpool {

std::shared_ptr<Task> MakeStandTask(const Config& config, const TaskOptions& options);

}  // namespace mimicpool
