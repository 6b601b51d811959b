#pragma once
// Shared by the reader fuzz targets: the input bytes become a file (the readers take paths, as
// the CLI does), the reader parses it, and whatever it accepts goes through the triage, so the
// fuzzer also drives every repair path with the geometry a lenient parse lets through.
#include <cellrad/meshing/mesher.h>
#include <cellrad/meshing/scene.h>
#include <cellrad/meshing/tolerances.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

namespace cellrad::fuzz {

/// A per-process scratch file with the given extension, rewritten for every input.
inline std::filesystem::path put(const std::uint8_t* data, std::size_t size, const char* ext) {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("cellrad_fuzz_" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  const auto p = dir / (std::string("input.") + ext);
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return p;
}

/// What every accepted scene must satisfy, then the triage and the patch mesher on it.
inline void exercise(const meshing::InputScene& s) {
  if (s.face_count() == 0) std::abort();  // readers refuse empty scenes
  for (const auto& v : s.vertices)  // readers refuse NaN/Inf and magnitudes beyond the limit
    if (!is_finite(v) || std::abs(v.x) > limits::kMaxCoordinateAbs || std::abs(v.y) > limits::kMaxCoordinateAbs ||
        std::abs(v.z) > limits::kMaxCoordinateAbs)
      std::abort();
  for (const auto& m : s.materials)
    for (double e : m.emission)
      if (!(e >= 0 && e <= limits::kMaxEmission)) std::abort();
  for (auto i : s.face_indices)
    if (i >= s.vertices.size()) std::abort();  // readers refuse bad indices
  if (s.face_indices.size() > 20000) return;  // keep one input's triage cheap
  // The default policies, then every repair there is (the self-intersection split, T-junction
  // insertion and orientation fix are off by default).
  static const meshing::TriageOptions repair_all = [] {
    meshing::TriageOptions o;
    for (int k = 0; k < meshing::kFindingKinds; ++k)
      if (meshing::allowed(static_cast<meshing::FindingKind>(k), meshing::Policy::Repair))
        o.policy[k] = meshing::Policy::Repair;
    return o;
  }();
  for (const auto* o : {static_cast<const meshing::TriageOptions*>(nullptr), &repair_all}) {
    auto t = o ? meshing::triage(s, *o) : meshing::triage(s);
    if (t.error) continue;
    for (const auto& p : t.mesh.patches.vertices)
      if (!is_finite(p)) std::abort();
    (void)meshing::mesh_pieces(t.mesh.patches, 0);
  }
}

}  // namespace cellrad::fuzz
