#include "reader_util.h"

#include <cellrad/meshing/mesh_readers.h>
#include <cellrad/meshing/obj_reader.h>
#include <cellrad/meshing/scene_reader.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <optional>

namespace cellrad::meshing {

using namespace detail;
using json = nlohmann::json;

namespace {

std::string lower_extension(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

Status check_emitter(const InputScene& s, const std::string& what) {
  for (auto m : s.face_material)
    if (s.materials[m].emits()) return {};
  return bad_input(s.source, 0, "no emitter: " + what);
}

/// 1-based line of each object in the top-level "meshes" array, found by a scan that follows
/// strings and nesting (nlohmann::json keeps no positions).
std::vector<int> mesh_entry_lines(std::string_view text) {
  std::vector<int> lines;
  int line = 1, depth = 0;
  bool in_string = false, escape = false;
  std::string last_key, current;
  bool in_meshes = false;  // inside the array that is the value of top-level "meshes"
  for (char c : text) {
    if (c == '\n') ++line;
    if (in_string) {
      if (escape) { escape = false; current += c; continue; }
      if (c == '\\') { escape = true; continue; }
      if (c == '"') { in_string = false; last_key = current; continue; }
      current += c;
      continue;
    }
    switch (c) {
      case '"': in_string = true; current.clear(); break;
      case '{':
        if (in_meshes && depth == 2) lines.push_back(line);
        ++depth;
        break;
      case '[':
        if (depth == 1 && last_key == "meshes") in_meshes = true;
        ++depth;
        break;
      case '}': --depth; break;
      case ']':
        --depth;
        if (depth == 1) in_meshes = false;
        break;
      default: break;
    }
  }
  return lines;
}

struct EntryError {
  std::string file;
  int line;
  std::string where;
  Error operator()(const std::string& m) const { return bad_input(file, line, where + ": " + m); }
};

/// A number (grey) or [r, g, b], each finite and in the given range.
Expected<Rgb> rgb(const json& v, const EntryError& err, const char* key, bool reflectance) {
  Rgb out{};
  if (v.is_number()) {
    out = {v.get<double>(), v.get<double>(), v.get<double>()};
  } else if (v.is_array() && v.size() == 3 && std::all_of(v.begin(), v.end(), [](const json& x) { return x.is_number(); })) {
    for (int b = 0; b < 3; ++b) out[b] = v[b].get<double>();
  } else {
    return err(std::string(key) + " must be a number or [r, g, b]");
  }
  for (double x : out) {
    if (!std::isfinite(x)) return err(std::string(key) + " is not finite");
    if (reflectance && !(x >= 0.0 && x < 1.0))
      return err("reflectance must be in [0, 1) for every band, got " + short_number(x));
    if (!reflectance && !(x >= 0.0 && x <= limits::kMaxEmission))
      return err("emission must be in [0, 1e30] W/m² (larger overflows the energy sums), got " + short_number(x));
  }
  return out;
}

using Affine = std::array<std::array<double, 4>, 3>;  // rows 0..2 of the 4x4 matrix

Expected<Affine> transform_of(const json& e, const EntryError& err) {
  Affine m{{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}}};
  const bool has_m = e.contains("transform"), has_ts = e.contains("translate") || e.contains("scale");
  if (has_m && has_ts) return err("give either 'transform' or 'translate'/'scale', not both");
  auto finite = [](const json& x) { return x.is_number() && std::isfinite(x.get<double>()); };
  if (has_m) {
    const json& t = e["transform"];
    std::vector<double> v;
    if (t.is_array() && t.size() == 4 && std::all_of(t.begin(), t.end(), [](const json& r) { return r.is_array() && r.size() == 4; })) {
      for (const auto& r : t)
        for (const auto& x : r) {
          if (!finite(x)) return err("transform entries must be finite numbers");
          v.push_back(x.get<double>());
        }
    } else if (t.is_array() && t.size() == 16) {
      for (const auto& x : t) {
        if (!finite(x)) return err("transform entries must be finite numbers");
        v.push_back(x.get<double>());
      }
    } else {
      return err("transform must be a 4x4 matrix (4 rows of 4 numbers, or 16 numbers, row-major)");
    }
    if (v[12] != 0 || v[13] != 0 || v[14] != 0 || v[15] != 1) return err("transform must be affine: last row 0 0 0 1");
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) m[r][c] = v[4 * r + c];
  }
  if (e.contains("scale")) {
    const json& s = e["scale"];
    Rgb k{};
    if (finite(s)) k = {s.get<double>(), s.get<double>(), s.get<double>()};
    else if (s.is_array() && s.size() == 3 && std::all_of(s.begin(), s.end(), finite))
      for (int a = 0; a < 3; ++a) k[a] = s[a].get<double>();
    else return err("scale must be a finite number or [sx, sy, sz]");
    for (int a = 0; a < 3; ++a) m[a][a] = k[a];
  }
  if (e.contains("translate")) {
    const json& t = e["translate"];
    if (!(t.is_array() && t.size() == 3 && std::all_of(t.begin(), t.end(), finite))) return err("translate must be [x, y, z]");
    for (int a = 0; a < 3; ++a) m[a][3] = t[a].get<double>();
  }
  const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                     m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                     m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  if (!(det != 0) || !std::isfinite(det)) return err("transform is singular (determinant 0): it would flatten the mesh");
  return m;
}

bool is_identity(const Affine& m) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c)
      if (m[r][c] != (r == c ? 1.0 : 0.0)) return false;
  return true;
}

}  // namespace

