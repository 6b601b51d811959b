#pragma once
// Files appear whole or not at all: written to a temporary sibling, then renamed.
#include <cellrad/core/expected.h>

#include <filesystem>
#include <functional>
#include <string>

namespace cellrad::exporting {

/// Calls `write(tmp_path)` and, if it succeeds and the file exists, renames tmp_path to `path`
/// (creating the parent directory). On failure the temporary file is removed.
[[nodiscard]] Status write_atomically(const std::filesystem::path& path,
                                      const std::function<Status(const std::filesystem::path&)>& write);

/// Writes `text` to `path` atomically.
[[nodiscard]] Status write_text_atomically(const std::filesystem::path& path, const std::string& text);

}  // namespace cellrad::exporting
