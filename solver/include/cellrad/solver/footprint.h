#pragma once
// What the solver keeps per patch, for sizing decisions taken before a solve (the partition's
// `auto` cell count, memory estimates).
#include <cstddef>

namespace cellrad::solver {

/// Bytes of solver data per patch: the frozen arrays (centroid, normal, area, ρ×3, E×3, source
/// face, corner offset; per corner x, y, z and a point index) plus B and ΔB per band.
[[nodiscard]] constexpr std::size_t bytes_per_patch(double mean_corners) {
  const double per_patch = 19 * 8 + 2 * 4;
  const double per_corner = 3 * 8 + 4;
  return static_cast<std::size_t>(per_patch + mean_corners * per_corner + 0.5);
}

}  // namespace cellrad::solver
