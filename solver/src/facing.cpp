#include "facing_impl.h"

namespace cellrad::solver::detail {

void classify_receivers_avx2(const PointsView& r, const Vec3& ci, const Vec3& ni, const PolygonView& poly,
                             double eps, std::uint8_t* out);

void classify_receivers(const PointsView& r, const Vec3& ci, const Vec3& ni, const PolygonView& poly, double eps,
                        std::uint8_t* out) {
  static const bool avx2 = __builtin_cpu_supports("avx2");
  if (avx2) classify_receivers_avx2(r, ci, ni, poly, eps, out);
  else classify_impl(r, ci, ni, poly, eps, out);
}

}  // namespace cellrad::solver::detail
