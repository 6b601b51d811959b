#pragma once
// The paper's quality metric: the mean residual of the radiosity equation.
#include <cellrad/core/expected.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/progressive.h>

namespace cellrad::solver {

struct ResidualOptions {
  /// Patches whose residual is evaluated: 0 (or >= N) = every patch, the exact mean, O(N²);
  /// K > 0 = K patches drawn uniformly without replacement by `seed` (the same patches for any
  /// solution of the same scene, so two solvers compare pair-wise), O(K N): the mean is then the
  /// ratio estimate over them, with its standard error.
  std::size_t sample = 0;
  std::uint64_t seed = 1;
};

struct ResidualResult {
  double mean_residual = 0;         // bands averaged: Σ_i A_i |r_i| / Σ_i A_i |B_i| (over the sample)
  std::array<double, 3> per_band{};
  std::uint64_t pairs = 0;          // facing pairs evaluated (F > 0)
  std::size_t sampled = 0;          // patches whose residual was evaluated (N: all)
  double standard_error = 0;        // of mean_residual as an estimate of the all-patch mean; 0 when all
  double seconds = 0;
};

/// r_i = B_i − E_i − ρ_i Σ_j F_{i→j} V_ij B_j over all pairs (O(N²)), or over the rows of a sample
/// of patches, with the same kernels the shooting uses: F from i's centroid to j's polygon, V one
/// global ray between the centroids. Parallel over i, deterministic.
[[nodiscard]] Expected<ResidualResult> mean_residual(const partition::FrozenScene& scene,
                                                     const Solution& solution, const ResidualOptions& options = {});

/// The patches a sample of `k` out of `n` evaluates (ascending; all of them when k == 0 or k >= n).
[[nodiscard]] std::vector<std::uint32_t> residual_sample(std::size_t n, std::size_t k, std::uint64_t seed);

}  // namespace cellrad::solver
