#pragma once
// Shared by the mesh readers (internal): whole-file reads, strict number parsing, and a line
// cursor that hands out blank-separated tokens with their 1-based line numbers.
#include <cellrad/core/expected.h>
#include <cellrad/core/quote.h>
#include <cellrad/meshing/tolerances.h>
#include <cellrad/meshing/scene.h>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

namespace cellrad::meshing::detail {

/// The whole file, or an Error naming it. Refuses directories and missing files. The size is
/// taken first and the buffer allocated once, so a file too large for the process's memory is
/// refused with its size (the stream copy it replaces dropped an allocation failure silently
/// and returned the part read so far: a truncated scene that could pass as valid).
inline Expected<std::string> read_bytes(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    return bad_input(path.string(), 0, "no such file (or not a regular file)");
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return bad_input(path.string(), 0, "cannot read the file's size: " + ec.message());
  std::ifstream in(path, std::ios::binary);
  if (!in) return bad_input(path.string(), 0, "cannot open file for reading");
  std::string bytes;
  try {
    bytes.resize(size);
  } catch (const std::bad_alloc&) {
    return Error{ErrorKind::OutOfMemory,
                 "out of memory: reading the file needs " + std::to_string(size >> 20) +
                     " MiB and the process cannot allocate it (a memory limit?)",
                 path.string(), 0};
  } catch (const std::length_error&) {
    return bad_input(path.string(), 0, "file too large to read (" + std::to_string(size) + " bytes)");
  }
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uintmax_t>(in.gcount()) != size || in.bad())
    return bad_input(path.string(), 0, "read error: got " + std::to_string(in.gcount()) + " of " +
                                           std::to_string(size) + " bytes (was the file changed while read?)");
  return bytes;
}

/// `text` without a leading UTF-8 byte-order mark (editors on Windows write one; it is not
/// content). Only for text formats: a binary STL header may begin with those bytes.
inline std::string_view skip_bom(std::string_view text) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  return text;
}

/// Refuses (at file:line) a path that does not resolve inside `root` (both with symbolic links
/// and `..` resolved): ReadOptions::confine.
inline Status check_confined(const std::filesystem::path& p, const std::filesystem::path& root, const std::string& file, int line) {
  std::error_code ea, eb;
  const auto target = std::filesystem::weakly_canonical(p, ea), base = std::filesystem::weakly_canonical(root, eb);
  if (!ea && !eb) {
    auto t = target.begin();
    auto b = base.begin();
    while (b != base.end() && t != target.end() && *b == *t) { ++b; ++t; }
    if (b == base.end() && t != target.end()) return {};
  }
  return bad_input(file, line, quote(p.string(), 200) + " is outside the scene's folder " + quote(base.string(), 200) + " (--confine)");
}

/// Why a vertex coordinate cannot be used, or "" (see limits::kMaxCoordinateAbs).
inline std::string coordinate_problem(double c) {
  if (!std::isfinite(c)) return "is not finite";
  if (std::abs(c) > limits::kMaxCoordinateAbs)
    return "is beyond the supported magnitude 1e15 m (the solver's powers of distances must stay finite)";
  return {};
}

/// A decimal floating-point number, the whole token (no trailing garbage). "nan"/"inf" parse,
/// so callers must check finiteness themselves and say so in their message.
inline bool parse_double(std::string_view s, double& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, out);
  return ec == std::errc() && ptr == end;
}

template <class Int>
bool parse_int(std::string_view s, Int& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, out);
  return ec == std::errc() && ptr == end;
}

inline bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

inline std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_blank(line[i])) ++i;
    std::size_t j = i;
    while (j < line.size() && !is_blank(line[j])) ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

/// Walks a text buffer line by line. `next` skips lines that are blank or (when `comment` is
/// set) start with it after blanks, and returns the tokens of the next line with content.
class LineCursor {
 public:
  LineCursor(std::string_view text, char comment) : text_(text), comment_(comment) {}
  LineCursor(std::string_view text, char comment, std::size_t pos, int line)
      : text_(text), comment_(comment), pos_(pos), line_(line) {}

  /// False at the end of the text.
  bool next(std::vector<std::string_view>& tokens) {
    while (pos_ < text_.size()) {
      std::size_t e = text_.find('\n', pos_);
      if (e == std::string_view::npos) e = text_.size();
      std::string_view line = text_.substr(pos_, e - pos_);
      pos_ = e + 1;
      ++line_;
      if (comment_) {
        if (auto c = line.find(comment_); c != std::string_view::npos) line = line.substr(0, c);
      }
      tokens = split(line);
      if (!tokens.empty()) return true;
    }
    return false;
  }
  [[nodiscard]] int line() const { return line_; }             // line of the last `next`
  [[nodiscard]] std::size_t offset() const { return pos_; }     // start of the following line

  /// Lines left after the current one (an upper bound on the elements still to come).
  [[nodiscard]] std::size_t lines_left() const {
    if (pos_ >= text_.size()) return 0;
    std::size_t n = 1;
    for (std::size_t k = pos_; k < text_.size(); ++k) n += text_[k] == '\n';
    return n;
  }

 private:
  std::string_view text_;
  char comment_;
  std::size_t pos_ = 0;
  int line_ = 0;
};


/// A bare mesh: vertices and polygons, default material, one group named after the file.
inline InputScene bare_scene(const std::filesystem::path& path, bool binary) {
  InputScene s;
  s.source = path.string();
  s.groups = {path.stem().string()};
  s.files = {{path.string(), binary}};
  return s;
}

inline void add_face(InputScene& s, const std::vector<std::uint32_t>& ids, std::uint32_t line) {
  s.face_indices.insert(s.face_indices.end(), ids.begin(), ids.end());
  s.face_offsets.push_back(static_cast<std::uint32_t>(s.face_indices.size()));
  s.face_material.push_back(0);
  s.face_line.push_back(line);
  s.face_group.push_back(0);
}

/// Vertex and face counts a file may declare: the indices are 32-bit.
inline constexpr std::uint64_t kMaxElements = std::numeric_limits<std::uint32_t>::max() / 2;

}  // namespace cellrad::meshing::detail
