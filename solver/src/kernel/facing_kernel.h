#pragma once
// Internal: the receiver classifications of facing.h, written branch-free over structure of
// arrays so the compiler vectorises them at the path's width. Included once by each
// path_<name>.cpp through path.h (same CELLRAD_KERNEL_PATH as point_kernel.h). Plain multiplies and adds,
// never fused: every path decides exactly like the scalar detail::facing.
#include "../facing.h"

#include <cstddef>
#include <cstdint>

namespace cellrad::solver::kernel::CELLRAD_KERNEL_PATH {
namespace {

void classify_receivers(const PointsView& r, const Vec3& ci, const Vec3& ni, const PolygonView& poly, double eps,
                        std::uint8_t* out) {
  using namespace detail;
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

void classify_patch_pairs(const detail::PatchPlanes& a, std::size_t i, double eps, std::uint8_t* cls) {
  using namespace detail;
  const double cix = a.cx[i], ciy = a.cy[i], ciz = a.cz[i], nix = a.nx[i], niy = a.ny[i], niz = a.nz[i];
  const double di = a.d[i], ri = a.r[i];
  const double *cx = a.cx, *cy = a.cy, *cz = a.cz, *nx = a.nx, *ny = a.ny, *nz = a.nz, *d = a.d, *r = a.r;
  for (std::size_t j = 0; j < a.count; ++j) {
    const double sdc = nix * cx[j] + niy * cy[j] + niz * cz[j] - di;     // c_j above plane i
    const double sds = nx[j] * cix + ny[j] * ciy + nz[j] * ciz - d[j];   // c_i above plane j
    const double sx = niy * nz[j] - niz * ny[j], sy = niz * nx[j] - nix * nz[j], sz = nix * ny[j] - niy * nx[j];
    const double s2 = sx * sx + sy * sy + sz * sz;                       // sin² of the angle
    const double rj2 = r[j] * r[j] * s2, ri2 = ri * ri * s2;             // squared spreads
    const double er = eps - sdc, es = eps - sds;
    // max corner distance <= sdc + spread <= eps  ⟺  spread² <= er² with er >= 0
    const double fr = sdc + eps, fs = sds + eps;  // min corner distance >= −eps ⟺ spread <= fr
    // Bitwise &, | (no short-circuit branches): the loop vectorises.
    const int zero = ((er >= 0) & (rj2 <= er * er)) | ((es >= 0) & (ri2 <= es * es));
    const int clean = (sdc > eps) & (sds > eps) & (rj2 <= fr * fr) & (ri2 <= fs * fs);
    cls[j] = static_cast<std::uint8_t>((zero ^ 1) * (2 - clean));  // kPairZero, kPairClean or kPairExact
  }
  cls[i] = kPairZero;
}

}  // namespace
}  // namespace cellrad::solver::kernel::CELLRAD_KERNEL_PATH
