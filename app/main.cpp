// cellrad: CAD polygon meshes in, lit and measured radiosity solutions out (VTK for ParaView).
#include "commands.h"

#include <iostream>
#include <new>
#include <vector>

using namespace cellrad::app;

int main(int argc, char** argv) {
  CLI::App app{"cellrad: progressive radiosity on CAD polygon meshes, with VTK output for ParaView"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "cellrad " CELLRAD_VERSION);
  set_command_line(argc, argv);
  const std::vector<Command> commands = add_commands(app);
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
