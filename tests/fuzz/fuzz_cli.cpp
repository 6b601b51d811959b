// libFuzzer target: cellrad's command line. The input is split at newlines into arguments
// (at most 64) and parsed by the very CLI the executable builds (app/commands.cpp), with every
// validator (numbers, ranges, choices, policies). Only parsing: running a parsed command would
// let the fuzzer name files to write. A parse must end in success, --help/--version, or a usage
// error; anything else (a crash, a sanitizer report, another exception) is a finding.
#include "commands.h"

#include <cstdint>
#include <sstream>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::string> args{"cellrad"};
  std::string cur;
  for (std::size_t i = 0; i < size && args.size() < 65; ++i) {
    const char c = static_cast<char>(data[i]);
    if (c == '\n') {
      args.push_back(cur);
      cur.clear();
    } else if (c != '\0') {  // argv strings cannot hold NUL
      cur += c;
    }
  }
  if (args.size() < 65) args.push_back(cur);
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());

  CLI::App app{"cellrad"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "cellrad " CELLRAD_VERSION);
  const auto commands = cellrad::app::add_commands(app);
  std::ostringstream out, err;
  try {
    app.parse(static_cast<int>(argv.size()), argv.data());
  } catch (const CLI::ParseError& e) {
    (void)app.exit(e, out, err);  // --help, --version and usage errors print through here
  }
  return 0;
}
