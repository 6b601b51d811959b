#pragma once
// The .vtp files of the commands, each built as a PolyMesh and written by write_polydata
// (poly_data.h): solve's patches, viewfactors' rows and check's findings on the input faces.
#include <cellrad/core/expected.h>
#include <cellrad/export/tolerances.h>
#include <cellrad/meshing/scene.h>
#include <cellrad/meshing/triage.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/area_form_factor.h>
#include <cellrad/solver/progressive.h>
#include <cellrad/solver/view_factor_stats.h>

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace cellrad::exporting {

/// How a solve was run, for the .vtp's field data (ParaView: Information panel).
struct SolveProvenance {
  std::string version;       // cellrad's version, e.g. "0.1.0"
  std::string command_line;  // the command as typed
  std::vector<std::pair<std::string, std::string>> settings;  // option name, value as used
};

struct SolveVtpOptions {
  /// Points are shared, and the point data averaged, only between cells whose normals differ by
  /// less than this many degrees and that have one material; 0 gives every cell its own points.
  double crease_angle_deg = tol::kCreaseAngleDeg;
  SolveProvenance provenance;
  /// When set, also writes this ParaView script for the file (paraview_script.h), with the
  /// camera auto_camera picks for the patches.
  std::filesystem::path paraview_script;
};

/// `solve`: one cell per patch. Cell arrays (W/m² unless said): `luminance` (Rec.709 weights of
/// the radiosity: the one-click scalar), `radiosity`, `irradiance` (incident), `absorbed`
/// ((1 − ρ) · irradiance: absorbed flux density), `unshot`, `emission` (3 components each),
/// `reflectance` (3), `color` (uint8 sRGB, tone-mapped: tone_map.h), `area` (m²), `material` and
/// `group` (names, string arrays) with `material_id` and `group_id` (indices into the field data
/// `material_names`, `group_names`), `source_face`, `subscene`. Point arrays `luminance`,
/// `radiosity`, `irradiance`, `color`: area-weighted means over the cells sharing the point
/// (options.crease_angle_deg). Field data: `units`, `cellrad_version`, `command_line`, `settings`,
/// `shots`, `converged`, `unshot_fraction`, `bands`, the energy ledger `energy_*_W`,
/// `color_tone_map`, `color_exposure`, `crease_angle_deg`. Coordinates are the input's (the
/// recentring is undone). Refuses (and writes nothing) if any value is not finite.
[[nodiscard]] Status write_vtp(const std::filesystem::path& path, const meshing::InputScene& input,
                               const partition::FrozenScene& scene, const solver::Solution& solution,
                               const SolveVtpOptions& options = {});

/// `viewfactors --vtk`: the input faces (input coordinates) with their row's `row_sum`,
/// `reciprocity_error`, `error_estimate`, `row_area` (m²), and `face`, `row`; faces that
/// produced no patch are left out. Row of a face: row_of_patch of its patches in `scene`. With
/// `net_flux_W_m2` (one per row: the grey-body solution), also `net_flux_W_m2`. Faces whose
/// patches are solver::kObstructionOnly (they block, no row) are written with every value 0 and
/// `row` -1, and then an Int32 array `obstruction` (1 for them, 0 for the others) is added.
[[nodiscard]] Status write_view_factor_vtp(const std::filesystem::path& path, const meshing::InputScene& input,
                                           const partition::FrozenScene& scene,
                                           std::span<const std::uint32_t> row_of_patch,
                                           const solver::ViewFactorMatrix& m, const solver::ViewFactorRowStats& stats,
                                           std::span<const double> net_flux_W_m2 = {});

/// `check --vtk`: the input faces as read (before any repair) with cell arrays `finding` (kind
/// index of the face's first finding, -1 for none), `findings` (how many) and `source_face`; the
/// kinds' names in the field data `finding_kinds`.
[[nodiscard]] Status write_findings_vtp(const std::filesystem::path& path, const meshing::InputScene& input,
                                        const std::vector<meshing::Finding>& findings);

}  // namespace cellrad::exporting
