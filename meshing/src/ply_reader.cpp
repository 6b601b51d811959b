// PLY 1.0 (ascii, binary_little_endian, binary_big_endian).
#include "reader_util.h"

#include <cellrad/meshing/mesh_readers.h>

#include <bit>
#include <cstring>
#include <optional>

namespace cellrad::meshing {

using namespace detail;

namespace {

enum class Type { I8, U8, I16, U16, I32, U32, F32, F64 };

std::optional<Type> type_of(std::string_view s) {
  if (s == "char" || s == "int8") return Type::I8;
  if (s == "uchar" || s == "uint8") return Type::U8;
  if (s == "short" || s == "int16") return Type::I16;
  if (s == "ushort" || s == "uint16") return Type::U16;
  if (s == "int" || s == "int32") return Type::I32;
  if (s == "uint" || s == "uint32") return Type::U32;
  if (s == "float" || s == "float32") return Type::F32;
  if (s == "double" || s == "float64") return Type::F64;
  return std::nullopt;
}

std::size_t size_of(Type t) {
  switch (t) {
    case Type::I8: case Type::U8: return 1;
    case Type::I16: case Type::U16: return 2;
    case Type::I32: case Type::U32: case Type::F32: return 4;
    case Type::F64: return 8;
  }
  return 0;
}

bool is_integer(Type t) { return t != Type::F32 && t != Type::F64; }

struct Property {
  std::string name;
  Type type = Type::F32;
  bool list = false;
  Type count_type = Type::U8;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> props;
  int line = 0;
};

/// Binary values, in the file's byte order.
class BinaryCursor {
 public:
  BinaryCursor(std::string_view data, bool big_endian) : d_(data), big_(big_endian) {}
  [[nodiscard]] std::size_t left() const { return d_.size() - pos_; }
  bool read(Type t, double& out) {
    const std::size_t n = size_of(t);
    if (left() < n) return false;
    unsigned char b[8];
    std::memcpy(b, d_.data() + pos_, n);
    pos_ += n;
    if (big_ != (std::endian::native == std::endian::big))
      for (std::size_t i = 0; i < n / 2; ++i) std::swap(b[i], b[n - 1 - i]);
    switch (t) {
      case Type::I8: { std::int8_t v; std::memcpy(&v, b, 1); out = v; break; }
      case Type::U8: { std::uint8_t v; std::memcpy(&v, b, 1); out = v; break; }
      case Type::I16: { std::int16_t v; std::memcpy(&v, b, 2); out = v; break; }
      case Type::U16: { std::uint16_t v; std::memcpy(&v, b, 2); out = v; break; }
      case Type::I32: { std::int32_t v; std::memcpy(&v, b, 4); out = v; break; }
      case Type::U32: { std::uint32_t v; std::memcpy(&v, b, 4); out = v; break; }
      case Type::F32: { float v; std::memcpy(&v, b, 4); out = v; break; }
      case Type::F64: { double v; std::memcpy(&v, b, 8); out = v; break; }
    }
    return true;
  }

