// `mimicpool amo dataset|fit`: AMO's trajectory-optimisation dataset and its module.
#pragma once

#include "trainer/cli/commands.h"

namespace mimicpool {

void AddAmoCommands(CLI::App& app, CLI::App& bench, Commands& commands);

}  // namespace mimicpool
