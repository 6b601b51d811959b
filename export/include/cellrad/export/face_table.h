#pragma once
// `solve --faces-output`: the solution per input face and per group, what an engineer reports:
// area-weighted mean radiosity and irradiance (W/m²), absorbed power (W), area (m²), names.
// The format follows the extension: .csv (one row per face, then one per group) or .vtp (the
// input faces as polygons, the groups' table in the field data). Any other is refused.
#include <cellrad/core/expected.h>
#include <cellrad/meshing/scene.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/progressive.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace cellrad::exporting {

/// One input face or one group.
struct FaceRow {
  std::uint32_t index = 0;          // face (0-based, file order) or group index
  std::string name;                 // face: where it is ("file:line"); group: its name
  std::string group, material;      // face: its group's and material's names; group: "" and ""
  std::uint32_t patches = 0;
  double area_m2 = 0;
  std::array<double, 3> radiosity{}, irradiance{};  // area-weighted means, W/m² per band
  std::array<double, 3> absorbed_W{};               // Σ (1 − ρ) · irradiance · area, W per band
};

/// Faces that produced patches (dropped faces have no result and no row), in file order; groups
/// that have patches, in the scene's order.
struct FaceTable {
  std::vector<FaceRow> faces, groups;
};

[[nodiscard]] Expected<FaceTable> face_table(const meshing::InputScene& input, const partition::FrozenScene& scene,
                                             const solver::Solution& solution);

enum class TableFormat { Csv, Vtp };
/// The format `path`'s extension names, or a BadInput Error naming `option` and the extensions.
[[nodiscard]] Expected<TableFormat> table_format(const std::filesystem::path& path, const std::string& option);

/// Writes the table in the format of the extension (table_format), atomically. The .vtp draws
/// each face as read (input coordinates).
[[nodiscard]] Status write_face_table(const std::filesystem::path& path, const meshing::InputScene& input,
                                      const FaceTable& table);

}  // namespace cellrad::exporting
