// cellrad: CAD polygon meshes in, lit and measured radiosity solutions out (VTK for ParaView).
#include "commands.h"

#include <cellrad/core/quote.h>

#include <algorithm>
#include <iostream>
#include <new>
#include <string>
#include <vector>

using namespace cellrad::app;

namespace {
constexpr const char* kVersion = "cellrad " CELLRAD_VERSION;
}

int main(int argc, char** argv) {
  CLI::App app{"cellrad: progressive radiosity on CAD polygon meshes, with VTK output for ParaView"};
  app.require_subcommand(1);
  app.set_version_flag("--version", kVersion);
  set_command_line(argc, argv);
  const std::vector<Command> commands = add_commands(app);
  // --version on every (sub)command; a first word that names no command is said to be one.
  std::string names;
  const auto all = [](CLI::App*) { return true; };
  std::vector<CLI::App*> subs = app.get_subcommands(all);
  for (std::size_t k = 0; k < subs.size(); ++k) names += (k ? ", " : "") + subs[k]->get_name();
  for (std::size_t k = 0; k < subs.size(); ++k)
    for (auto* leaf : subs[k]->get_subcommands(all)) subs.push_back(leaf);
  for (auto* s : subs) s->set_version_flag("--version", kVersion);
  const auto known = [&](const std::string& w) {
    return std::any_of(subs.begin(), subs.end(), [&](CLI::App* s) { return s->get_parent() == &app && s->check_name(w); });
  };
  if (argc > 1 && argv[1][0] != '-' && !known(argv[1])) {
    std::cerr << "cellrad: unknown command " << cellrad::quote(argv[1]) << "; commands: " << names << "\n"
              << "Run with --help for more information.\n";
    return kExitBadInput;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kExitBadInput;
  }
  try {
    for (const auto& c : commands)
      if (c.sub->parsed()) return c.run();
  } catch (const std::bad_alloc&) {
    std::cerr << "cellrad: error: out of memory: the work needs more memory than this process may "
                 "allocate (RAM, ulimit -v or a cgroup limit); a larger --patch-size, fewer "
                 "--partitions or a smaller --cache-mb need less\n";
    return kExitFailure;
  } catch (const std::exception& e) {
    std::cerr << "cellrad: internal error: " << e.what() << "\n";
    return kExitFailure;
  }
  return kExitBadInput;
}
