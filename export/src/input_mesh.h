#pragma once
// Internal: the input faces as a PolyMesh, for the writers that draw faces as read.
#include <cellrad/export/poly_data.h>
#include <cellrad/meshing/scene.h>

#include <span>

namespace cellrad::exporting {

/// The input's vertices as the mesh's points (faces index them directly).
inline PolyMesh input_points(const meshing::InputScene& in) {
  PolyMesh mesh;
  mesh.points.reserve(3 * in.vertices.size());
  for (const auto& v : in.vertices) mesh.points.insert(mesh.points.end(), {v.x, v.y, v.z});
  return mesh;
}

inline std::span<const std::uint32_t> face_corners(const meshing::InputScene& in, std::size_t f) {
  return std::span<const std::uint32_t>(in.face_indices).subspan(in.face_offsets[f], in.face_size(f));
}

}  // namespace cellrad::exporting
