#pragma once
// Internal: which receivers face a shooter, for the solver's rows, the blocked solver's copies and
// the view-factor matrix. Two questions, each decided in one place:
//   a receiver point and a shooter polygon (the solvers): facing, and its vectorised form over a
//   block of receivers, classify_receivers (same arithmetic, same decisions);
//   two patches (the view-factor matrix): classify_patch_pairs, a conservative vectorised
//   pre-classification from centroids and radii, then classify_patch_pair on the corners for the
//   pairs it leaves undecided.
// The vectorised ones run through the CPU-path table (kernel/dispatch.h).
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/form_factor.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>

namespace cellrad::solver::detail {

/// Whether receiver point cj (normal nj) and the shooter face each other: cj strictly in front of
/// the shooter's plane, and some of the shooter's polygon strictly in front of cj's plane.
inline bool facing(const Vec3& cj, const Vec3& nj, const Vec3& ci, const Vec3& ni, const PolygonView& poly,
                   double plane_eps) {
  if (!(dot(ni, cj - ci) > plane_eps)) return false;
  double dmax = -1;
  for (std::size_t k = 0; k < poly.count; ++k)
    dmax = std::max(dmax, dot(nj, Vec3{poly.x[k], poly.y[k], poly.z[k]} - cj));
  return dmax > plane_eps;
}

inline constexpr std::uint8_t kFacingWhole = 1;    // facing, every shooter corner on or in front
inline constexpr std::uint8_t kFacingClipped = 2;  // facing, some corner behind: clip first
inline constexpr std::uint8_t kFacingMask = 3;
inline constexpr std::uint8_t kSeesCentroid = 4;   // the shooter's centroid is in front (by eps)

/// out[k] for receiver k (centroid and unit normal in `r`) against the shooter (centroid ci,
/// normal ni, polygon): kFacingWhole / kFacingClipped when facing(…) holds, else 0, or-ed with
/// kSeesCentroid. Same arithmetic as facing, so the same decisions.
void classify_receivers(const PointsView& r, const Vec3& ci, const Vec3& ni, const PolygonView& poly, double eps,
                        std::uint8_t* out);

/// Patches as centroids, unit normals, plane offsets d = n·c and radii r (max corner distance
/// from the centroid, rounded up), `count` of them.
struct PatchPlanes {
  const double *cx, *cy, *cz, *nx, *ny, *nz, *d, *r;
  std::size_t count;
};

enum : std::uint8_t {
  kPairZero = 0,   // no corner of j strictly in front of i's plane, or none of i in front of j's
  kPairClean = 1,  // both entirely on or in front of each other's plane, the centroids strictly
  kPairExact = 2,  // undecided: look at the corners
};

/// Classifies every patch j against the shooter patch i from the plane distances of the centroids
/// and the radii, without touching corners: a corner v of j lies within r_j·|n_i × n_j| of
/// sd_i(c_j) (v − c_j is perpendicular to n_j). out[i] = kPairZero.
void classify_patch_pairs(const PatchPlanes& patches, std::size_t shooter, double eps, std::uint8_t* out);

/// The corner-exact decision for a pair classify_patch_pairs left at kPairExact: each patch's
/// corners against the other's plane (n·v − plane_d, m): kPairZero when no corner of one is
/// strictly (by eps) in front of the other, kPairClean when no corner is behind (by eps) either
/// plane, kPairExact when one cuts the other's plane.
[[nodiscard]] std::uint8_t classify_patch_pair(const partition::FrozenScene& s, const double* plane_d,
                                               std::size_t receiver, std::size_t shooter, double eps);

}  // namespace cellrad::solver::detail
