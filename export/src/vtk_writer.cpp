#include <cellrad/export/poly_data.h>
#include <cellrad/export/vtk_writer.h>

#include <array>
#include <cmath>
#include <map>
#include <string>
#include <tuple>

namespace cellrad::exporting {
namespace {

DataArray rgb_array(const char* name, const std::array<std::vector<double>, 3>& v, std::size_t n) {
  std::vector<double> x(3 * n);
  for (std::size_t i = 0; i < n; ++i)
    for (int b = 0; b < 3; ++b) x[3 * i + static_cast<std::size_t>(b)] = v[b][i];
  return {name, 3, std::move(x)};
}

/// The input's vertices as the mesh's points (faces index them directly).
PolyMesh input_points(const meshing::InputScene& in) {
  PolyMesh mesh;
  mesh.points.reserve(3 * in.vertices.size());
  for (const auto& v : in.vertices) mesh.points.insert(mesh.points.end(), {v.x, v.y, v.z});
  return mesh;
}

std::span<const std::uint32_t> face_corners(const meshing::InputScene& in, std::size_t f) {
  return std::span<const std::uint32_t>(in.face_indices).subspan(in.face_offsets[f], in.face_size(f));
}

}  // namespace

Status write_vtp(const std::filesystem::path& path, const partition::FrozenScene& s, const solver::Solution& sol) {
  const std::size_t n = s.size();
  for (int b = 0; b < 3; ++b)
    if (sol.radiosity[b].size() != n)
      return Error{ErrorKind::SolverFailure, "solution does not match the scene", path.string(), 0};
  for (int b = 0; b < 3; ++b)
    for (double x : sol.radiosity[b])
      if (!std::isfinite(x))
        return Error{ErrorKind::SolverFailure, "refusing to write a non-finite radiosity", path.string(), 0};

  // Points are shared between patches of one smooth surface only: a corner is split where the
  // normal turns (a crease) or where emitters meet non-emitters, so the smoothed point radiosity
  // never bleeds across an edge of the geometry or from a light into its surroundings.
  std::map<std::tuple<std::uint32_t, std::int64_t, std::int64_t, std::int64_t, bool>, std::int64_t> point_id;
  std::vector<std::int64_t> corner_id(s.corner_point.size());
  std::vector<std::uint32_t> point_src;
  auto q = [](double x) { return static_cast<std::int64_t>(std::llround(x * 1e6)); };  // 1e-6 rad creases
  for (std::size_t i = 0; i < n; ++i) {
    const bool emits = s.emission[0][i] > 0 || s.emission[1][i] > 0 || s.emission[2][i] > 0;
    for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) {
      const auto key = std::make_tuple(s.corner_point[c], q(s.nx[i]), q(s.ny[i]), q(s.nz[i]), emits);
      auto it = point_id.find(key);
      if (it == point_id.end()) {
        it = point_id.emplace(key, static_cast<std::int64_t>(point_src.size())).first;
        point_src.push_back(s.corner_point[c]);
      }
      corner_id[c] = it->second;
    }
  }
  PolyMesh mesh;
  mesh.points.reserve(3 * point_src.size());
  for (const auto p : point_src)
    mesh.points.insert(mesh.points.end(), {s.px[p] + s.origin.x, s.py[p] + s.origin.y, s.pz[p] + s.origin.z});
  mesh.corners = corner_id;
  mesh.offsets.assign(s.corner_offset.begin(), s.corner_offset.begin() + static_cast<std::ptrdiff_t>(n + 1));

  std::vector<double> area(s.area.begin(), s.area.begin() + static_cast<std::ptrdiff_t>(n));
  std::vector<std::int32_t> face(n), cell(n);
  for (std::size_t i = 0; i < n; ++i) face[i] = static_cast<std::int32_t>(s.source_face[i]);
  for (std::size_t l = 0; l < s.cells.size(); ++l)
    for (auto i = s.cells[l].begin; i < s.cells[l].end; ++i) cell[i] = static_cast<std::int32_t>(l);
  mesh.cell_arrays = {rgb_array("radiosity", sol.radiosity, n), rgb_array("emission", s.emission, n),
                      rgb_array("reflectance", s.reflectance, n), {"area", 1, std::move(area)},
                      {"source_face", 1, std::move(face)}, {"subscene", 1, std::move(cell)}};

