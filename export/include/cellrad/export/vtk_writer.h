#pragma once
// VTK XML PolyData (.vtp) for ParaView: one cell per patch.
#include <cellrad/meshing/expected.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/progressive.h>

#include <filesystem>

class vtkPolyData;

namespace cellrad::exporting {

/// Writes `data` as binary, zlib-compressed VTK XML PolyData through a temporary file renamed
/// into place (write_atomically): the one .vtp writer every command uses.
[[nodiscard]] Status write_polydata(const std::filesystem::path& path, vtkPolyData* data);

/// Writes binary, zlib-compressed VTK XML PolyData with cell arrays `radiosity` (3 components,
/// W/m²), `emission` (3), `reflectance` (3), `area` (m²), `source_face`, `subscene`, and the point
/// array `radiosity` (area-weighted mean of the cells around each point). Coordinates are the
/// input's (the recentring is undone). Refuses (and writes nothing) if any value is not finite.
[[nodiscard]] Status write_vtp(const std::filesystem::path& path, const partition::FrozenScene& scene,
                               const solver::Solution& solution);

}  // namespace cellrad::exporting
