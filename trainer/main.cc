// mimicpool: one binary, subcommands contributed by each module.
#include <cstdio>
#include <exception>

#include "envs/common/commands.h"
#include "envs/common/error.h"
#include "envs/common/threads.h"
#include "envs/mujoco/mj_util.h"
#include "envs/robot/robot_cli.h"
#include "envs/tasks/env_cli.h"
#include "motion_data/motion_cli.h"

int main(int argc, char** argv) {
  using namespace mimicpool;
  CLI::App app{"mimicpool: GPU-free training of humanoid whole-body motion-tracking controllers"};
  app.require_subcommand(1);
  int threads = 0;
  app.add_option("-j,--threads", threads,
                 "worker threads for every pool (TBB, LibTorch, OpenBLAS); 0 = all cores")
      ->capture_default_str();
  CLI::App* bench = app.add_subcommand("bench", "benchmarks that print figures");
  bench->require_subcommand(1);

  Commands commands;
  AddRobotCommands(app, *bench, commands);
  AddMotionCommands(app, *bench, commands);
  AddEnvCommands(app, *bench, commands);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    ConfigureThreads(threads);
    InstallMujocoHandlers();
    for (const Command& c : commands)
      if (c.app->parsed()) return c.run();
    std::fprintf(stderr, "mimicpool: no command chosen (see --help)\n");
    return 2;
  } catch (const Error& e) {
    std::fprintf(stderr, "mimicpool: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mimicpool: unexpected error: %s\n", e.what());
    return 1;
  }
}
