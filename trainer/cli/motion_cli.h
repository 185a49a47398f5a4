// `mimicpool motion import|info|check|synth` and `mimicpool bench motion`.
#pragma once

#include "motion_data/split_rule.h"
#include "trainer/cli/commands.h"

namespace mimicpool {

// --split, --test PATTERN and --test-list FILE (motion_data/split_rule.h), for the commands that read folders.
void AddSplitOptions(CLI::App* cmd, SplitRule* rule);

void AddMotionCommands(CLI::App& app, CLI::App& bench, Commands& commands);

}  // namespace mimicpool
