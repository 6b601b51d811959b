#pragma once
// Files appear whole or not at all, and never where they would destroy something.
//   1. check_output_targets, before any work: no output is an input, a device, a directory or a
//      link; no two outputs are one file; each folder can be written.
//   2. write_atomically: the content goes to a temporary sibling (same folder, so the rename is
//      atomic on one file system), is checked (non-empty), fsynced, renamed over the target, and
//      the folder is fsynced. Any failure removes the temporary and names the OS reason.
// Temporaries left by killed runs (`NAME.tmp.PID` whose PID no longer runs) are removed by the
// next write of NAME.
#include <cellrad/core/expected.h>

#include <filesystem>
#include <functional>
#include <span>
#include <string>
#include <string_view>

namespace cellrad::exporting {

/// A file cellrad is about to write, and the option that named it (for messages).
struct OutputTarget {
  std::filesystem::path path;
  std::string option;  // e.g. "-o", "--report"
};

/// Refuses (ErrorKind::BadInput) an output that is one of `inputs` (same file, by device and
/// inode), an existing device, directory, FIFO, socket or symbolic link, a second name of another
/// output, or in a folder that exists but cannot be written.
[[nodiscard]] Status check_output_targets(std::span<const OutputTarget> outputs,
                                          std::span<const std::string> inputs);

/// Calls `write(tmp_path)`; if it succeeds and left a non-empty file, fsyncs it and renames it
/// to `path` (creating the parent directory). On failure the temporary file is removed.
[[nodiscard]] Status write_atomically(const std::filesystem::path& path,
                                      const std::function<Status(const std::filesystem::path&)>& write);

/// Writes `bytes` to `path` atomically with POSIX write(2), every short write and error checked.
[[nodiscard]] Status write_bytes_atomically(const std::filesystem::path& path, std::string_view bytes);

/// Writes `text` to `path` atomically (write_bytes_atomically).
[[nodiscard]] Status write_text_atomically(const std::filesystem::path& path, const std::string& text);

}  // namespace cellrad::exporting
