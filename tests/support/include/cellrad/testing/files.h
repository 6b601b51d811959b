#pragma once
// Shared by the suites and benchmarks: paths into data/, a scratch folder per process, small
// scene files written there, and whole files read back.
#include <filesystem>
#include <string>

namespace cellrad::testing {

/// data/<rel> of the source tree.
[[nodiscard]] std::filesystem::path data(const std::string& rel);

/// A fresh scratch directory per test process (under the system temporary folder).
[[nodiscard]] std::filesystem::path scratch();

/// scratch()/sub, created: a suite's own folder, apart from the other suites of the same process.
[[nodiscard]] std::filesystem::path scratch(const std::string& sub);

/// Writes `text` to scratch()/name and returns the path.
std::filesystem::path write_file(const std::string& name, const std::string& text);

/// The whole file as bytes ("" if it cannot be read).
[[nodiscard]] std::string slurp(const std::filesystem::path& p);

}  // namespace cellrad::testing
