// STL, binary or ASCII. Every facet repeats its corners; bitwise-equal corners are shared here.
#include "reader_util.h"

#include <cellrad/meshing/mesh_readers.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <cstring>
#include <map>
#include <tuple>

namespace cellrad::meshing {

using namespace detail;

namespace {

bool iequals(std::string_view a, std::string_view b) {
  return a.size() == b.size() &&
         std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) { return std::tolower(x) == std::tolower(y); });
}

/// Shares corners with equal coordinates (== on doubles, so -0 and +0 are one corner).
class CornerPool {
 public:
  explicit CornerPool(InputScene& s) : s_(s) {}
  std::uint32_t id(const Vec3& p) {
    auto [it, inserted] = ids_.emplace(std::make_tuple(p.x + 0.0, p.y + 0.0, p.z + 0.0),
                                       static_cast<std::uint32_t>(s_.vertices.size()));
    if (inserted) s_.vertices.push_back(p);
    return it->second;
  }

 private:
  InputScene& s_;
  std::map<std::tuple<double, double, double>, std::uint32_t> ids_;
};

float le_float(const char* p) {
  std::uint32_t u;
  std::memcpy(&u, p, 4);
  if constexpr (std::endian::native == std::endian::big) u = __builtin_bswap32(u);
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

Expected<InputScene> read_binary(const std::filesystem::path& path, std::string_view d, std::uint32_t n) {
  InputScene s = bare_scene(path, true);
  CornerPool pool(s);
  std::vector<std::uint32_t> ids(3);
  for (std::uint32_t f = 0; f < n; ++f) {
    const char* rec = d.data() + 84 + 50 * std::size_t(f);
    for (int k = 0; k < 3; ++k) {
      const char* p = rec + 12 + 12 * k;  // after the facet normal, which is ignored
      const Vec3 v{le_float(p), le_float(p + 4), le_float(p + 8)};
      for (double c : {v.x, v.y, v.z})
        if (auto why = coordinate_problem(c); !why.empty())
          return bad_input(path.string(), 0, "facet #" + std::to_string(f) + ": vertex coordinate " + short_number(c) + " " + why);
      ids[k] = pool.id(v);
    }
    add_face(s, ids, f);
  }
  return s;
}

Expected<InputScene> read_ascii(const std::filesystem::path& path, std::string_view text) {
  const std::string file = path.string();
  InputScene s = bare_scene(path, false);
  s.groups.clear();
  CornerPool pool(s);
  LineCursor cur(text, 0);
  std::vector<std::string_view> t;
  enum class State { Outside, Solid, Facet, Loop, EndLoop } st = State::Outside;
  std::vector<std::uint32_t> ids;
  int facet_line = 0;
  std::uint32_t group = 0;
  auto expect = [&](const char* what) {
    return bad_input(file, cur.line(), std::string("expected ") + what + ", got " + quote(t[0]));
  };
  while (cur.next(t)) {
    const auto kw = t[0];
    switch (st) {
      case State::Outside: {
        if (!iequals(kw, "solid")) return expect("'solid'");
        std::string name = t.size() > 1 ? std::string(t[1]) : path.stem().string();
        for (std::size_t k = 2; k < t.size(); ++k) {
          name += ' ';
          name += t[k];
        }
        group = static_cast<std::uint32_t>(s.groups.size());
        s.groups.push_back(name);
        st = State::Solid;
        break;
      }
      case State::Solid:
        if (iequals(kw, "endsolid")) { st = State::Outside; break; }
        if (!iequals(kw, "facet")) return expect("'facet' or 'endsolid'");
        if (t.size() != 5 || !iequals(t[1], "normal")) return bad_input(file, cur.line(), "expected 'facet normal nx ny nz'");
        for (int k = 2; k < 5; ++k) {
          double v;
          if (!parse_double(t[k], v)) return bad_input(file, cur.line(), "cannot parse facet normal " + quote(t[k]));
        }
        facet_line = cur.line();
        st = State::Facet;
        break;
      case State::Facet:
        if (!(iequals(kw, "outer") && t.size() == 2 && iequals(t[1], "loop"))) return expect("'outer loop'");
        ids.clear();
        st = State::Loop;
        break;
      case State::Loop:
        if (iequals(kw, "vertex")) {
          if (t.size() != 4) return bad_input(file, cur.line(), "expected 'vertex x y z'");
          double c[3];
          for (int a = 0; a < 3; ++a) {
            if (!parse_double(t[1 + a], c[a])) return bad_input(file, cur.line(), "cannot parse vertex coordinate " + quote(t[1 + a]));
            if (auto why = coordinate_problem(c[a]); !why.empty()) return bad_input(file, cur.line(), "vertex coordinate " + quote(t[1 + a]) + " " + why);
          }
          ids.push_back(pool.id({c[0], c[1], c[2]}));
          break;
        }
        if (!iequals(kw, "endloop")) return expect("'vertex' or 'endloop'");
        if (ids.size() < 3) return bad_input(file, cur.line(), "facet needs at least 3 vertices, got " + std::to_string(ids.size()));
        add_face(s, ids, static_cast<std::uint32_t>(facet_line));
        s.face_group.back() = group;
        st = State::EndLoop;
        break;
      case State::EndLoop:
        if (!iequals(kw, "endfacet")) return expect("'endfacet'");
        st = State::Solid;
        break;
    }
  }
  if (st != State::Outside) return bad_input(file, cur.line(), "file ends inside a solid (missing 'endsolid')");
  if (s.face_count() == 0) return bad_input(file, 0, "empty scene: no facets");
  return s;
}

}  // namespace

Expected<InputScene> read_stl(const std::filesystem::path& path) {
  auto bytes = read_bytes(path);
  if (!bytes) return bytes.error();
  const std::string_view d = *bytes;
  if (d.size() >= 84) {
    std::uint32_t n;
    std::memcpy(&n, d.data() + 80, 4);
    if constexpr (std::endian::native == std::endian::big) n = __builtin_bswap32(n);
    if (d.size() == 84 + 50 * std::uint64_t(n)) {
      if (n == 0) return bad_input(path.string(), 0, "empty scene: binary STL with no facets");
      return read_binary(path, d, n);
    }
  }
  // ASCII STL starts with "solid"; so do some binary headers, which the size test caught above.
  const std::string_view text = skip_bom(d);
  std::size_t i = 0;
  while (i < text.size() && (is_blank(text[i]) || text[i] == '\n')) ++i;
  if (text.size() - i >= 5 && iequals(text.substr(i, 5), "solid")) return read_ascii(path, text);
  if (d.size() >= 84)
    return bad_input(path.string(), 0, "not an STL file: a binary STL with " + std::to_string([&] {
                                         std::uint32_t n; std::memcpy(&n, d.data() + 80, 4); return n; }()) +
                                           " facets must be " + "84 + 50 x facets bytes long, and it does not start with 'solid'");
  return bad_input(path.string(), 0, "not an STL file (too short for binary, no 'solid' keyword)");
}

}  // namespace cellrad::meshing
