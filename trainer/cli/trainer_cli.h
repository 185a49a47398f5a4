// `mimicpool train|distill|eval|export` and `mimicpool bench train`.
#pragma once

#include "trainer/cli/commands.h"

namespace mimicpool {

void AddTrainerCommands(CLI::App& app, CLI::App& bench, Commands& commands);

}  // namespace mimicpool
