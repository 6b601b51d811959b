// The subcommands, in the order `cellrad --help` lists them.
#include "commands.h"

namespace cellrad::app {

std::vector<Command> add_commands(CLI::App& app) {
  return {add_solve(app), add_check(app), add_bench(app), add_viewfactors(app), add_render(app), add_sweep(app)};
}

}  // namespace cellrad::app
