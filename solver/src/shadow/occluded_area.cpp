// Area-to-polygon occluded factors by a fixed tensor Gauss rule (for tests and studies; the
// adaptive cubature that splits at shadow kinks is a later step).
#include "shadow_tolerances.h"

#include <cellrad/solver/occluded_form_factor.h>

#include <cmath>
#include <numbers>
#include <string>

namespace cellrad::solver {

Expected<GaussRule> gauss_legendre(int order) {
  if (order < 1 || order > 64)
    return bad_input("", 0, "Gauss-Legendre order " + std::to_string(order) + " outside 1..64");
  GaussRule r;
  r.node.resize(static_cast<std::size_t>(order));
  r.weight.resize(static_cast<std::size_t>(order));
  const int n = order;
  for (int i = 0; i < (n + 1) / 2; ++i) {
    // Newton on P_n from the Tricomi estimate of the i-th largest root.
    double z = std::cos(std::numbers::pi * (i + 0.75) / (n + 0.5));
    double dp = 1;
    for (int it = 0; it < 100; ++it) {
      double p0 = 1, p1 = z;
      for (int k = 2; k <= n; ++k) {
        const double p2 = ((2 * k - 1) * z * p1 - (k - 1) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      dp = n * (z * p1 - p0) / (z * z - 1);
      const double step = p1 / dp;
      z -= step;
      if (std::fabs(step) < shadow_tol::kGaussNodeStep) break;
    }
    // Recompute P_n' at the converged root for the weight.
    double p0 = 1, p1 = z;
    for (int k = 2; k <= n; ++k) {
      const double p2 = ((2 * k - 1) * z * p1 - (k - 1) * p0) / k;
      p0 = p1;
      p1 = p2;
    }
    dp = n == 1 ? 1.0 : n * (z * p1 - p0) / (z * z - 1);
    const double w = 2 / ((1 - z * z) * dp * dp);
    const auto lo = static_cast<std::size_t>(i), hi = static_cast<std::size_t>(n - 1 - i);
    r.node[lo] = -z;
    r.node[hi] = z;
    r.weight[lo] = r.weight[hi] = w;
  }
  if (n % 2 == 1) r.node[static_cast<std::size_t>(n / 2)] = 0;
  return r;
}

Expected<OccludedAreaResult> occluded_area_to_polygon(const PolygonView& R, const PolygonView& shooter,
                                                      std::span<const PolygonView> occluders,
                                                      const OccludedAreaOptions& options, ShadowScratch& scratch) {
  if (R.count < 3) return bad_input("", 0, "receiver polygon has fewer than 3 corners");
  auto rule = gauss_legendre(options.order);
  if (!rule) return rule.error();
  auto corner = [&](std::size_t k) { return Vec3{R.x[k], R.y[k], R.z[k]}; };
  Vec3 N;
  const Vec3 c0 = corner(0);
  for (std::size_t k = 1; k + 1 < R.count; ++k) N += cross(corner(k) - c0, corner(k + 1) - c0);
  const double area = 0.5 * length(N);
  if (!(area > 0) || !std::isfinite(area)) return bad_input("", 0, "receiver polygon has no area");
  const Vec3 n = N / (2 * area);

  OccludedAreaResult res;
  res.receiver_area_m2 = area;
  double s = 0, comp = 0;
  auto add = [&](const Vec3& p, double w) {
    const double term = w * occluded_point_to_polygon(p, n, shooter, occluders, scratch, &res.stats);
    ++res.evaluations;
    const double t = s + term;
    comp += std::fabs(s) >= std::fabs(term) ? (s - t) + term : (term - t) + s;
    s = t;
  };
  const auto& u = rule->node;
  const auto& w = rule->weight;
  const std::size_t q = u.size();
  if (R.count == 4) {
    // Bilinear map of [0,1]² onto the quadrilateral; |X_u × X_v| is its area density.
    const Vec3 A = corner(0), B = corner(1), C = corner(2), Dq = corner(3);
    for (std::size_t i = 0; i < q; ++i)
      for (std::size_t j = 0; j < q; ++j) {
        const double a = 0.5 * (u[i] + 1), b = 0.5 * (u[j] + 1);
        const Vec3 p = A * ((1 - a) * (1 - b)) + B * (a * (1 - b)) + C * (a * b) + Dq * ((1 - a) * b);
        const Vec3 Xu = (B - A) * (1 - b) + (C - Dq) * b;
        const Vec3 Xv = (Dq - A) * (1 - a) + (C - B) * a;
        add(p, 0.25 * w[i] * w[j] * length(cross(Xu, Xv)));
      }
  } else {
    // Fan triangles (c0, c_k, c_{k+1}), each by the collapsed square X = c0 + a(B − c0) + ab(C − B),
    // density a·|(B − c0) × (C − B)|.
    for (std::size_t k = 1; k + 1 < R.count; ++k) {
      const Vec3 B = corner(k), C = corner(k + 1);
      const double J = length(cross(B - c0, C - B));
      for (std::size_t i = 0; i < q; ++i)
        for (std::size_t j = 0; j < q; ++j) {
          const double a = 0.5 * (u[i] + 1), b = 0.5 * (u[j] + 1);
          add(c0 + (B - c0) * a + (C - B) * (a * b), 0.25 * w[i] * w[j] * a * J);
        }
    }
  }
  res.F = (s + comp) / area;
  return res;
}

}  // namespace cellrad::solver