  // Point radiosity: area-weighted mean over the patches that use the point (smooth shading).
  std::array<std::vector<double>, 3> pr;
  std::vector<double> w(point_src.size(), 0.0);
  for (auto& v : pr) v.assign(point_src.size(), 0.0);
  for (std::size_t i = 0; i < n; ++i)
    for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) {
      const auto p = static_cast<std::size_t>(corner_id[c]);
      w[p] += s.area[i];
      for (int b = 0; b < 3; ++b) pr[b][p] += s.area[i] * sol.radiosity[b][i];
    }
  for (std::size_t p = 0; p < w.size(); ++p)
    for (int b = 0; b < 3; ++b) pr[b][p] = w[p] > 0 ? pr[b][p] / w[p] : 0.0;
  mesh.point_arrays = {rgb_array("radiosity", pr, w.size())};

  return write_polydata(path, mesh);
}

Status write_view_factor_vtp(const std::filesystem::path& path, const meshing::InputScene& in,
                             const partition::FrozenScene& scene, std::span<const std::uint32_t> row_of_patch,
                             const solver::ViewFactorMatrix& m, const solver::ViewFactorRowStats& st) {
  if (row_of_patch.size() != scene.size() || st.row_sum.size() != m.rows || m.area.size() != m.rows)
    return Error{ErrorKind::SolverFailure, "view-factor rows do not match the scene", path.string(), 0};
  std::vector<std::uint32_t> face_row(in.face_count(), ~0u);
  for (std::size_t k = 0; k < scene.size(); ++k) {
    if (scene.source_face[k] >= face_row.size() || row_of_patch[k] >= m.rows)
      return Error{ErrorKind::SolverFailure, "view-factor rows do not match the scene", path.string(), 0};
    face_row[scene.source_face[k]] = row_of_patch[k];
  }
  PolyMesh mesh = input_points(in);
  std::vector<double> rs, rec, err, area;
  std::vector<std::int32_t> face, row;
  for (std::size_t f = 0; f < in.face_count(); ++f) {
    const auto R = face_row[f];
    if (R == ~0u) continue;
    mesh.add_polygon(face_corners(in, f));
    rs.push_back(st.row_sum[R]);
    rec.push_back(st.reciprocity[R]);
    err.push_back(st.error[R]);
    area.push_back(m.area[R]);
    face.push_back(static_cast<std::int32_t>(f));
    row.push_back(static_cast<std::int32_t>(R));
  }
  mesh.cell_arrays = {{"row_sum", 1, std::move(rs)},     {"reciprocity_error", 1, std::move(rec)},
                      {"error_estimate", 1, std::move(err)}, {"row_area", 1, std::move(area)},
                      {"face", 1, std::move(face)},       {"row", 1, std::move(row)}};
  return write_polydata(path, mesh);
}

Status write_findings_vtp(const std::filesystem::path& path, const meshing::InputScene& in,
                          const std::vector<meshing::Finding>& findings) {
  const std::size_t F = in.face_count();
  std::vector<std::int32_t> first(F, -1), count(F, 0), face(F);
  for (const auto& f : findings) {
    if (f.face >= F) continue;
    if (first[f.face] < 0) first[f.face] = static_cast<std::int32_t>(f.kind);
    ++count[f.face];
  }
  PolyMesh mesh = input_points(in);
  for (std::size_t f = 0; f < F; ++f) {
    mesh.add_polygon(face_corners(in, f));
    face[f] = static_cast<std::int32_t>(f);
  }
  mesh.cell_arrays = {{"finding", 1, std::move(first)}, {"findings", 1, std::move(count)},
                      {"source_face", 1, std::move(face)}};
  StringArray kinds{"finding_kinds", {}};
  for (int k = 0; k < meshing::kFindingKinds; ++k)
    kinds.values.emplace_back(meshing::name(static_cast<meshing::FindingKind>(k)));
  mesh.field_strings = {std::move(kinds)};
  return write_polydata(path, mesh);
}

}  // namespace cellrad::exporting
