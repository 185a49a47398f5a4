// "amo": AMO's lower policy (envs/tasks/amo/amo_config.h for the settings, configs/tasks/amo_g1.toml).
// Observation groups: "student" (proprioception with sensor noise, commands, gait phase, the AMO module's
// output, 25 frames of history) and "teacher" (the same without noise or history, plus AMO's privileged
// terms: base velocity, torso roll-pitch-yaw, base height, foot contacts). Action: 15 lower-body joints.
#pragma once

#include <memory>

#include "envs/common/config.h"
#include "envs/tasks/task.h"

namespace mimicpool {

std::shared_ptr<Task> MakeAmoTask(const Config& config, const TaskOptions& options);

}  // namespace mimicpool
