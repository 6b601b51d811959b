#pragma once
// The .vtp files of the commands, each built as a PolyMesh and written by write_polydata
// (poly_data.h): solve's patches, viewfactors' rows and check's findings on the input faces.
#include <cellrad/core/expected.h>
#include <cellrad/meshing/scene.h>
#include <cellrad/meshing/triage.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/area_form_factor.h>
#include <cellrad/solver/progressive.h>
#include <cellrad/solver/view_factor_stats.h>

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace cellrad::exporting {

/// `solve`: one cell per patch, with cell arrays `radiosity` (3 components, W/m²), `emission`
/// (3), `reflectance` (3), `area` (m²), `source_face`, `subscene`, and the point array
/// `radiosity` (area-weighted mean of the cells around each point). Coordinates are the input's
/// (the recentring is undone). Refuses (and writes nothing) if any value is not finite.
[[nodiscard]] Status write_vtp(const std::filesystem::path& path, const partition::FrozenScene& scene,
                               const solver::Solution& solution);

/// `viewfactors --vtk`: the input faces (input coordinates) with their row's `row_sum`,
/// `reciprocity_error`, `error_estimate`, `row_area` (m²), and `face`, `row`; faces that
/// produced no patch are left out. Row of a face: row_of_patch of its patches in `scene`.
[[nodiscard]] Status write_view_factor_vtp(const std::filesystem::path& path, const meshing::InputScene& input,
                                           const partition::FrozenScene& scene,
                                           std::span<const std::uint32_t> row_of_patch,
                                           const solver::ViewFactorMatrix& m, const solver::ViewFactorRowStats& stats);

/// `check --vtk`: the input faces as read (before any repair) with cell arrays `finding` (kind
/// index of the face's first finding, -1 for none), `findings` (how many) and `source_face`; the
/// kinds' names in the field data `finding_kinds`.
[[nodiscard]] Status write_findings_vtp(const std::filesystem::path& path, const meshing::InputScene& input,
                                        const std::vector<meshing::Finding>& findings);

}  // namespace cellrad::exporting
