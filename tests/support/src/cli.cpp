#include <cellrad/testing/cli.h>

#include <cstdlib>
#include <sys/wait.h>

namespace cellrad::testing {

Run run_cellrad(const std::filesystem::path& folder, const std::string& args) {
  const auto out = folder / "stdout.txt", err = folder / "stderr.txt";
  const std::string cmd = std::string(CELLRAD_EXE) + " " + args + " >" + out.string() + " 2>" + err.string();
  const int st = std::system(cmd.c_str());
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, slurp(out), slurp(err)};
}

}  // namespace cellrad::testing
