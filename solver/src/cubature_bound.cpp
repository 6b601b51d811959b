// The a-priori Gauss–Legendre bound of cubature_bound.h: the tables of min over ρ, the pair's
// separation, the orders a bound admits, and the affine rule it is a bound of.
#include "cubature_bound.h"

#include <cellrad/solver/tolerances.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>

namespace cellrad::solver::detail {

namespace {

// The separation grid: δ = D/h from 2^kMinOctave on, kSub values per octave (δ_k = 2^e (1 + s/kSub)),
// kOctaves octaves; above the last, the last value (the bound decreases with δ). A performance
// and sharpness setting: a δ between grid values takes the lower one (a larger bound, at most
// (1 + 1/kSub)^(2q) of the exact one for far pairs).
constexpr int kMinOctave = -4;
constexpr int kOctaves = 28;
constexpr int kSub = 32;
constexpr int kRows = kOctaves * kSub;
constexpr int kQ = kMaxFormFactorOrder;

/// C_q·min_ρ ρ^{2−2q} / ((ρ² − 1) · (gap(ρ))²) with gap = 1 + δ − ρ (grown: the Lipschitz
/// form, D − (a_ρ − 1)h − b_ρ h) or δ − b_ρ (plane: growing R does not lower D), in units of h.
struct BoundTable {
  std::array<std::array<double, kQ>, kRows> grown{}, plane{};
  BoundTable() {
    for (int r = 0; r < kRows; ++r) {
      const double delta = std::ldexp(1.0 + static_cast<double>(r % kSub) / kSub, kMinOctave + r / kSub);
      for (int q = 1; q <= kQ; ++q) {
        grown[r][q - 1] = minimum(q, delta, false);
        plane[r][q - 1] = minimum(q, delta, true);
      }
    }
  }
  static double gap(double rho, double delta, bool plane) {
    return plane ? delta - (rho - 1 / rho) / 2 : 1 + delta - rho;
  }
  static double phi(int q, double rho, double delta, bool plane) {
    const double g = gap(rho, delta, plane);
    if (!(rho > 1) || !(g > 0)) return std::numeric_limits<double>::infinity();
    return std::pow(rho, 2.0 - 2.0 * q) / ((rho * rho - 1) * g * g);
  }
  /// Golden-section search of the convex log φ on (1, ρ_max); the value at the point found is a
  /// valid bound whatever the search's accuracy (each ρ gives one). Rounded up by tol::kBoundRoundUpRel.
  static double minimum(int q, double delta, bool plane) {
    const double hi = plane ? delta + std::sqrt(delta * delta + 1) : 1 + delta;  // gap(hi) = 0
    double a = 1, b = hi;
    const double g = (std::sqrt(5.0) - 1) / 2;
    double x1 = b - g * (b - a), x2 = a + g * (b - a);
    double f1 = phi(q, x1, delta, plane), f2 = phi(q, x2, delta, plane);
    for (int it = 0; it < 80; ++it) {
      if (f1 < f2) {
        b = x2; x2 = x1; f2 = f1;
        x1 = b - g * (b - a);
        f1 = phi(q, x1, delta, plane);
      } else {
        a = x1; x1 = x2; f1 = f2;
        x2 = a + g * (b - a);
        f2 = phi(q, x2, delta, plane);
      }
    }
    const double C = 4 + 4 / (4.0 * q * q - 1);
    return C * std::min(f1, f2) * (1 + tol::kBoundRoundUpRel);
  }
};

const BoundTable& table() {
  static const BoundTable t;
  return t;
}

/// The grid row at or below δ; −1 below the grid (or δ not positive): δ = 2^E (1 + f), the
/// row of octave E and the top log2(kSub) bits of f (exactly the grid value's bits, so ≤ δ).
int row_of(double delta) {
  constexpr double lo = 0x1p-4, hi = 0x1p24;  // 2^kMinOctave, 2^(kMinOctave + kOctaves)
  static_assert(kMinOctave == -4 && kOctaves == 28, "lo and hi are the grid's ends");
  if (!(delta >= lo)) return -1;
  if (!(delta < hi)) return kRows - 1;  // and +inf
  static_assert(kSub == 32, "5 mantissa bits a row");
  const auto bits = std::bit_cast<std::uint64_t>(delta);
  const int octave = static_cast<int>((bits >> 52) & 0x7ff) - 1023 - kMinOctave;
  const int sub = static_cast<int>((bits >> 47) & 31);
  return octave * kSub + sub;
}

}  // namespace

AffineCell affine_cell(const Vec3* c, std::size_t n) {
  AffineCell R;
  if (n != 4) return R;
  R.c = (c[0] + c[1] + c[2] + c[3]) / 4.0;
  R.e1 = (c[1] + c[2] - c[0] - c[3]) / 4.0;
  R.e2 = (c[2] + c[3] - c[0] - c[1]) / 4.0;
  R.h1 = length(R.e1);
  R.h2 = length(R.e2);
  R.jac = length(cross(R.e1, R.e2));
  R.skew = length(c[0] + c[2] - c[1] - c[3]);
  R.ok = R.jac > 0 && R.skew <= tol::kAffineSkewRel * (R.h1 + R.h2);
  if (R.ok)
    for (int k = 0; k < 2; ++k) {
      const double h = k == 0 ? R.h1 : R.h2;
      R.inv_h[k] = 1 / h * (1 - 4 * kUnitRoundoff);
      R.coef[k] = 2 * R.jac / (kPi * h * h) * (1 + 8 * kUnitRoundoff);
    }
  R.radius = std::max(length(R.e1 + R.e2), length(R.e1 - R.e2)) * (1 + tol::kBoundRoundUpRel) + R.skew;
  // |C_k − (c ± e1 ± e2)| = skew/4 in exact arithmetic; c, e1, e2 and skew are each a few rounded
  // sums of the corners, so γ(8) of the corners' lengths covers the rounding (generously).
  double size = 0;
  for (std::size_t k = 0; k < 4; ++k) size += length(c[k]);
  R.corner_shift = R.skew / 4 * (1 + tol::kBoundRoundUpRel) + gamma_n(8) * size;
  return R;
}

Vec3 corner_mean(const Vec3* P, std::size_t n) {
  Vec3 c;
  for (std::size_t k = 0; k < n; ++k) c += P[k];
  return c / static_cast<double>(n);
}

double corner_radius(const Vec3* P, std::size_t n, const Vec3& c) {
  double r2 = 0;
  for (std::size_t k = 0; k < n; ++k) r2 = std::max(r2, dot(P[k] - c, P[k] - c));
  return std::sqrt(r2) * (1 + tol::kBoundRoundUpRel);
}

PairSeparation pair_separation(const AffineCell& R, const Vec3& nS, const Vec3& cS, double rS, double smin,
                               double rmin, double margin) {
  PairSeparation p;
  // The balls about the centres hold the polygons (R's radius counts the skew too). The rule's
  // points are on the parallelogram, whose corners are within skew/4 of the quad's: smin and
  // rmin (measured from the quad's corners and plane) lose the skew too.
  const double balls = length(cS - R.c) - rS - R.radius;
  p.dist = std::max(0.0, std::max({smin - R.skew, rmin - R.skew, balls}) - margin);
  const Vec3* e[2] = {&R.e1, &R.e2};
  for (int k = 0; k < 2; ++k) {
    // S's height above R's plane holds on the whole grown region (it stays in R's plane); R's
    // height above S's plane too when e_k is parallel to S's plane.
    double h = smin;
    if (dot(nS, *e[k]) == 0) h = std::max(h, rmin);
    p.plane[k] = std::max(0.0, h - margin - R.skew);
  }
  return p;
}

namespace {

/// Direction k's table rows (nullptr: none holds) and the factor (jac / A_R) · 2 A_S / (π h²)
/// that makes a table value the u-term of the tensor bound in form-factor units.
struct DirectionRows {
  const double* grown = nullptr;
  const double* plane = nullptr;
  double scale = 0;
  DirectionRows(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R, int k) {
    if (!R.ok || !(area_R > 0)) return;
    const auto& T = table();
    const int ra = row_of(sep.dist * R.inv_h[k]), rb = row_of(sep.plane[k] * R.inv_h[k]);
    if (ra >= 0) grown = T.grown[ra].data();
    if (rb >= 0) plane = T.plane[rb].data();
    scale = R.coef[k] * area_S / area_R * (1 + 4 * kUnitRoundoff);
  }
  [[nodiscard]] double at(int q) const {
    double g = std::numeric_limits<double>::infinity();
    if (grown) g = std::min(g, grown[q - 1]);
    if (plane) g = std::min(g, plane[q - 1]);
    return scale * g;
  }
};

}  // namespace

double direction_bound(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R, int k, int q) {
  if (q < 1 || q > kQ) return std::numeric_limits<double>::infinity();
  return DirectionRows(R, sep, area_S, area_R, k).at(q);
}

namespace {

/// The skew's share: the rule integrates the parallelogram, not the quad; they differ by a band of
/// width ≤ skew along the boundary (perimeter 4(h1 + h2)), where |F| ≤ A_S/(π (D − skew)²).
double skew_error(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R) {
  if (R.skew == 0) return 0;
  const double D = sep.dist - R.skew;
  if (!(D > 0)) return std::numeric_limits<double>::infinity();
  return area_S / (kPi * D * D) * 4 * (R.h1 + R.h2) * R.skew / area_R;
}

}  // namespace

BoundedOrder bounded_order(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R,
                           double target, int q_max) {
  BoundedOrder b;
  if (!R.ok) return b;
  q_max = std::min(q_max, kQ);
  const double skew = skew_error(R, sep, area_S, area_R);
  const double half = (target - skew) / 2;
  if (!(half > 0)) return b;
  int q[2] = {0, 0};
  double e[2] = {0, 0};
  for (int k = 0; k < 2; ++k) {
    const DirectionRows rows(R, sep, area_S, area_R, k);
    if (!rows.grown && !rows.plane) return b;
    for (int n = 1; n <= q_max; ++n) {
      e[k] = rows.at(n);
      if (e[k] <= half) { q[k] = n; break; }
    }
    if (q[k] == 0) return b;
  }
  b.q1 = q[0];
  b.q2 = q[1];
  b.bound = e[0] + e[1] + skew;
  return b;
}

namespace {

/// five_point_bound from the tensor part (inlined into choose_bounded_many).
inline double five_point_from(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R,
                              double tensor) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  if (!R.ok || !(area_R > 0) || !(tensor < inf)) return inf;
  const double D = sep.dist, P = std::min(sep.plane[0], sep.plane[1]);
  const double Dc = D - R.corner_shift;
  if (!(Dc > 0)) return inf;
  // min(11664 / D⁶, 2916 / P⁶) × (2/9) = 1 / max(D⁶ / 2592, P⁶ / 648) (P ≤ 0 leaves the D form).
  const double D3 = D * D * D, P3 = std::max(P, 0.0) * std::max(P, 0.0) * std::max(P, 0.0);
  const double inv6 = 1 / std::max(D3 * D3 * (1.0 / 2592), P3 * P3 * (1.0 / 648)) * (1 + 8 * kUnitRoundoff);
  const double scale = R.jac / area_R * area_S / kPi;
  const double mixed = scale * (R.h1 * R.h1 * R.h2 * R.h2) * inv6;
  const double shift = scale * 8.0 / (Dc * Dc * Dc) * R.corner_shift;  // (4/3)·6
  return (tensor + mixed + shift) * (1 + 16 * kUnitRoundoff);
}

}  // namespace

