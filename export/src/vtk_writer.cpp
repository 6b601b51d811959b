#include <cellrad/export/poly_data.h>
#include <cellrad/export/vtk_writer.h>

#include <string>

#include "input_mesh.h"

namespace cellrad::exporting {

Status write_view_factor_vtp(const std::filesystem::path& path, const meshing::InputScene& in,
                             const partition::FrozenScene& scene, std::span<const std::uint32_t> row_of_patch,
                             const solver::ViewFactorMatrix& m, const solver::ViewFactorRowStats& st,
                             std::span<const double> net_flux_W_m2) {
  if (row_of_patch.size() != scene.size() || st.row_sum.size() != m.rows || m.area.size() != m.rows ||
      (!net_flux_W_m2.empty() && net_flux_W_m2.size() != m.rows))
    return Error{ErrorKind::SolverFailure, "view-factor rows do not match the scene", path.string(), 0};
  constexpr std::uint32_t kNoPatch = ~0u - 1;  // not solver::kObstructionOnly (~0u)
  static_assert(solver::kObstructionOnly != kNoPatch);
  std::vector<std::uint32_t> face_row(in.face_count(), kNoPatch);
  bool any_obstruction = false;
  for (std::size_t k = 0; k < scene.size(); ++k) {
    const bool obstruction = row_of_patch[k] == solver::kObstructionOnly;
    if (scene.source_face[k] >= face_row.size() || (row_of_patch[k] >= m.rows && !obstruction))
      return Error{ErrorKind::SolverFailure, "view-factor rows do not match the scene", path.string(), 0};
    face_row[scene.source_face[k]] = row_of_patch[k];
    any_obstruction = any_obstruction || obstruction;
  }
  PolyMesh mesh = input_points(in);
  std::vector<double> rs, rec, err, area, flux;
  std::vector<std::int32_t> face, row, flag;
  for (std::size_t f = 0; f < in.face_count(); ++f) {
    const auto R = face_row[f];
    if (R == kNoPatch) continue;
    mesh.add_polygon(face_corners(in, f));
    const bool obstruction = R == solver::kObstructionOnly;  // no row: zeros, row -1, flagged
    rs.push_back(obstruction ? 0.0 : st.row_sum[R]);
    rec.push_back(obstruction ? 0.0 : st.reciprocity[R]);
    err.push_back(obstruction ? 0.0 : st.error[R]);
    area.push_back(obstruction ? 0.0 : m.area[R]);
    if (!net_flux_W_m2.empty()) flux.push_back(obstruction ? 0.0 : net_flux_W_m2[R]);
    face.push_back(static_cast<std::int32_t>(f));
    row.push_back(obstruction ? -1 : static_cast<std::int32_t>(R));
    flag.push_back(obstruction ? 1 : 0);
  }
  mesh.cell_arrays = {{"row_sum", 1, std::move(rs)},     {"reciprocity_error", 1, std::move(rec)},
                      {"error_estimate", 1, std::move(err)}, {"row_area", 1, std::move(area)},
                      {"face", 1, std::move(face)},       {"row", 1, std::move(row)}};
  if (!net_flux_W_m2.empty()) mesh.cell_arrays.push_back({"net_flux_W_m2", 1, std::move(flux)});
  if (any_obstruction) mesh.cell_arrays.push_back({"obstruction", 1, std::move(flag)});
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
