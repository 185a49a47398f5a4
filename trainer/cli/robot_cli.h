// `mimicpool robot info|hold` and `mimicpool bench physics`.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "envs/robot/robot.h"
#include "trainer/cli/commands.h"

namespace mimicpool {

// --robot CONFIG and --set KEY=VALUE, shared by every command that loads the robot.
struct RobotOptions {
  std::string config = kDefaultRobotConfig;
  std::vector<std::string> overrides;
  void Add(CLI::App* cmd);
  std::shared_ptr<const Robot> Load() const;
};

void AddRobotCommands(CLI::App& app, CLI::App& bench, Commands& commands);

}  // namespace mimicpool
