#pragma once
// Running the `cellrad` binary from the app suites: its exit code, stdout and stderr.
#include <cellrad/testing/files.h>

#include <filesystem>
#include <string>

namespace cellrad::testing {

struct Run {
  int code;  // exit status; -1 if it did not exit normally (a signal)
  std::string out, err;
};

/// The path of the `cellrad` binary built with this tree (for tests that start it themselves).
[[nodiscard]] const char* cellrad_exe();

/// Runs `cellrad ARGS` (the binary built with this tree) with stdout and stderr captured in
/// files under `folder`.
[[nodiscard]] Run run_cellrad(const std::filesystem::path& folder, const std::string& args);

/// The same with `env` (e.g. "A=1 B=2") set for the run.
[[nodiscard]] Run run_cellrad_env(const std::filesystem::path& folder, const std::string& env, const std::string& args);

/// The same on a disk that is full after `bytes` bytes of cellrad's temporary output files (an
/// LD_PRELOAD seam failing write(2) with ENOSPC).
[[nodiscard]] Run run_cellrad_disk_full_after(const std::filesystem::path& folder, long long bytes, const std::string& args);

/// The same with the LD_PRELOAD seam of tests/support/src/fail_writes.cpp loaded and `env` (its
/// CELLRAD_FAIL_WRITES_* and CELLRAD_KILL_AFTER_RENAMES settings) set.
[[nodiscard]] Run run_cellrad_seam(const std::filesystem::path& folder, const std::string& env, const std::string& args);

/// Why run_cellrad_limited cannot apply here ("prlimit not installed", or AddressSanitizer, which
/// reserves terabytes of address space), or empty when it can.
[[nodiscard]] std::string why_memory_cannot_be_limited();

/// The same under `prlimit --as=BYTES` (an address-space limit, as `ulimit -v`).
[[nodiscard]] Run run_cellrad_limited(const std::filesystem::path& folder, long long address_space_bytes, const std::string& args);

}  // namespace cellrad::testing
