#include <cellrad/meshing/obj_reader.h>
#include <cellrad/meshing/tolerances.h>

#include "reader_util.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <string_view>
#include <unordered_map>

namespace cellrad::meshing {
namespace {

using namespace detail;


// Splits on blanks; a '#' starts a comment.
std::vector<std::string_view> tokens(std::string_view line) {
  if (auto hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
  return detail::split(line);
}

class Reader {
 public:
  Reader(const std::filesystem::path& path, const ObjReadOptions& options)
      : path_(path), options_(options) {
    scene_.source = path.string();
  }

  Expected<InputScene> run() {
    std::ifstream in(path_);
    if (!in) return bad_input(path_.string(), 0, "cannot open file for reading");
    std::string line;
    int no = 0;
    while (std::getline(in, line)) {
      ++no;
      if (no == 1) line = std::string(skip_bom(line));
      if (auto st = obj_line(line, no); !st) return st.error();
    }
    if (in.bad()) return bad_input(path_.string(), no, "read error");
    if (scene_.face_count() == 0)
      return bad_input(path_.string(), 0, "empty scene: the file has no faces ('f' lines)");
    if (options_.require_emitter) {
      bool any = false;
      for (auto m : scene_.face_material) any = any || scene_.materials[m].emits();
      if (!any)
        return bad_input(path_.string(), 0,
                         "no emitter: no face uses a material with Ke > 0, so nothing is lit");
    }
    return std::move(scene_);
  }

 private:
  Status obj_line(std::string_view raw, int no) {
    const auto t = tokens(raw);
    if (t.empty()) return {};
    const auto file = path_.string();
    const std::string_view kw = t[0];
    if (kw == "v") {
      const std::size_t n = t.size() - 1;
      if (n != 3 && n != 4 && n != 6 && n != 7)
        return bad_input(file, no, "vertex needs 3 coordinates (optionally w or r g b), got " +
                                       std::to_string(n) + " values");
      double c[3];
      for (int k = 0; k < 3; ++k) {
        if (!parse_double(t[1 + k], c[k]))
          return bad_input(file, no, "cannot parse vertex coordinate " + quote(t[1 + k]));
        if (auto why = coordinate_problem(c[k]); !why.empty())
          return bad_input(file, no, "vertex coordinate " + quote(t[1 + k]) + " " + why);
      }
      for (std::size_t k = 4; k <= n; ++k) {
        double d;
        if (!parse_double(t[k], d) || !std::isfinite(d))
          return bad_input(file, no, "cannot parse vertex value " + quote(t[k]));
      }
      scene_.vertices.push_back({c[0], c[1], c[2]});
      return {};
    }
    if (kw == "f") {
      if (t.size() < 4)
        return bad_input(file, no, "face needs at least 3 vertices, got " + std::to_string(t.size() - 1));
      const auto nv = static_cast<long>(scene_.vertices.size());
      for (std::size_t k = 1; k < t.size(); ++k) {
        const auto slash = t[k].find('/');
        const auto idx_text = t[k].substr(0, slash);
        long idx = 0;
        if (!parse_int(idx_text, idx))
          return bad_input(file, no, "cannot parse face index " + quote(t[k]));
        const long resolved = idx > 0 ? idx - 1 : nv + idx;  // negative: relative to the end
        if (idx == 0 || resolved < 0 || resolved >= nv)
          return bad_input(file, no, "face index " + std::to_string(idx) + " out of range (" +
                                         std::to_string(nv) + " vertices defined so far)");
        scene_.face_indices.push_back(static_cast<std::uint32_t>(resolved));
      }
      scene_.face_offsets.push_back(static_cast<std::uint32_t>(scene_.face_indices.size()));
      scene_.face_material.push_back(current_material_);
      scene_.face_line.push_back(static_cast<std::uint32_t>(no));
      scene_.face_group.push_back(current_group_);
      return {};
    }
    if (kw == "g" || kw == "o") {
      std::string name = t.size() > 1 ? std::string(t[1]) : "(default)";
      for (std::size_t k = 2; k < t.size(); ++k) {
        name += ' ';
        name += t[k];
      }
      auto it = group_index_.find(name);
      if (it == group_index_.end()) {
        it = group_index_.emplace(name, static_cast<std::uint32_t>(scene_.groups.size())).first;
        scene_.groups.push_back(name);
      }
      current_group_ = it->second;
      return {};
    }
    if (kw == "usemtl") {
      if (t.size() != 2) return bad_input(file, no, "usemtl needs exactly one material name");
      auto it = material_index_.find(std::string(t[1]));
      if (it == material_index_.end())
        return bad_input(file, no, "unknown material " + quote(t[1]) +
                                       "' (not defined by any mtllib read so far)");
      current_material_ = it->second;
      return {};
    }
    if (kw == "mtllib") {
      if (t.size() < 2) return bad_input(file, no, "mtllib needs a file name");
      for (std::size_t k = 1; k < t.size(); ++k) {
        const auto mtl = path_.parent_path() / std::string(t[k]);
        if (!options_.confine_to.empty())
          if (auto st = check_confined(mtl, options_.confine_to, file, no); !st) return st;
        if (auto st = read_mtl(mtl, file, no); !st) return st;
        scene_.read_files.push_back(mtl.string());
      }
      return {};
    }
    // Statements that carry nothing a diffuse radiosity solve uses.
    static constexpr std::string_view ignored[] = {"vt", "vn", "vp", "s", "l", "p", "cstype",
                                                   "deg", "bmat", "step", "curv", "curv2",
                                                   "surf", "parm", "trim", "hole", "end",
                                                   "lod", "shadow_obj", "trace_obj", "mg"};
    for (auto k : ignored)
      if (kw == k) return {};
    return bad_input(file, no, "unknown statement " + quote(kw));
  }

  Status read_mtl(const std::filesystem::path& mtl, const std::string& obj_file, int obj_line) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(mtl, ec))  // not a directory, a FIFO or /dev/zero
      return bad_input(obj_file, obj_line, "cannot open material library '" + mtl.string() + "' (no such file)");
    std::ifstream in(mtl);
    if (!in)
      return bad_input(obj_file, obj_line, "cannot open material library '" + mtl.string() + "'");
    const auto file = mtl.string();
    std::string raw;
    int no = 0;
    Material* cur = nullptr;
    std::map<std::string, int, std::less<>> ignored;  // statement -> count, for one warning
    while (std::getline(in, raw)) {
      ++no;
      if (no == 1) raw = std::string(skip_bom(raw));
      const auto t = tokens(raw);
      if (t.empty()) continue;
      if (t[0] == "newmtl") {
        if (t.size() != 2) return bad_input(file, no, "newmtl needs exactly one name");
        Material m;
        m.name = std::string(t[1]);
        m.line = no;
        auto it = material_index_.find(m.name);
        if (it != material_index_.end()) {  // a redefinition replaces the earlier one
          scene_.materials[it->second] = m;
          cur = &scene_.materials[it->second];
        } else {
          material_index_.emplace(m.name, static_cast<std::uint32_t>(scene_.materials.size()));
          scene_.materials.push_back(m);
          cur = &scene_.materials.back();
        }
        continue;
      }
      if (t[0] == "Kd" || t[0] == "Ke") {
        if (!cur) return bad_input(file, no, quote(t[0]) + " before any newmtl");
        if (t.size() != 2 && t.size() != 4)
          return bad_input(file, no, quote(t[0]) + " needs 1 or 3 numbers (r g b)");
        Rgb v{};
        for (std::size_t k = 0; k < 3; ++k) {
          const auto& tok = t[t.size() == 2 ? 1 : 1 + k];
          if (!parse_double(tok, v[k]) || !std::isfinite(v[k]))
            return bad_input(file, no, "cannot parse " + quote(t[0]) + " value " + quote(tok));
        }
        if (t[0] == "Kd") {
          bool clamped = false;
          double worst = 0;
          for (double& x : v) {
            if (!(x >= 0.0))
              return bad_input(file, no, "reflectance Kd must be in [0, 1) for every band, got " + short_number(x) +
                                             " in material " + quote(cur->name));
            if (x >= 1.0) {
              worst = std::max(worst, x);
              x = tol::kMaxReflectance;
              clamped = true;
            }
          }
          if (clamped)
            scene_.warnings.push_back(
                file + ":" + std::to_string(no) + ": Kd " + short_number(worst) + " in material " + quote(cur->name) +
                " reflects all light (ρ must be < 1); clamped to " + short_number(tol::kMaxReflectance) +
                (worst > 1.0 ? " (values over 1 look like 0-255 colours: divide them by 255)" : ""));
          cur->reflectance = v;
        } else {
          for (double x : v)
            if (!(x >= 0.0 && x <= limits::kMaxEmission))
              return bad_input(file, no, "emission Ke must be in [0, 1e30] W/m² (larger overflows the energy sums), got " + short_number(x) +
                                             " in material " + quote(cur->name));
          cur->emission = v;
        }
        continue;
      }
      // Everything else in an MTL (Ns, Ka, Ks, illum, maps...) does not affect a diffuse solve.
      ++ignored[std::string(t[0])];
    }
    if (in.bad()) return bad_input(file, no, "read error");
    if (!ignored.empty()) {
      int total = 0;
      std::string which;
      for (const auto& [kw, count] : ignored) {
        total += count;
        which += (which.empty() ? "" : ", ") + kw + " " + std::to_string(count);
      }
      scene_.warnings.push_back(file + ": ignored " + std::to_string(total) +
                                " MTL statement" + (total == 1 ? "" : "s") +
                                " a diffuse solve does not use (" + which + "); only Kd and Ke are read");
    }
    return {};
  }

  std::filesystem::path path_;
  ObjReadOptions options_;
  InputScene scene_;
  std::unordered_map<std::string, std::uint32_t> material_index_;
  std::unordered_map<std::string, std::uint32_t> group_index_;
  std::uint32_t current_material_ = 0;
  std::uint32_t current_group_ = 0;
};

}  // namespace

Expected<InputScene> read_obj(const std::filesystem::path& path, const ObjReadOptions& options) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    return bad_input(path.string(), 0, "no such file (or not a regular file)");
  return Reader(path, options).run();
}

}  // namespace cellrad::meshing