Expected<InputScene> read_scene_file(const std::filesystem::path& path, const ReadOptions& options) {
  const std::string file = path.string();
  std::error_code size_ec;
  if (const auto size = std::filesystem::file_size(path, size_ec); !size_ec && size > limits::kMaxSceneFileBytes)
    return bad_input(file, 0, "a JSON scene file of " + std::to_string(size >> 20) +
                                  " MiB is over the 64 MiB limit: it lists meshes and materials; put the geometry in mesh files (.obj, .ply, .stl, .off)");
  auto bytes = read_bytes(path);
  if (!bytes) return bytes.error();
  json doc;
  try {
    doc = json::parse(*bytes);
  } catch (const json::exception& e) {
    int line = 1;
    const std::size_t upto = std::min<std::size_t>(dynamic_cast<const json::parse_error*>(&e) ? dynamic_cast<const json::parse_error&>(e).byte : 0, bytes->size());
    for (std::size_t k = 0; k + 1 < upto; ++k) line += (*bytes)[k] == '\n';
    std::string what = e.what();
    if (auto p = what.find("parse error"); p != std::string::npos) what = what.substr(p);
    return bad_input(file, line, "invalid JSON: " + what);
  }
  if (!doc.is_object()) return bad_input(file, 1, "a scene file is a JSON object with a 'meshes' list");
  for (const auto& [k, v] : doc.items())
    if (k != "meshes" && k != "comment") return bad_input(file, 1, "unknown key " + quote(k) + " (expected 'meshes', 'comment')");
  if (!doc.contains("meshes") || !doc["meshes"].is_array())
    return bad_input(file, 1, "a scene file needs a 'meshes' list");
  const json& meshes = doc["meshes"];
  if (meshes.empty()) return bad_input(file, 1, "empty scene: 'meshes' is empty");
  const auto lines = mesh_entry_lines(*bytes);

  InputScene out;
  out.source = file;
  out.groups.clear();
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    const EntryError err{file, i < lines.size() ? lines[i] : 0, "meshes[" + std::to_string(i) + "]"};
    const json& e = meshes[i];
    if (!e.is_object()) return err("must be an object with at least 'file'");
    static constexpr std::string_view known[] = {"file", "name", "reflectance", "emission", "transform", "translate", "scale", "obstruction", "comment"};
    for (const auto& [k, v] : e.items())
      if (std::find(std::begin(known), std::end(known), k) == std::end(known)) return err("unknown key " + quote(k));
    if (!e.contains("file") || !e["file"].is_string() || e["file"].get<std::string>().empty()) return err("'file' must be a file name");
    const std::filesystem::path mesh_path = path.parent_path() / e["file"].get<std::string>();
    const std::string ext = lower_extension(mesh_path);
    const std::filesystem::path root = options.confine ? std::filesystem::absolute(path).parent_path() : std::filesystem::path();
    if (options.confine)
      if (auto st = check_confined(mesh_path, root, file, err.line); !st) return st.error();
    Expected<InputScene> part = bad_input("", 0, "");
    if (ext == ".obj") part = read_obj(mesh_path, {.require_emitter = false, .confine_to = root});
    else if (ext == ".off") part = read_off(mesh_path);
    else if (ext == ".ply") part = read_ply(mesh_path);
    else if (ext == ".stl") part = read_stl(mesh_path);
    else return err("unsupported mesh format " + quote(ext) + " (expected .obj, .off, .ply or .stl)");
    if (!part) return part.error();
    InputScene& m = *part;
    std::optional<Rgb> rho, emission;
    if (e.contains("reflectance")) {
      auto r = rgb(e["reflectance"], err, "reflectance", true);
      if (!r) return r.error();
      rho = *r;
    }
    if (e.contains("emission")) {
      auto r = rgb(e["emission"], err, "emission", false);
      if (!r) return r.error();
      emission = *r;
    }
    if (e.contains("obstruction") && !e["obstruction"].is_boolean()) return err("'obstruction' must be true or false");
    const bool obstruction = e.value("obstruction", false);
    auto tf = transform_of(e, err);
    if (!tf) return tf.error();
    const std::string name = e.contains("name") ? (e["name"].is_string() ? e["name"].get<std::string>() : std::string())
                                                 : mesh_path.stem().string();
    if (name.empty()) return err("'name' must be a non-empty string");

    // Materials: the entry's ρ/E replace the file's (an OBJ's MTL); otherwise keep them.
    const auto mat0 = static_cast<std::uint32_t>(out.materials.size());
    const bool override_all = rho || emission || ext != ".obj";
    if (override_all) {
      Material mat;
      mat.name = name;
      if (rho) mat.reflectance = *rho;
      if (emission) mat.emission = *emission;
      mat.obstruction = obstruction;
      out.materials.push_back(mat);
    } else {
      for (auto mat : m.materials) {
        mat.name = name + "/" + mat.name;
        mat.obstruction = obstruction;
        out.materials.push_back(mat);
      }
    }
    const auto group0 = static_cast<std::uint32_t>(out.groups.size());
    if (ext == ".obj") {
      for (const auto& g : m.groups) out.groups.push_back(name + "/" + g);
    } else {
      out.groups.push_back(name);
    }
    const auto file_index = static_cast<std::uint32_t>(out.files.size());
    const bool binary = !m.files.empty() && m.files[0].binary;
    out.files.push_back({mesh_path.string(), binary});
    out.read_files.push_back(mesh_path.string());
    out.read_files.insert(out.read_files.end(), m.read_files.begin(), m.read_files.end());
    out.warnings.insert(out.warnings.end(), m.warnings.begin(), m.warnings.end());

    // Vertices, transformed; identity keeps them bit for bit.
    const auto v0 = static_cast<std::uint32_t>(out.vertices.size());
    const Affine& M = *tf;
    const bool identity = is_identity(M);
    for (const Vec3& p : m.vertices) {
      if (identity) { out.vertices.push_back(p); continue; }
      Vec3 q{M[0][0] * p.x + M[0][1] * p.y + M[0][2] * p.z + M[0][3],
             M[1][0] * p.x + M[1][1] * p.y + M[1][2] * p.z + M[1][3],
             M[2][0] * p.x + M[2][1] * p.y + M[2][2] * p.z + M[2][3]};
      if (!is_finite(q) || std::max({std::abs(q.x), std::abs(q.y), std::abs(q.z)}) > limits::kMaxCoordinateAbs)
        return err("the transform takes a vertex of " + mesh_path.string() + " to a coordinate that " + coordinate_problem(!is_finite(q) ? q.x + q.y + q.z : std::max({std::abs(q.x), std::abs(q.y), std::abs(q.z)})));
      out.vertices.push_back(q);
    }
    const double det = M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) - M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
                       M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0]);
    const bool mirror = det < 0;
    if (out.vertices.size() > kMaxElements) return err("too many vertices in the combined scene");
    for (std::size_t f = 0; f < m.face_count(); ++f) {
      const auto b = m.face_offsets[f], n = m.face_offsets[f + 1] - b;
      for (std::uint32_t k = 0; k < n; ++k) out.face_indices.push_back(v0 + m.face_indices[b + (mirror ? (n - k) % n : k)]);
      out.face_offsets.push_back(static_cast<std::uint32_t>(out.face_indices.size()));
      out.face_material.push_back(override_all ? mat0 : mat0 + m.face_material[f]);
      out.face_line.push_back(m.face_line[f]);
      out.face_group.push_back(group0 + (ext == ".obj" ? m.face_group[f] : 0));
      out.face_file.push_back(file_index);
    }
  }
  if (out.groups.empty()) out.groups.push_back("(default)");
  if (options.require_emitter)
    if (auto st = check_emitter(out, "no mesh has an 'emission' > 0 (or an OBJ material with Ke > 0), so nothing is lit"); !st)
      return st.error();
  return out;
}

