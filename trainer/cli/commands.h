// How modules add subcommands to the one `mimicpool` binary: each Add*Commands() function registers its
// CLI11 subcommands together with the function that runs them; main() parses, sizes the thread pools,
// then runs the one that was chosen. No static registration: trainer/main.cc lists the modules.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <vector>

namespace mimicpool {

struct Command {
  CLI::App* app;
  std::function<int()> run;  // returns the process exit status
};

using Commands = std::vector<Command>;

}  // namespace mimicpool
