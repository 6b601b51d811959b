// classify_impl compiled for AVX2 (no FMA: the same rounding as the portable build).
#include "facing_impl.h"

namespace cellrad::solver::detail {

void classify_receivers_avx2(const PointsView& r, const Vec3& ci, const Vec3& ni, const PolygonView& poly,
                             double eps, std::uint8_t* out) {
  classify_impl(r, ci, ni, poly, eps, out);
}

}  // namespace cellrad::solver::detail
