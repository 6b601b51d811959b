#pragma once
// Readers for bare polygon meshes: OFF, PLY and STL. They carry no materials: every face gets the
// default material (ρ = 0.5 grey, E = 0) and one group named after the file; a JSON scene file
// (scene_reader.h) gives meshes their ρ and E.
//
// Everything is validated while parsing, so a malformed file is an Error naming the file and the
// line (text formats) or the element index (binary formats), never a partial or garbage scene:
// unparsable or missing values, NaN/Inf coordinates, indices out of range, counts that the file
// cannot hold, faces with fewer than 3 vertices, trailing content, and a file without faces.
// Coordinates are read as doubles (float only where the format stores float: binary STL, PLY
// float properties).
#include <cellrad/core/expected.h>
#include <cellrad/meshing/scene.h>

#include <filesystem>

namespace cellrad::meshing {

/// ASCII OFF (also COFF, NOFF, STOFF: the extra per-vertex values are skipped; face colours after
/// the indices are skipped). Binary OFF and 4D/nD OFF are refused with a message.
[[nodiscard]] Expected<InputScene> read_off(const std::filesystem::path& path);

/// PLY, ascii, binary_little_endian or binary_big_endian 1.0: element `vertex` with scalar
/// properties x, y, z (any type) and element `face` with a list property `vertex_indices` (or
/// `vertex_index`); other elements and properties are skipped.
[[nodiscard]] Expected<InputScene> read_ply(const std::filesystem::path& path);

/// STL, binary (recognised by its exact size, 84 + 50·n bytes) or ASCII (`solid` ... `endsolid`,
/// several solids allowed, each a group). Bitwise-equal corners are shared (STL repeats every
/// vertex by design); near-equal ones are left to the triage (triage.h).
[[nodiscard]] Expected<InputScene> read_stl(const std::filesystem::path& path);

}  // namespace cellrad::meshing
