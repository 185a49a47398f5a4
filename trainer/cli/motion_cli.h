// `mimicpool motion import|info|check|synth` and `mimicpool bench motion`.
#pragma once

#include "trainer/cli/commands.h"

namespace mimicpool {

void AddMotionCommands(CLI::App& app, CLI::App& bench, Commands& commands);

}  // namespace mimicpool
