#pragma once
// Internal: which receivers of a block face a shooter (the vectorised form of detail::facing).
#include <cellrad/solver/form_factor.h>

#include <cstdint>

namespace cellrad::solver::detail {

inline constexpr std::uint8_t kFacingWhole = 1;    // facing, every shooter corner on or in front
inline constexpr std::uint8_t kFacingClipped = 2;  // facing, some corner behind: clip first
inline constexpr std::uint8_t kFacingMask = 3;
inline constexpr std::uint8_t kSeesCentroid = 4;   // the shooter's centroid is in front (by eps)

/// out[k] for receiver k (centroid and unit normal in `r`) against the shooter (centroid ci,
/// normal ni, polygon): kFacingWhole / kFacingClipped when facing(…) holds, else 0, or-ed with
/// kSeesCentroid. Same arithmetic as detail::facing, so the same decisions.
void classify_receivers(const PointsView& r, const Vec3& ci, const Vec3& ni, const PolygonView& poly, double eps,
                        std::uint8_t* out);

}  // namespace cellrad::solver::detail