double five_point_bound(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R,
                        double tensor) {
  return five_point_from(R, sep, area_S, area_R, tensor);
}

double five_point_bound(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R) {
  if (!R.ok || !(area_R > 0)) return std::numeric_limits<double>::infinity();
  const double tensor = direction_bound(R, sep, area_S, area_R, 0, 2) + direction_bound(R, sep, area_S, area_R, 1, 2) +
                        skew_error(R, sep, area_S, area_R);
  return five_point_bound(R, sep, area_S, area_R, tensor);
}

void affine_rule(const AffineCell& R, int q1, int q2, std::vector<Vec3>& pts, std::vector<double>& w) {
  const double* t1 = nullptr; const double* w1 = nullptr;
  const double* t2 = nullptr; const double* w2 = nullptr;
  gauss01(q1, t1, w1);
  gauss01(q2, t2, w2);
  for (int a = 0; a < q1; ++a)
    for (int b = 0; b < q2; ++b) {
      pts.push_back(affine_point(R, t1[a], t2[b]));
      w.push_back(4 * w1[a] * w2[b] * R.jac);
    }
}

double centroid_estimate(const AffineCell& R, const Vec3& nR, const Vec3& cS, const Vec3& nS, double area_S) {
  const Vec3 d = cS - R.c;
  const double r2 = dot(d, d);
  if (!(r2 > 0)) return 0;
  return area_S * std::max(0.0, dot(nR, d)) * std::max(0.0, -dot(nS, d)) / (kPi * r2 * r2);
}

