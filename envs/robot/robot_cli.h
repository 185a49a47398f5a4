// `mimicpool robot info|hold` and `mimicpool bench physics`.
#pragma once

#include "envs/common/commands.h"

namespace mimicpool {

void AddRobotCommands(CLI::App& app, CLI::App& bench, Commands& commands);

}  // namespace mimicpool
