// mimicpool: one binary, subcommands contributed by each module.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>

#include "envs/common/error.h"
#include "envs/common/threads.h"
#include "envs/mujoco/mj_util.h"
#include "trainer/cli/amo_cli.h"
#include "trainer/cli/commands.h"
#include "trainer/cli/deploy_cli.h"
#include "trainer/cli/env_cli.h"
#include "trainer/cli/motion_cli.h"
#include "trainer/cli/robot_cli.h"
#include "trainer/cli/trainer_cli.h"

int main(int argc, char** argv) {
  using namespace mimicpool;
  // LibTorch's OpenMP workers spin while they wait by default; alternating with the env pool's TBB workers
  // (or any other load on the cores) that costs up to 10x in the PPO update. libgomp reads the policy when
  // it is loaded, before main, so the process re-executes itself once with it set.
  if (!std::getenv("OMP_WAIT_POLICY")) {
    setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
    execv("/proc/self/exe", argv);  // returns only on failure: then run on as we are
  }
  CLI::App app{"mimicpool: GPU-free training of humanoid whole-body motion-tracking controllers"};
  app.require_subcommand(1);
  int threads = 0;
  app.add_option("-j,--threads", threads, "worker threads for every pool (TBB, LibTorch, OpenBLAS); 0 = all cores")
      ->capture_default_str();
  CLI::App* bench = app.add_subcommand("bench", "benchmarks that print figures");
  bench->require_subcommand(1);

  Commands commands;
  AddRobotCommands(app, *bench, commands);
  AddMotionCommands(app, *bench, commands);
  AddEnvCommands(app, *bench, commands);
  AddTrainerCommands(app, *bench, commands);
  AddDeployCommands(app, *bench, commands);
  AddAmoCommands(app, *bench, commands);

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
