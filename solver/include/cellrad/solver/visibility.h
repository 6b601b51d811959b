#pragma once
// Visibility by ray casting through an Embree scene of all patches.
#include <cellrad/core/expected.h>
#include <cellrad/partition/frozen_scene.h>

#include <cstdint>
#include <memory>

namespace cellrad::solver {

class RayCaster {
 public:
  /// Builds an Embree BVH over the patches (fan-triangulated, float, recentred coordinates).
  [[nodiscard]] static Expected<RayCaster> build(const partition::FrozenScene& scene);
  /// The same over patches [begin, end) only: one cell's own scene.
  [[nodiscard]] static Expected<RayCaster> build(const partition::FrozenScene& scene, std::uint32_t begin,
                                                 std::uint32_t end);
  RayCaster(RayCaster&&) noexcept;
  RayCaster& operator=(RayCaster&&) noexcept;
  ~RayCaster();

  /// True if the open segment (from, to) hits no patch. Thread-safe. Callers count their rays
  /// (a shared counter here would be a contended cache line on every ray).
  [[nodiscard]] bool unoccluded(const Vec3& from, const Vec3& to) const;
  /// unoccluded(from[k], to[k]) for k < count, sixteen rays at a time through Embree's packet
  /// interface in incoherent mode (the same answers as one call per ray). Thread-safe.
  void unoccluded_many(const Vec3* from, const Vec3* to, std::size_t count, bool* out) const;
  /// unoccluded(org[k], dir[k], tnear[k], tfar[k]) for k < count, the same way. Thread-safe.
  void unoccluded_many(const Vec3* org, const Vec3* dir, const double* tnear, const double* tfar,
                       std::size_t count, bool* out) const;
  /// True if the ray org + t·dir, t in (tnear, tfar), hits no patch. Thread-safe.
  [[nodiscard]] bool unoccluded(const Vec3& org, const Vec3& dir, double tnear, double tfar) const;

 private:
  struct Impl;
  RayCaster() = default;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cellrad::solver
