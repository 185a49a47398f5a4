// `mimicpool serve|stream` and `mimicpool bench deploy` (trainer/deploy).
#pragma once

#include "trainer/cli/commands.h"

namespace mimicpool {

void AddDeployCommands(CLI::App& app, CLI::App& bench, Commands& commands);

}  // namespace mimicpool
