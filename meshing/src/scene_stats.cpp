#include <cellrad/meshing/scene.h>
#include <cellrad/meshing/tolerances.h>

#include <algorithm>
#include <cstdio>
#include <string>

namespace cellrad::meshing {

Bounds face_bounds(const InputScene& scene) {
  Bounds b;
  bool first = true;
  for (auto i : scene.face_indices) {
    const Vec3& p = scene.vertices[i];
    if (first) { b.lo = b.hi = p; first = false; continue; }
    b.lo = {std::min(b.lo.x, p.x), std::min(b.lo.y, p.y), std::min(b.lo.z, p.z)};
    b.hi = {std::max(b.hi.x, p.x), std::max(b.hi.y, p.y), std::max(b.hi.z, p.z)};
  }
  return b;
}

std::string units_warning(const InputScene& scene) {
  if (scene.face_count() == 0) return {};
  const double d = face_bounds(scene).diagonal();
  if (!(d > tol::kSceneSizeSuspect_m)) return {};
  char b[320];
  std::snprintf(b, sizeof b,
                "%s: the scene is %.6g m across (bounding-box diagonal), over %.6g m: if its coordinates are "
                "millimetres use --units mm (or cm, in; --scale S for any factor)",
                scene.source.c_str(), d, tol::kSceneSizeSuspect_m);
  return b;
}

std::string InputScene::face_location(std::size_t f) const {
  const bool have_file = !files.empty();
  const std::size_t fi = face_file.empty() ? 0 : face_file[f];
  const std::string path = have_file && fi < files.size() ? files[fi].path : source;
  const bool binary = have_file && fi < files.size() && files[fi].binary;
  const auto line = f < face_line.size() ? face_line[f] : 0u;
  if (binary) return path + ": face #" + std::to_string(line);
  return line > 0 ? path + ":" + std::to_string(line) : path;
}

}  // namespace cellrad::meshing