 private:
  std::string_view d_;
  bool big_;
  std::size_t pos_ = 0;
};

/// Integer-valued property values (counts, indices) must be integers in range.
bool as_index(double v, std::uint64_t& out) {
  if (!(v >= 0) || v != std::floor(v) || v > double(kMaxElements)) return false;
  out = static_cast<std::uint64_t>(v);
  return true;
}

}  // namespace

Expected<InputScene> read_ply(const std::filesystem::path& path) {
  const std::string file = path.string();
  auto bytes = read_bytes(path);
  if (!bytes) return bytes.error();
  const std::string_view text = skip_bom(*bytes);

  // Header: lines up to "end_header".
  LineCursor cur(text, 0);
  std::vector<std::string_view> t;
  if (!cur.next(t) || t.size() != 1 || t[0] != "ply") return bad_input(file, 1, "not a PLY file: the first line must be 'ply'");
  enum class Format { None, Ascii, Le, Be } format = Format::None;
  std::vector<Element> elements;
  bool ended = false;
  while (cur.next(t)) {
    const auto kw = t[0];
    const int no = cur.line();
    if (kw == "comment" || kw == "obj_info") continue;
    if (kw == "format") {
      if (t.size() != 3 || t[2] != "1.0") return bad_input(file, no, "expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'");
      if (t[1] == "ascii") format = Format::Ascii;
      else if (t[1] == "binary_little_endian") format = Format::Le;
      else if (t[1] == "binary_big_endian") format = Format::Be;
      else return bad_input(file, no, "unknown PLY format " + quote(t[1]));
      continue;
    }
    if (kw == "element") {
      Element e;
      if (t.size() != 3 || !parse_int(t[2], e.count)) return bad_input(file, no, "expected 'element <name> <count>'");
      if (e.count > kMaxElements) return bad_input(file, no, "element count too large");
      e.name = std::string(t[1]);
      e.line = no;
      elements.push_back(std::move(e));
      continue;
    }
    if (kw == "property") {
      if (elements.empty()) return bad_input(file, no, "property before any element");
      Property p;
      if (t.size() == 5 && t[1] == "list") {
        auto ct = type_of(t[2]), it = type_of(t[3]);
        if (!ct || !it || !is_integer(*ct)) return bad_input(file, no, "bad list property types " + quote(t[2]) + " " + quote(t[3]));
        p.list = true;
        p.count_type = *ct;
        p.type = *it;
        p.name = std::string(t[4]);
      } else if (t.size() == 3) {
        auto ty = type_of(t[1]);
        if (!ty) return bad_input(file, no, "unknown property type " + quote(t[1]));
        p.type = *ty;
        p.name = std::string(t[2]);
      } else {
        return bad_input(file, no, "expected 'property <type> <name>' or 'property list <count type> <type> <name>'");
      }
      elements.back().props.push_back(std::move(p));
      continue;
    }
    if (kw == "end_header") { ended = true; break; }
    return bad_input(file, no, "unknown PLY header line " + quote(kw));
  }
  if (!ended) return bad_input(file, cur.line(), "missing 'end_header'");
  if (format == Format::None) return bad_input(file, cur.line(), "missing 'format' line");
  const int header_end = cur.line();

  // Where x, y, z and the index list are.
  const Element* ev = nullptr;
  const Element* ef = nullptr;
  int xyz[3] = {-1, -1, -1}, list = -1;
  for (const auto& e : elements) {
    if (e.name == "vertex") {
      if (ev) return bad_input(file, e.line, "two 'vertex' elements");
      ev = &e;
      for (std::size_t p = 0; p < e.props.size(); ++p)
        for (int a = 0; a < 3; ++a)
          if (e.props[p].name == std::string(1, char('x' + a))) {
            if (e.props[p].list) return bad_input(file, e.line, "vertex coordinate must not be a list");
            xyz[a] = static_cast<int>(p);
          }
      for (int a = 0; a < 3; ++a)
        if (xyz[a] < 0) return bad_input(file, e.line, std::string("vertex element has no property ") + char('x' + a));
    } else if (e.name == "face") {
      if (ef) return bad_input(file, e.line, "two 'face' elements");
      ef = &e;
      for (std::size_t p = 0; p < e.props.size(); ++p)
        if ((e.props[p].name == "vertex_indices" || e.props[p].name == "vertex_index") && e.props[p].list) list = static_cast<int>(p);
      if (list < 0) return bad_input(file, e.line, "face element has no list property 'vertex_indices'");
      if (!is_integer(e.props[list].type)) return bad_input(file, e.line, "face indices must have an integer type");
    }
  }
  if (!ev) return bad_input(file, header_end, "no 'vertex' element");
  if (!ef || ef->count == 0) return bad_input(file, header_end, "empty scene: no faces");

  const bool binary = format != Format::Ascii;
  InputScene s = bare_scene(path, binary);
  std::vector<std::uint32_t> ids;
  std::vector<double> values;

  // One element instance, as its property values (lists flattened after their count).
  // `where` names it in messages: "line N" for ASCII, "vertex #k" for binary.
  auto consume = [&](const Element& e, std::uint64_t k, auto&& read_value, auto&& fail) -> Status {
    values.clear();
    for (const auto& p : e.props) {
      double v = 0;
      if (!p.list) {
        if (!read_value(p.type, v)) return fail(e, k, "missing or unparsable value for property " + quote(p.name));
        values.push_back(v);
        continue;
      }
      std::uint64_t n = 0;
      if (!read_value(p.count_type, v) || !as_index(v, n)) return fail(e, k, "bad list count for property " + quote(p.name));
      values.push_back(double(n));
      for (std::uint64_t i = 0; i < n; ++i) {
        if (!read_value(p.type, v)) return fail(e, k, "list " + quote(p.name) + " ends after " + std::to_string(i) + " of " + std::to_string(n) + " values");
        values.push_back(v);
      }
    }
    return {};
  };
  // Index of property p's first value in `values` (lists come with their count first).
  auto value_index = [&](const Element& e, int p) {
    std::size_t at = 0;
    for (int q = 0; q < p; ++q) at += e.props[q].list ? 1 + static_cast<std::size_t>(values[at]) : 1;
    return at;
  };
  auto store = [&](const Element& e, std::uint64_t k, auto&& fail, std::uint32_t where) -> Status {
    if (&e == ev) {
      double c[3];
      for (int a = 0; a < 3; ++a) {
        c[a] = values[value_index(e, xyz[a])];
        if (auto why = coordinate_problem(c[a]); !why.empty()) return fail(e, k, std::string("vertex coordinate ") + char('x' + a) + " " + why);
      }
      s.vertices.push_back({c[0], c[1], c[2]});
    } else if (&e == ef) {
      const std::size_t at = value_index(e, list);
      const auto n = static_cast<std::size_t>(values[at]);
      if (n < 3) return fail(e, k, "face needs at least 3 vertices, got " + std::to_string(n));
      ids.clear();
      for (std::size_t i = 0; i < n; ++i) {
        const double v = values[at + 1 + i];
        std::uint64_t idx = 0;
        if (!as_index(v, idx) || idx >= ev->count)
          return fail(e, k, "face index " + std::to_string(static_cast<long long>(v)) + " out of range (" +
                                std::to_string(ev->count) + " vertices, 0-based)");
        ids.push_back(static_cast<std::uint32_t>(idx));
      }
      add_face(s, ids, where);
    }
    return {};
  };

  if (!binary) {
    // One element instance per line.
    std::uint64_t total = 0;
    for (const auto& e : elements) total += e.count;
    if (total > cur.lines_left())
      return bad_input(file, header_end, "header declares " + std::to_string(total) + " elements but the file has only " +
                                             std::to_string(cur.lines_left()) + " more lines");
    for (const auto& e : elements) {
      for (std::uint64_t k = 0; k < e.count; ++k) {
        if (!cur.next(t))
          return bad_input(file, cur.line(), "file ends after " + std::to_string(k) + " of " + std::to_string(e.count) + " " + quote(e.name) + " elements");
        std::size_t next = 0;
        auto read_value = [&](Type ty, double& v) {
          if (next >= t.size()) return false;
          const auto tok = t[next++];
          if (is_integer(ty)) {
            std::int64_t i = 0;
            if (!parse_int(tok, i)) return false;
            v = double(i);
            return true;
          }
          return parse_double(tok, v);
        };
        auto fail = [&](const Element&, std::uint64_t, const std::string& m) -> Status { return bad_input(file, cur.line(), m); };
        if (auto st = consume(e, k, read_value, fail); !st) return st.error();
        if (next != t.size()) return bad_input(file, cur.line(), "unexpected extra values in " + quote(e.name) + " element");
        if (auto st = store(e, k, fail, static_cast<std::uint32_t>(cur.line())); !st) return st.error();
      }
    }
    if (cur.next(t)) return bad_input(file, cur.line(), "unexpected content after the last element");
  } else {
    BinaryCursor bin(text.substr(cur.offset() > text.size() ? text.size() : cur.offset()), format == Format::Be);
    for (const auto& e : elements) {
      // Every instance takes at least its fixed part: refuse counts the rest of the file cannot hold.
      std::size_t min_size = 0;
      for (const auto& p : e.props) min_size += p.list ? size_of(p.count_type) : size_of(p.type);
      if (min_size > 0 && e.count > bin.left() / min_size)
        return bad_input(file, e.line, "element " + quote(e.name) + " declares " + std::to_string(e.count) +
                                           " instances but only " + std::to_string(bin.left()) + " bytes are left");
      if (min_size == 0) continue;
      for (std::uint64_t k = 0; k < e.count; ++k) {
        auto read_value = [&](Type ty, double& v) { return bin.read(ty, v); };
        auto fail = [&](const Element& el, std::uint64_t kk, const std::string& m) -> Status {
          return bad_input(file, 0, el.name + " #" + std::to_string(kk) + ": " + m);
        };
        if (auto st = consume(e, k, read_value, fail); !st) return st.error();
        if (auto st = store(e, k, fail, static_cast<std::uint32_t>(s.face_count())); !st) return st.error();
      }
    }
    if (bin.left() != 0) return bad_input(file, 0, std::to_string(bin.left()) + " unexpected bytes after the last element");
  }
  return s;
}

}  // namespace cellrad::meshing
