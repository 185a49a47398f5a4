// `mimicpool env layout` and `mimicpool bench env`.
#pragma once

#include "trainer/cli/commands.h"

namespace mimicpool {

void AddEnvCommands(CLI::App& app, CLI::App& bench, Commands& commands);

}  // namespace mimicpool
