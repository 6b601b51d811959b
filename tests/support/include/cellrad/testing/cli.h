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

/// Runs `cellrad ARGS` (the binary built with this tree) with stdout and stderr captured in
/// files under `folder`.
[[nodiscard]] Run run_cellrad(const std::filesystem::path& folder, const std::string& args);

}  // namespace cellrad::testing
