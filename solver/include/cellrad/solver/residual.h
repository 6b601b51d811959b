#pragma once
// The paper's quality metric: the mean residual of the radiosity equation.
#include <cellrad/core/expected.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/progressive.h>

namespace cellrad::solver {

struct ResidualResult {
  double mean_residual = 0;         // bands averaged: Σ_i A_i |r_i| / Σ_i A_i |B_i|
  std::array<double, 3> per_band{};
  std::uint64_t pairs = 0;          // facing pairs evaluated (F > 0)
  double seconds = 0;
};

/// r_i = B_i − E_i − ρ_i Σ_j F_{i→j} V_ij B_j over all pairs (O(N²)), with the same kernels the
/// shooting uses: F from i's centroid to j's polygon, V one global ray between the centroids.
/// Parallel over i, deterministic.
[[nodiscard]] Expected<ResidualResult> mean_residual(const partition::FrozenScene& scene,
                                                     const Solution& solution);

}  // namespace cellrad::solver
