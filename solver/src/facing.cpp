#include "facing.h"

#include "kernel/dispatch.h"

namespace cellrad::solver::detail {

void classify_receivers(const PointsView& r, const Vec3& ci, const Vec3& ni, const PolygonView& poly, double eps,
                        std::uint8_t* out) {
  kernel::active().classify_receivers(r, ci, ni, poly, eps, out);
}

void classify_patch_pairs(const PatchPlanes& patches, std::size_t shooter, double eps, std::uint8_t* out) {
  kernel::active().classify_patch_pairs(patches, shooter, eps, out);
}

std::uint8_t classify_patch_pair(const partition::FrozenScene& s, const double* plane_d, std::size_t j,
                                 std::size_t i, double eps) {
  const Vec3 ni = s.normal(i), nj = s.normal(j);
  double rmin = 1e300, rmax = -1e300, smin = 1e300, smax = -1e300;
  for (auto c = s.corner_offset[j]; c < s.corner_offset[j + 1]; ++c) {
    const double v = dot(ni, s.corner(c)) - plane_d[i];
    rmin = std::min(rmin, v);
    rmax = std::max(rmax, v);
  }
  for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) {
    const double v = dot(nj, s.corner(c)) - plane_d[j];
    smin = std::min(smin, v);
    smax = std::max(smax, v);
  }
  if (!(rmax > eps) || !(smax > eps)) return kPairZero;
  return rmin >= -eps && smin >= -eps ? kPairClean : kPairExact;
}

}  // namespace cellrad::solver::detail
