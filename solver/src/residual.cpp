#include <cellrad/solver/residual.h>
#include <cellrad/solver/visibility.h>
#include <cellrad/solver/tolerances.h>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include "coupling.h"

namespace cellrad::solver {

std::vector<std::uint32_t> residual_sample(std::size_t n, std::size_t k, std::uint64_t seed) {
  std::vector<std::uint32_t> all(n);
  std::iota(all.begin(), all.end(), 0u);
  if (k == 0 || k >= n) return all;
  // A partial Fisher-Yates shuffle: the first k of a uniform random permutation. The engine and
  // the draw are spelled out (not std::uniform_int_distribution, whose output is the library's)
  // so a seed picks the same patches everywhere.
  std::mt19937_64 rng(seed);
  for (std::size_t i = 0; i < k; ++i) {
    const std::uint64_t span = n - i;
    // Rejection sampling for an unbiased draw in [0, span).
    const std::uint64_t limit = std::numeric_limits<std::uint64_t>::max() - std::numeric_limits<std::uint64_t>::max() % span;
    std::uint64_t x;
    do x = rng();
    while (x >= limit);
    std::swap(all[i], all[i + static_cast<std::size_t>(x % span)]);
  }
  all.resize(k);
  std::sort(all.begin(), all.end());
  return all;
}

Expected<ResidualResult> mean_residual(const partition::FrozenScene& s, const Solution& sol, const ResidualOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  auto rays = RayCaster::build(s);
  if (!rays) return rays.error();
  const std::size_t n = s.size();
  const std::vector<std::uint32_t> rows = residual_sample(n, o.sample, o.seed);
  const std::size_t m = rows.size();
  const double eps = tol::kPlaneSideRel * s.diagonal, off = tol::kRayOffsetRel * s.diagonal;
  std::array<std::vector<double>, 3> gathered;  // per sampled row
  for (auto& g : gathered) g.assign(m, 0.0);
  std::vector<std::uint64_t> pairs(m, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m, 16), [&](const auto& r) {
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      const std::size_t i = rows[k];
      const Vec3 ci = s.centroid(i), ni = s.normal(i);
      std::array<double, 3> acc{};
      for (std::size_t j = 0; j < n; ++j) {
        if (j == i) continue;
        Vec3 from, to;
        const double F = detail::facing_factor(ci, ni, static_cast<std::uint32_t>(i), s.centroid(j), s.normal(j),
                                               static_cast<std::uint32_t>(j), detail::polygon_of(s, j), eps, off,
                                               from, to);
        if (!(F > 0)) continue;
        ++pairs[k];
        if (!rays->unoccluded(from, to)) continue;
        for (int b = 0; b < 3; ++b) acc[b] += F * sol.radiosity[b][j];
      }
      for (int b = 0; b < 3; ++b) gathered[b][k] = acc[b];
    }
  });
  ResidualResult out;
  out.sampled = m;
  const int bands = sol.bands;
  // Per band the ratio R_b = Σ x / Σ y (x = A|r|, y = A|B| over the sampled rows); the mean is
  // their average. Its standard error as an estimate of the all-patch mean (the delta method for
  // a ratio estimator, with the finite-population correction 1 − m/N): the sample's spread of
  // z_i = (1/bands) Σ_b (x_ib − R_b y_ib) / ȳ_b.
  std::array<std::vector<double>, 3> x, y;
  std::array<double, 3> ybar{};
  for (int b = 0; b < bands; ++b) {
    x[b].resize(m);
    y[b].resize(m);
    detail::CompensatedSum num, den;
    for (std::size_t k = 0; k < m; ++k) {
      const std::size_t i = rows[k];
      const double r = sol.radiosity[b][i] - s.emission[b][i] - s.reflectance[b][i] * gathered[b][k];
      x[b][k] = s.area[i] * std::fabs(r);
      y[b][k] = s.area[i] * std::fabs(sol.radiosity[b][i]);
      num.add(x[b][k]);
      den.add(y[b][k]);
    }
    out.per_band[b] = den.value() > 0 ? num.value() / den.value() : 0.0;
    ybar[b] = den.value() / static_cast<double>(m > 0 ? m : 1);
    out.mean_residual += out.per_band[b] / bands;
  }
  if (m < n && m > 1) {
    detail::CompensatedSum zz;
    for (std::size_t k = 0; k < m; ++k) {
      double z = 0;
      for (int b = 0; b < bands; ++b)
        if (ybar[b] > 0) z += (x[b][k] - out.per_band[b] * y[b][k]) / ybar[b] / bands;
      zz.add(z * z);
    }
    const double fpc = 1.0 - static_cast<double>(m) / static_cast<double>(n);
    out.standard_error = std::sqrt(fpc * zz.value() / (static_cast<double>(m) * static_cast<double>(m - 1)));
  }
  for (auto p : pairs) out.pairs += p;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace cellrad::solver
