#include <cellrad/core/compensated_sum.h>
#include <cellrad/export/atomic_file.h>
#include <cellrad/export/face_table.h>
#include <cellrad/export/poly_data.h>

#include <charconv>
#include <string>

#include "input_mesh.h"

namespace cellrad::exporting {
namespace {

/// Sums of one row while the patches are visited.
struct Acc {
  std::uint32_t patches = 0;
  CompensatedSum area;
  std::array<CompensatedSum, 3> rad, irr, abs;
  void add(const partition::FrozenScene& s, const solver::Solution& sol, std::size_t i) {
    ++patches;
    const double a = s.area[i];
    area.add(a);
    for (int b = 0; b < 3; ++b) {
      rad[b].add(a * sol.radiosity[b][i]);
      irr[b].add(a * sol.irradiance[b][i]);
      abs[b].add(a * (1.0 - s.reflectance[b][i]) * sol.irradiance[b][i]);
    }
  }
  void into(FaceRow& r) const {
    r.patches = patches;
    r.area_m2 = area.value();
    for (int b = 0; b < 3; ++b) {
      r.radiosity[b] = r.area_m2 > 0 ? rad[b].value() / r.area_m2 : 0.0;
      r.irradiance[b] = r.area_m2 > 0 ? irr[b].value() / r.area_m2 : 0.0;
      r.absorbed_W[b] = abs[b].value();
    }
  }
};

void put(std::string& out, double x) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  out.append(buf, r.ptr);
}

/// A CSV field: quoted when it holds a comma, quote or line break (RFC 4180).
void put(std::string& out, const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) {
    out += s;
    return;
  }
  out += '"';
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  out += '"';
}

std::string csv(const FaceTable& t) {
  std::string out =
      "kind,index,name,group,material,patches,area_m2,radiosity_r,radiosity_g,radiosity_b,irradiance_r,"
      "irradiance_g,irradiance_b,absorbed_W_r,absorbed_W_g,absorbed_W_b,absorbed_W\n";
  auto row = [&](const char* kind, const FaceRow& r) {
    out += kind;
    out += ',' + std::to_string(r.index) + ',';
    put(out, r.name);
    out += ',';
    put(out, r.group);
    out += ',';
    put(out, r.material);
    out += ',' + std::to_string(r.patches) + ',';
    put(out, r.area_m2);
    for (const auto* v : {&r.radiosity, &r.irradiance, &r.absorbed_W})
      for (double x : *v) {
        out += ',';
        put(out, x);
      }
    out += ',';
    put(out, (r.absorbed_W[0] + r.absorbed_W[1] + r.absorbed_W[2]) / 3.0);
    out += '\n';
  };
  for (const auto& r : t.faces) row("face", r);
  for (const auto& r : t.groups) row("group", r);
  return out;
}

DataArray rows_rgb(const char* name, const std::vector<FaceRow>& rows, std::array<double, 3> FaceRow::*field) {
  std::vector<double> v;
  for (const auto& r : rows) v.insert(v.end(), (r.*field).begin(), (r.*field).end());
  return {name, 3, std::move(v)};
}

Status vtp(const std::filesystem::path& path, const meshing::InputScene& in, const FaceTable& t) {
  PolyMesh mesh = input_points(in);
  std::vector<double> area, garea;
  std::vector<std::int32_t> face, patches;
  StringArray name{"name", {}}, group{"group", {}}, material{"material", {}}, gname{"group_names", {}};
  for (const auto& r : t.faces) {
    mesh.add_polygon(face_corners(in, r.index));
    area.push_back(r.area_m2);
    face.push_back(static_cast<std::int32_t>(r.index));
    patches.push_back(static_cast<std::int32_t>(r.patches));
    name.values.push_back(r.name);
    group.values.push_back(r.group);
    material.values.push_back(r.material);
  }
  for (const auto& r : t.groups) {
    gname.values.push_back(r.name);
    garea.push_back(r.area_m2);
  }
  mesh.cell_arrays = {rows_rgb("radiosity", t.faces, &FaceRow::radiosity),
                      rows_rgb("irradiance", t.faces, &FaceRow::irradiance),
                      rows_rgb("absorbed_W", t.faces, &FaceRow::absorbed_W),
                      {"area", 1, std::move(area)},
                      {"patches", 1, std::move(patches)},
                      {"source_face", 1, std::move(face)}};
  mesh.cell_strings = {std::move(name), std::move(group), std::move(material)};
  mesh.field_strings = {std::move(gname)};
  mesh.field_arrays = {{"group_area_m2", 1, std::move(garea)},
                       rows_rgb("group_radiosity", t.groups, &FaceRow::radiosity),
                       rows_rgb("group_irradiance", t.groups, &FaceRow::irradiance),
                       rows_rgb("group_absorbed_W", t.groups, &FaceRow::absorbed_W)};
  return write_polydata(path, mesh);
}

}  // namespace

Expected<FaceTable> face_table(const meshing::InputScene& in, const partition::FrozenScene& s,
                               const solver::Solution& sol) {
  const std::size_t F = in.face_count();
  std::vector<Acc> faces(F), groups(in.groups.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto f = s.source_face[i];
    if (f >= F || in.face_group[f] >= groups.size() || in.face_material[f] >= in.materials.size())
      return Error{ErrorKind::SolverFailure, "patch " + std::to_string(i) + " names no input face", "", 0};
    faces[f].add(s, sol, i);
    groups[in.face_group[f]].add(s, sol, i);
  }
  FaceTable t;
  for (std::size_t f = 0; f < F; ++f) {
    if (faces[f].patches == 0) continue;
    FaceRow r{.index = static_cast<std::uint32_t>(f), .name = in.face_location(f),
              .group = in.groups[in.face_group[f]], .material = in.materials[in.face_material[f]].name};
    faces[f].into(r);
    t.faces.push_back(std::move(r));
  }
  for (std::size_t g = 0; g < groups.size(); ++g) {
    if (groups[g].patches == 0) continue;
    FaceRow r{.index = static_cast<std::uint32_t>(g), .name = in.groups[g]};
    groups[g].into(r);
    t.groups.push_back(std::move(r));
  }
  return t;
}

Expected<TableFormat> table_format(const std::filesystem::path& path, const std::string& option) {
  const auto ext = path.extension().string();
  if (ext == ".csv") return TableFormat::Csv;
  if (ext == ".vtp") return TableFormat::Vtp;
  return bad_input(path.string(), 0,
                   option + " must end in .csv or .vtp (the extension picks the format), got '" + ext + "'");
}

Status write_face_table(const std::filesystem::path& path, const meshing::InputScene& in, const FaceTable& t) {
  auto format = table_format(path, "the face table");
  if (!format) return format.error();
  if (*format == TableFormat::Csv) return write_text_atomically(path, csv(t));
  return vtp(path, in, t);
}

}  // namespace cellrad::exporting