BoundedOrder choose_bounded(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R,
                            double F_est, const FormFactorOptions& o) {
  return bounded_order(R, sep, area_S, area_R, std::max(o.tolerance * F_est, absolute_floor(o)),
                       tol::kAreaFFBoundMaxOrder);
}

BoundedOrder choose_bounded(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R,
                            const Vec3& nR, const Vec3& cS, const Vec3& nS, const FormFactorOptions& o) {
  const bool relative_matters = sep.dist > 0 && o.tolerance * area_S / (kPi * sep.dist * sep.dist) > absolute_floor(o);
  return choose_bounded(R, sep, area_S, area_R, relative_matters ? centroid_estimate(R, nR, cS, nS, area_S) : 0.0, o);
}

void choose_bounded_many(std::span<const BoundedCandidate> cand, const AffineCell* affine, const double* area_R,
                         const double* nx, const double* ny, const double* nz, const Vec3& cS, double rS,
                         const Vec3& nS, double area_S, double margin, const FormFactorOptions& o,
                         std::vector<BoundedReceiver>& bounded, std::vector<std::uint32_t>& rest) {
  const double floor = absolute_floor(o);
  for (const auto& c : cand) {
    const AffineCell& A = affine[c.j];
    const auto sep = pair_separation(A, nS, cS, rS, c.smin, c.rmin, margin);
    // choose_bounded's, with the target kept for the five-point rule's check.
    const bool relative_matters = sep.dist > 0 && o.tolerance * area_S / (kPi * sep.dist * sep.dist) > floor;
    const double F_est = relative_matters ? centroid_estimate(A, Vec3{nx[c.j], ny[c.j], nz[c.j]}, cS, nS, area_S) : 0.0;
    const double target = std::max(o.tolerance * F_est, floor);
    auto b = bounded_order(A, sep, area_S, area_R[c.j], target, tol::kAreaFFBoundMaxOrder);
    if (b.q1 == 2 && b.q2 == 2) {  // b.bound: the 2 × 2 tensor bound with the skew's share
      const double b5 = five_point_from(A, sep, area_S, area_R[c.j], b.bound);
      if (b5 <= target) {
        b.five = true;
        b.bound = b5;
      }
    }
    if (b.q1 > 0) bounded.push_back({c.j, b});
    else rest.push_back(c.j);
  }
}

bool bounded_accepts(const BoundedOrder& b, double I, double area_R, const FormFactorOptions& o) {
  return b.q1 > 0 && b.bound <= std::max(o.tolerance * std::fabs(I / area_R), absolute_floor(o));
}

PairFormFactor bounded_result(const BoundedOrder& b, double I, double round, double area_R) {
  PairFormFactor r;
  const double sum_rounding = gamma_n(4.0 * b.q1 * b.q2 + 8) * std::fabs(I);
  r.F = std::min(1.0, I / area_R);
  r.error_estimate = b.bound + (round + sum_rounding) / area_R;
  r.method.order = std::max(b.q1, b.q2);
  r.method.depth = 0;
  r.method.evaluations = static_cast<std::uint64_t>(b.q1) * static_cast<std::uint64_t>(b.q2);
  return r;
}

}  // namespace cellrad::solver::detail
