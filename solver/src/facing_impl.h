#pragma once
// Internal, included by facing.cpp (portable) and facing_avx2.cpp (-mavx2, no FMA so that both
// round exactly like detail::facing): the classification of a block of receivers against one
// shooter, written branch-free over structure-of-arrays so the compiler vectorises it.
#include "facing.h"

#include <cstddef>
#include <cstdint>

namespace cellrad::solver::detail {
namespace {

[[maybe_unused]] void classify_impl(const PointsView& r, const Vec3& ci, const Vec3& ni, const PolygonView& poly,
                                    double eps, std::uint8_t* out) {
  constexpr std::size_t kChunk = 64;
  for (std::size_t c0 = 0; c0 < r.count; c0 += kChunk) {
    const std::size_t c1 = c0 + kChunk < r.count ? c0 + kChunk : r.count;
    double dmax[kChunk], dmin[kChunk];
    for (std::size_t k = c0; k < c1; ++k) {
      dmax[k - c0] = -1;
      dmin[k - c0] = 1;
    }
    for (std::size_t v = 0; v < poly.count; ++v) {
      const double vx = poly.x[v], vy = poly.y[v], vz = poly.z[v];
      for (std::size_t k = c0; k < c1; ++k) {
        const double d = r.nx[k] * (vx - r.x[k]) + r.ny[k] * (vy - r.y[k]) + r.nz[k] * (vz - r.z[k]);
        dmax[k - c0] = d > dmax[k - c0] ? d : dmax[k - c0];
        dmin[k - c0] = d < dmin[k - c0] ? d : dmin[k - c0];
      }
    }
    for (std::size_t k = c0; k < c1; ++k) {
      const double front = ni.x * (r.x[k] - ci.x) + ni.y * (r.y[k] - ci.y) + ni.z * (r.z[k] - ci.z);
      const double back = r.nx[k] * (ci.x - r.x[k]) + r.ny[k] * (ci.y - r.y[k]) + r.nz[k] * (ci.z - r.z[k]);
      const bool facing = front > eps && dmax[k - c0] > eps;
      const std::uint8_t kind = facing ? (dmin[k - c0] >= 0 ? kFacingWhole : kFacingClipped) : 0;
      out[k] = kind | (back > eps ? kSeesCentroid : 0);
    }
  }
}

}  // namespace
}  // namespace cellrad::solver::detail
