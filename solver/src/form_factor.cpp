#include <cellrad/solver/tolerances.h>
#include <cellrad/solver/form_factor.h>

#include "clip.h"
#include "kernel/dispatch.h"

#include <cmath>
#include <numbers>
#include <vector>

namespace cellrad::solver {
namespace {

// Small polygons clip on the stack; large ones (input faces kept whole) fall back to the heap.
constexpr std::size_t kStackCorners = 64;

/// The polygon's corners relative to p (into rel) clipped to dot(n, x − p) >= 0 (corners on the
/// plane kept): clip_front with eps = 0. The part in front is rel itself when nothing was cut, else
/// written to `out` (at most 2·count corners); returns it and its corner count m (0: nothing
/// strictly in front, F = 0: the contour formula would give ±1 for a coplanar polygon around the
/// point). `clipped` says whether any corner was cut.
const Vec3* clip_relative(const Vec3& p, const Vec3& n, const PolygonView& poly, Vec3* rel, double* sd, Vec3* out,
                          std::size_t& m, bool& clipped) {
  for (std::size_t k = 0; k < poly.count; ++k) {
    rel[k] = {poly.x[k] - p.x, poly.y[k] - p.y, poly.z[k] - p.z};
    sd[k] = dot(n, rel[k]);
  }
  const detail::Clip c = detail::clip_case(sd, poly.count, 0.0);
  clipped = c == detail::Clip::clipped;
  m = c == detail::Clip::nothing ? 0 : poly.count;
  if (!clipped) return rel;
  m = detail::clip_crossing(rel, sd, poly.count, 0.0, out);
  return out;
}

/// Σ_k γ_k n·(R_k × R_{k+1}) / |R_k × R_{k+1}| with Neumaier's compensated sum (polygons with
/// many corners sum many terms of both signs). R_k × R_{k+1} is computed as R_k × E_k with the
/// edge vector E_k = v_{k+1} − v_k taken from the original corners when the polygon was not
/// clipped: its rounding error is then ε|R_k||E_k| instead of ε|R_k||R_{k+1}|, which keeps a
/// small polygon seen from far away (|E| ≪ |R|) accurate.
double sum_edges(const Vec3& n, const Vec3* R, std::size_t m, const PolygonView* original) {
  double s = 0, comp = 0;
  for (std::size_t k = 0; k < m; ++k) {
    const std::size_t k1 = k + 1 == m ? 0 : k + 1;
    const Vec3& a = R[k];
    const Vec3& b = R[k1];
    const Vec3 e = original ? Vec3{original->x[k1] - original->x[k], original->y[k1] - original->y[k],
                                   original->z[k1] - original->z[k]}
                            : b - a;
    const Vec3 c = cross(a, e);
    const double cl = length(c);
    // Point on (or within rounding of) the edge's line: the term's direction is undefined and
    // its weight γ_k·|sin| vanishes, so the term is 0 — never 0/0.
    if (!(cl > tol::kEdgeSineMin * length(a) * length(b))) continue;
    const double term = std::atan2(cl, dot(a, b)) * (dot(n, c) / cl);
    const double t = s + term;
    comp += std::fabs(s) >= std::fabs(term) ? (s - t) + term : (term - t) + s;
    s = t;
  }
  return s + comp;
}

template <class F>
auto with_clipped(const Vec3& p, const Vec3& n, const PolygonView& poly, F&& f) {
  bool clipped = false;
  std::size_t m = 0;
  if (2 * poly.count <= kStackCorners) {
    // Raw storage, not Vec3[]: zero-initialising the stack corners on every call cost ~40 % of this
    // path (bench_kernels BM_FormFactor/scalar: 5.5 M/s with one Vec3[64], 7.6 M/s without).
    alignas(Vec3) unsigned char rel[kStackCorners / 2 * sizeof(Vec3)], buf[kStackCorners * sizeof(Vec3)];
    double sd[kStackCorners / 2];
    const Vec3* R = clip_relative(p, n, poly, reinterpret_cast<Vec3*>(rel), sd, reinterpret_cast<Vec3*>(buf), m,
                                  clipped);
    return f(R, m, clipped);
  }
  std::vector<Vec3> rel(poly.count), buf(2 * poly.count);
  std::vector<double> sd(poly.count);
  const Vec3* R = clip_relative(p, n, poly, rel.data(), sd.data(), buf.data(), m, clipped);
  return f(R, m, clipped);
}

}  // namespace

double point_to_polygon(const Vec3& p, const Vec3& n, const PolygonView& poly) {
  if (poly.count < 3) return 0.0;
  return with_clipped(p, n, poly, [&](const Vec3* R, std::size_t m, bool clipped) {
    if (m < 3) return 0.0;
    const double F = -sum_edges(n, R, m, clipped ? nullptr : &poly) / (2.0 * std::numbers::pi);
    // Negative only when the polygon is seen from behind (or by rounding when it lies in the
    // element's plane, where the true value is 0); above 1 only by rounding (the clipped polygon
    // fills at most the whole hemisphere).
    return F > 0 ? (F < 1 ? F : 1.0) : 0.0;
  });
}

void point_to_polygon_unclipped(const PolygonView& poly, const PointsView& r, double* out) {
  kernel::active().form_factors(poly, r, out);
}

bool clipped_centroid(const Vec3& p, const Vec3& n, const PolygonView& poly, Vec3& out) {
  if (poly.count < 3) return false;
  return with_clipped(p, n, poly, [&](const Vec3* R, std::size_t m, bool) {
    if (m < 3) return false;
    Vec3 C;
    double w = 0;
    for (std::size_t k = 1; k + 1 < m; ++k) {
      const double a = length(cross(R[k] - R[0], R[k + 1] - R[0]));
      C += (R[0] + R[k] + R[k + 1]) * (a / 3.0);
      w += a;
    }
    if (!(w > 0)) return false;
    out = p + C / w;
    return true;
  });
}

}  // namespace cellrad::solver
