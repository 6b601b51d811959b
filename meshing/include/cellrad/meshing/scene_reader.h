#pragma once
// The one entry point the pipeline reads scenes with: dispatch by file extension.
//
//   .obj         Wavefront OBJ + MTL (obj_reader.h)
//   .off .ply .stl  bare meshes (mesh_readers.h): default material, so they need a scene file
//                to emit light
//   .json        a scene file combining several meshes, each with ρ, E and a transform:
//
//   { "meshes": [
//       { "file": "walls.off", "reflectance": [0.7, 0.7, 0.7] },
//       { "file": "lamp.stl", "name": "lamp", "emission": 10, "reflectance": 0.5,
//         "translate": [0, 2.5, 0], "scale": 0.001 },
//       { "file": "room.obj", "transform": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]] } ] }
//
// `file` is relative to the scene file. `reflectance` (ρ, each band in [0, 1)) and `emission`
// (E, W/m², >= 0) are a number (grey) or [r, g, b]; for an OBJ they replace every material of
// the file, otherwise its MTL is used; other formats default to ρ = 0.5, E = 0. `transform` is
// a row-major affine 4x4 matrix (nested or flat, last row 0 0 0 1) applied to column vectors;
// `translate` and `scale` (number or [sx, sy, sz]) mean p' = scale·p + translate and exclude
// `transform`. A mirroring transform (negative determinant) reverses each face so its front
// stays the mirrored front. `name` (default: the file's stem) names the mesh's group in reports;
// OBJ groups become "name/group". Unknown keys are errors. Errors name the scene file and the
// line of the offending mesh entry, or the mesh file and its line.
#include <cellrad/core/expected.h>
#include <cellrad/meshing/scene.h>

#include <filesystem>

namespace cellrad::meshing {

struct ReadOptions {
  bool require_emitter = true;  // a radiosity solve needs light; `cellrad check` does not
  /// read_scene: every coordinate becomes x · scale / scale_divisor, once, right after reading (the CLI's
  /// --scale S and --units: mm is scale 1, divisor 1000, so whole millimetres give exactly the
  /// doubles the same scene written in metres reads as).
  double scale = 1, scale_divisor = 1;
  /// --confine: every file the scene names (MTL libraries, a JSON scene's meshes) must resolve,
  /// symbolic links followed, inside the scene file's own folder; anything else is refused
  /// before it is opened (for running cellrad as a service on uploaded scenes).
  bool confine = false;
};

[[nodiscard]] Expected<InputScene> read_scene(const std::filesystem::path& path, const ReadOptions& options = {});

[[nodiscard]] Expected<InputScene> read_scene_file(const std::filesystem::path& path, const ReadOptions& options = {});

}  // namespace cellrad::meshing
