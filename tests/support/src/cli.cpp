#include <cellrad/testing/cli.h>

#include <cstdlib>
#include <sys/wait.h>

namespace cellrad::testing {

const char* cellrad_exe() { return CELLRAD_EXE; }

Run run_cellrad(const std::filesystem::path& folder, const std::string& args) { return run_cellrad_env(folder, "", args); }

Run run_cellrad_seam(const std::filesystem::path& folder, const std::string& env, const std::string& args) {
  return run_cellrad_env(folder, std::string("LD_PRELOAD=") + CELLRAD_FAIL_WRITES_LIB + " " + env +
                             // under AddressSanitizer (scripts/sanitize.sh) the seam precedes its runtime
                             " ASAN_OPTIONS=verify_asan_link_order=0:${ASAN_OPTIONS:-}",
                         args);
}

Run run_cellrad_disk_full_after(const std::filesystem::path& folder, long long bytes, const std::string& args) {
  return run_cellrad_seam(folder, "CELLRAD_FAIL_WRITES_AFTER=" + std::to_string(bytes), args);
}

namespace {
Run run_command(const std::filesystem::path& folder, const std::string& prefix, const std::string& args) {
  const auto out = folder / "stdout.txt", err = folder / "stderr.txt";
  const std::string cmd = prefix + std::string(CELLRAD_EXE) + " " + args + " >" + out.string() + " 2>" + err.string();
  const int st = std::system(cmd.c_str());
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, slurp(out), slurp(err)};
}
}  // namespace

Run run_cellrad_env(const std::filesystem::path& folder, const std::string& env, const std::string& args) {
  return run_command(folder, env.empty() ? "" : "env " + env + " ", args);
}

std::string why_memory_cannot_be_limited() {
#if defined(__SANITIZE_ADDRESS__)
  return "AddressSanitizer reserves terabytes of address space";
#else
  return std::system("prlimit --version >/dev/null 2>&1") == 0 ? "" : "prlimit not installed";
#endif
}

Run run_cellrad_limited(const std::filesystem::path& folder, long long address_space_bytes, const std::string& args) {
  return run_command(folder, "prlimit --as=" + std::to_string(address_space_bytes) + " ", args);
}

}  // namespace cellrad::testing
