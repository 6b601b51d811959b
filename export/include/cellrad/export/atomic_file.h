#pragma once
// Files appear whole or not at all, and never where they would destroy something.
//   1. check_output_targets, before any work: no output is an input, a device, a directory or a
//      link; no two outputs are one file; each folder can be written.
//   2. write_atomically: the content goes to a temporary sibling (same folder, so the rename is
//      atomic on one file system), is checked (non-empty), fsynced, renamed over the target, and
//      the folder is fsynced. Any failure removes the temporary and names the OS reason.
//   3. OutputGroup: outputs that belong together (a .vtp and its .json report) are all staged
//      first and renamed only when every one was written, so a failure of any leaves all the
//      previous files; the renames follow a journal (`.cellrad-commit.PID` in the first output's
//      folder), so a run killed between them is completed by the next cellrad write there.
// Temporaries left by killed runs (`NAME.tmp.PID` whose PID no longer runs) are removed by the
// next write of NAME.
#include <cellrad/core/expected.h>

#include <filesystem>
#include <functional>
#include <iosfwd>
#include <span>
#include <string>
#include <string_view>
#include <vector>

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
/// to `path` (creating the parent directory). On failure the temporary file is removed. While an
/// OutputGroup is open on this thread, the rename waits for the group's commit().
[[nodiscard]] Status write_atomically(const std::filesystem::path& path,
                                      const std::function<Status(const std::filesystem::path&)>& write);

/// Writes `bytes` to `path` atomically with POSIX write(2), every short write and error checked,
/// then reads back the temporary's size and first 4 KiB and compares them before the rename.
[[nodiscard]] Status write_bytes_atomically(const std::filesystem::path& path, std::string_view bytes);

/// Writes what `write` puts on the stream it is given to `path` atomically, without holding the
/// file in memory (VTK's XML writer streams a .vtp of 10^6 patches, ~140 MB): write(2) behind a
/// 1 MiB buffer, every call checked; after the first failure the rest is discarded and the OS
/// reason returned (the stream itself never fails); then the size and first 4 KiB are read back
/// and compared, as write_bytes_atomically does.
[[nodiscard]] Status write_stream_atomically(const std::filesystem::path& path,
                                             const std::function<Status(std::ostream&)>& write);

/// Writes `text` to `path` atomically (write_bytes_atomically).
[[nodiscard]] Status write_text_atomically(const std::filesystem::path& path, const std::string& text);

/// Outputs replaced together or not at all. While a group is open (one per thread), every
/// write_atomically on this thread stages its file (written, checked, fsynced) instead of
/// renaming it; commit() renames them all, in the order written. A group destroyed without a
/// successful commit removes what it staged, and the previous files stay as they were.
class OutputGroup {
 public:
  OutputGroup();
  ~OutputGroup();
  OutputGroup(const OutputGroup&) = delete;
  OutputGroup& operator=(const OutputGroup&) = delete;

  /// Writes the journal (atomically: it is the commit point), renames every staged file over
  /// its target, syncs the folders and removes the journal. After a failure here the journal
  /// stays and the next write in that folder completes the renames.
  [[nodiscard]] Status commit();

  struct Staged {
    std::filesystem::path tmp, target;
  };
  void add(Staged s);

 private:
  std::vector<Staged> staged_;
  OutputGroup* outer_;
  bool committed_ = false;
};

/// Completes the renames of commits that a killed run left journalled in `dir` (called by every
/// write; public for tests and for tools that read outputs). Returns how many it completed.
std::size_t recover_interrupted_commits(const std::filesystem::path& dir);

}  // namespace cellrad::exporting
