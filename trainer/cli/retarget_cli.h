// `mimicpool motion retarget` (BVH mocap to a robot dataset) and `mimicpool bench retarget`.
#pragma once

#include "trainer/cli/commands.h"

namespace mimicpool {

void AddRetargetCommands(CLI::App& motion, CLI::App& bench, Commands& commands);

}  // namespace mimicpool