namespace {

/// ReadOptions' scale, applied once to every vertex; a coordinate it takes to inf is an error.
Status apply_scale(InputScene& s, const ReadOptions& o) {
  if (o.scale == 1 && o.scale_divisor == 1) return {};
  if (!(o.scale > 0) || !std::isfinite(o.scale) || !(o.scale_divisor > 0) || !std::isfinite(o.scale_divisor))
    return bad_input(s.source, 0, "the scale must be a finite number > 0");
  for (Vec3& p : s.vertices) {
    p = Vec3{p.x * o.scale / o.scale_divisor, p.y * o.scale / o.scale_divisor, p.z * o.scale / o.scale_divisor};
    if (!is_finite(p) || std::max({std::abs(p.x), std::abs(p.y), std::abs(p.z)}) > limits::kMaxCoordinateAbs)
      return bad_input(s.source, 0, "the scale takes a vertex to a coordinate that " +
                                        coordinate_problem(is_finite(p) ? std::max({std::abs(p.x), std::abs(p.y), std::abs(p.z)}) : p.x + p.y + p.z));
  }
  return {};
}

Expected<InputScene> read_unscaled(const std::filesystem::path& path, const ReadOptions& options);

}  // namespace

Expected<InputScene> read_scene(const std::filesystem::path& path, const ReadOptions& options) {
  auto s = read_unscaled(path, options);
  if (s)
    if (auto st = apply_scale(*s, options); !st) return st.error();
  return s;
}

namespace {

Expected<InputScene> read_unscaled(const std::filesystem::path& path, const ReadOptions& options) {
  const std::string ext = lower_extension(path);
  Expected<InputScene> s = bad_input("", 0, "");
  if (ext == ".obj")
    s = read_obj(path, {.require_emitter = options.require_emitter,
                        .confine_to = options.confine ? std::filesystem::absolute(path).parent_path() : std::filesystem::path()});
  else if (ext == ".json") s = read_scene_file(path, options);
  if (ext == ".obj" || ext == ".json") {
    if (s) s->read_files.insert(s->read_files.begin(), path.string());
    return s;
  }
  if (ext == ".off") s = read_off(path);
  else if (ext == ".ply") s = read_ply(path);
  else if (ext == ".stl") s = read_stl(path);
  else
    return bad_input(path.string(), 0, "unknown scene format " + quote(ext) + " (expected .obj, .off, .ply, .stl or a .json scene file)");
  if (!s) return s;
  s->read_files.push_back(path.string());
  if (options.require_emitter)
    if (auto st = check_emitter(*s, ext.substr(1) + " files carry no materials; give the mesh an 'emission' in a .json scene file"); !st)
      return st.error();
  return s;
}

}  // namespace

}  // namespace cellrad::meshing
