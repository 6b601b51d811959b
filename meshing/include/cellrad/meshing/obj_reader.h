#pragma once
// Wavefront OBJ + MTL reader with line-accurate errors.
//
// Supported: v, f (any polygon size, indices 1-based or negative-relative, v/vt/vn forms; the
// texture and normal parts are ignored), g/o (group names), usemtl, mtllib; in MTL: newmtl, Kd,
// Ke (anything else is ignored). Everything is validated: a bad number, a NaN/Inf coordinate, an
// index out of range, ρ outside [0, 1), a negative E, an unknown material, a scene without faces
// or without an emitter is an Error naming the file and line.
#include <cellrad/core/expected.h>
#include <cellrad/meshing/scene.h>

#include <filesystem>

namespace cellrad::meshing {

struct ObjReadOptions {
  bool require_emitter = true;  // a radiosity solve needs light; view-factor runs do not
  std::filesystem::path confine_to;  // non-empty: `mtllib` files must resolve inside this folder
};

[[nodiscard]] Expected<InputScene> read_obj(const std::filesystem::path& path,
                                            const ObjReadOptions& options = {});

}  // namespace cellrad::meshing
