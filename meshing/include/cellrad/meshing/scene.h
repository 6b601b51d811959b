#pragma once
// The input scene as read from disk: polygons with materials, before any meshing.
#include <cellrad/core/vec3.h>

#include <cstdint>
#include <string>
#include <vector>

namespace cellrad::meshing {

/// Diffuse material. Defaults are what a face without a material gets (documented in README).
struct Material {
  std::string name = "(default)";
  Rgb reflectance{0.5, 0.5, 0.5};  // ρ per band, each in [0, 1)
  Rgb emission{0.0, 0.0, 0.0};     // E per band, emitted radiosity in W/m², >= 0
  int line = 0;                    // line of `newmtl` in its MTL file (0: default material)
  bool obstruction = false;        // JSON scene entry `"obstruction": true`: `viewfactors` keeps its
                                   // faces as occluders without rows (as --obstruction NAME does)
  [[nodiscard]] bool emits() const { return emission[0] > 0 || emission[1] > 0 || emission[2] > 0; }
};

/// Polygons as flat index arrays (libigl style): face f has the vertex indices
/// face_indices[face_offsets[f] .. face_offsets[f+1]), counter-clockwise about its front normal.
struct InputScene {
  std::string source;                       // path the scene was read from
  std::vector<Vec3> vertices;               // coordinates, in metres
  std::vector<std::uint32_t> face_offsets{0};
  std::vector<std::uint32_t> face_indices;
  std::vector<std::uint32_t> face_material;  // index into materials
  std::vector<std::uint32_t> face_line;      // 1-based line of the face in its file (text formats),
                                             // or its 0-based element index (binary formats)
  std::vector<std::uint32_t> face_group;     // index into groups
  std::vector<std::string> groups{"(default)"};
  std::vector<Material> materials{Material{}};  // materials[0] is the default material

  /// Files the faces came from when a scene file combines several meshes (empty: every face is
  /// from `source`). face_file[f] indexes `files`; empty face_file means file 0 for every face.
  struct File {
    std::string path;
    bool binary = false;  // face_line is then an element index, not a line
  };
  std::vector<File> files;
  std::vector<std::uint32_t> face_file;

  /// Every file read to build the scene (the scene file, MTL libraries, meshes of a scene file),
  /// so that no output of the run can replace one of them.
  std::vector<std::string> read_files;

  /// What the readers noticed and worked around, each "file:line: what" (a clamped Kd, MTL
  /// statements a diffuse solve ignores): the commands print them as warnings and report them.
  std::vector<std::string> warnings;

  [[nodiscard]] std::size_t face_count() const { return face_offsets.size() - 1; }
  [[nodiscard]] std::size_t face_size(std::size_t f) const {
    return face_offsets[f + 1] - face_offsets[f];
  }
  [[nodiscard]] const Vec3& face_vertex(std::size_t f, std::size_t k) const {
    return vertices[face_indices[face_offsets[f] + k]];
  }
  /// Where face f is, for messages: "file:line" (text) or "file: face #k" (binary).
  [[nodiscard]] std::string face_location(std::size_t f) const;
};

/// Axis-aligned bounding box of the vertices used by faces.
struct Bounds {
  Vec3 lo{0, 0, 0}, hi{0, 0, 0};
  [[nodiscard]] double diagonal() const { return length(hi - lo); }
  [[nodiscard]] Vec3 centre() const { return (lo + hi) * 0.5; }
};
[[nodiscard]] Bounds face_bounds(const InputScene& scene);

/// A warning when the scene's size suggests its coordinates are not metres (a bounding box over
/// tol::kSceneSizeSuspect_m across: millimetres read as metres, most likely), naming the size and
/// the --units that would fix it; empty when the size is plausible.
[[nodiscard]] std::string units_warning(const InputScene& scene);

}  // namespace cellrad::meshing
