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

}  // namespace cellrad::solver::detail
