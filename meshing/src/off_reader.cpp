// ASCII OFF: "[ST][C][N]OFF", then "nv nf ne", nv vertex lines, nf face lines.
#include "reader_util.h"

#include <cellrad/meshing/mesh_readers.h>

namespace cellrad::meshing {

using namespace detail;

Expected<InputScene> read_off(const std::filesystem::path& path) {
  const std::string file = path.string();
  auto bytes = read_bytes(path);
  if (!bytes) return bytes.error();
  const std::string_view text = skip_bom(*bytes);
  LineCursor cur(text, '#');
  std::vector<std::string_view> t;
  if (!cur.next(t)) return bad_input(file, 0, "empty file: expected an OFF header");

  // Header keyword, possibly followed by the counts on the same line.
  std::string_view kw = t[0];
  const bool binary = t.size() > 1 && t[1] == "BINARY";
  std::size_t extra_tex = 0, extra_normal = 0;
  bool colour = false;
  std::string_view k = kw;
  if (k.substr(0, 2) == "ST") { extra_tex = 2; k.remove_prefix(2); }
  if (!k.empty() && k.front() == 'C') { colour = true; k.remove_prefix(1); }
  if (!k.empty() && k.front() == 'N') { extra_normal = 3; k.remove_prefix(1); }
  if (!k.empty() && (k.front() == '4' || k.front() == 'n'))
    return bad_input(file, cur.line(), "only 3D OFF is supported (got " + quote(kw) + ")");
  if (k != "OFF") return bad_input(file, cur.line(), "not an OFF file: expected 'OFF' header, got " + quote(kw));
  if (binary)
    return bad_input(file, cur.line(), "binary OFF is not supported: convert it to ASCII OFF or PLY");
  (void)colour;  // colours follow the coordinates (and normals/texture coordinates) and are skipped

  std::vector<std::string_view> counts(t.begin() + 1, t.end());
  if (counts.empty()) {
    if (!cur.next(t)) return bad_input(file, cur.line(), "missing the vertex and face counts after 'OFF'");
    counts = t;
  }
  const int counts_line = cur.line();
  std::uint64_t nv = 0, nf = 0, ne = 0;
  if (counts.size() < 2 || counts.size() > 3 || !parse_int(counts[0], nv) || !parse_int(counts[1], nf) ||
      (counts.size() == 3 && !parse_int(counts[2], ne)))
    return bad_input(file, counts_line, "expected 'vertex_count face_count [edge_count]' (non-negative integers)");
  if (nv > kMaxElements || nf > kMaxElements)
    return bad_input(file, counts_line, "vertex or face count too large");
  // Each element takes a line of its own: a count the rest of the file cannot hold is an error
  // here, before anything is allocated.
  const std::size_t left = cur.lines_left();
  if (nv + nf > left)
    return bad_input(file, counts_line, "header declares " + std::to_string(nv) + " vertices and " +
                                            std::to_string(nf) + " faces but the file has only " +
                                            std::to_string(left) + " more lines");
  if (nf == 0) return bad_input(file, counts_line, "empty scene: the file declares no faces");

  InputScene s = bare_scene(path, false);
  s.vertices.reserve(nv);
  for (std::uint64_t i = 0; i < nv; ++i) {
    if (!cur.next(t))
      return bad_input(file, cur.line(), "file ends after " + std::to_string(i) + " of " + std::to_string(nv) + " vertices");
    if (t.size() < 3 + extra_normal + extra_tex)
      return bad_input(file, cur.line(), "vertex needs " + std::to_string(3 + extra_normal + extra_tex) +
                                             " values, got " + std::to_string(t.size()));
    double c[3];
    for (int a = 0; a < 3; ++a) {
      if (!parse_double(t[a], c[a])) return bad_input(file, cur.line(), "cannot parse vertex coordinate " + quote(t[a]));
      if (auto why = coordinate_problem(c[a]); !why.empty()) return bad_input(file, cur.line(), "vertex coordinate " + quote(t[a]) + " " + why);
    }
    for (std::size_t a = 3; a < t.size(); ++a) {
      double d;
      if (!parse_double(t[a], d) || !std::isfinite(d))
        return bad_input(file, cur.line(), "cannot parse vertex value " + quote(t[a]));
    }
    s.vertices.push_back({c[0], c[1], c[2]});
  }
  std::vector<std::uint32_t> ids;
  for (std::uint64_t f = 0; f < nf; ++f) {
    if (!cur.next(t))
      return bad_input(file, cur.line(), "file ends after " + std::to_string(f) + " of " + std::to_string(nf) + " faces");
    std::uint64_t n = 0;
    if (!parse_int(t[0], n)) return bad_input(file, cur.line(), "cannot parse the face's vertex count " + quote(t[0]));
    if (n < 3) return bad_input(file, cur.line(), "face needs at least 3 vertices, got " + std::to_string(n));
    if (t.size() < 1 + n)
      return bad_input(file, cur.line(), "face declares " + std::to_string(n) + " vertices but lists " +
                                             std::to_string(t.size() - 1) + " values");
    ids.clear();
    for (std::uint64_t k2 = 0; k2 < n; ++k2) {
      std::int64_t idx = 0;
      const auto tok = t[1 + k2];
      if (!parse_int(tok, idx)) return bad_input(file, cur.line(), "cannot parse face index " + quote(tok));
      if (idx < 0 || static_cast<std::uint64_t>(idx) >= nv)
        return bad_input(file, cur.line(), "face index " + std::to_string(idx) + " out of range (" +
                                               std::to_string(nv) + " vertices, 0-based)");
      ids.push_back(static_cast<std::uint32_t>(idx));
    }
    for (std::size_t a = 1 + n; a < t.size(); ++a) {  // face colour
      double d;
      if (!parse_double(t[a], d) || !std::isfinite(d))
        return bad_input(file, cur.line(), "cannot parse face colour value " + quote(t[a]));
    }
    add_face(s, ids, static_cast<std::uint32_t>(cur.line()));
  }
  if (cur.next(t)) return bad_input(file, cur.line(), "unexpected content after the last face");
  return s;
}

}  // namespace cellrad::meshing
