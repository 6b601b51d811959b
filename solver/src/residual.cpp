#include <cellrad/solver/residual.h>
#include <cellrad/solver/visibility.h>
#include <cellrad/solver/tolerances.h>

#include <tbb/parallel_for.h>

#include <chrono>

#include "coupling.h"

namespace cellrad::solver {

Expected<ResidualResult> mean_residual(const partition::FrozenScene& s, const Solution& sol) {
  const auto t0 = std::chrono::steady_clock::now();
  auto rays = RayCaster::build(s);
  if (!rays) return rays.error();
  const std::size_t n = s.size();
  const double eps = tol::kPlaneSideRel * s.diagonal, off = tol::kRayOffsetRel * s.diagonal;
  std::array<std::vector<double>, 3> gathered;
  for (auto& g : gathered) g.assign(n, 0.0);
  std::vector<std::uint64_t> pairs(n, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 16), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const Vec3 ci = s.centroid(i), ni = s.normal(i);
      std::array<double, 3> acc{};
      for (std::size_t j = 0; j < n; ++j) {
        if (j == i) continue;
        Vec3 from, to;
        const double F = detail::facing_factor(ci, ni, static_cast<std::uint32_t>(i), s.centroid(j), s.normal(j),
                                               static_cast<std::uint32_t>(j), detail::polygon_of(s, j), eps, off,
                                               from, to);
        if (!(F > 0)) continue;
        ++pairs[i];
        if (!rays->unoccluded(from, to)) continue;
        for (int b = 0; b < 3; ++b) acc[b] += F * sol.radiosity[b][j];
      }
      for (int b = 0; b < 3; ++b) gathered[b][i] = acc[b];
    }
  });
  ResidualResult out;
  const int bands = sol.bands;
  for (int b = 0; b < bands; ++b) {
    detail::CompensatedSum num, den;
    for (std::size_t i = 0; i < n; ++i) {
      const double r = sol.radiosity[b][i] - s.emission[b][i] - s.reflectance[b][i] * gathered[b][i];
      num.add(s.area[i] * std::fabs(r));
      den.add(s.area[i] * std::fabs(sol.radiosity[b][i]));
    }
    out.per_band[b] = den.value() > 0 ? num.value() / den.value() : 0.0;
    out.mean_residual += out.per_band[b] / bands;
  }
  for (auto p : pairs) out.pairs += p;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace cellrad::solver
