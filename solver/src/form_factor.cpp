#include <cellrad/meshing/tolerances.h>
#include <cellrad/solver/form_factor.h>

#include "kernel/dispatch.h"

#include <cmath>
#include <numbers>
#include <vector>

namespace cellrad::solver {
namespace {

// Small polygons clip on the stack; large ones (input faces kept whole) fall back to the heap.
constexpr std::size_t kStackCorners = 64;

/// Sutherland–Hodgman clip of the polygon to dot(n, x − p) >= 0, corners relative to p.
/// Writes at most 2·count corners to `out` (count + 1 for a convex polygon; a non-convex one can
/// cross the plane at every edge); returns how many. `clipped` says whether any corner was cut.
std::size_t clip_front(const Vec3& p, const Vec3& n, const PolygonView& poly, Vec3* out, bool& clipped) {
  std::size_t m = 0;
  const std::size_t c = poly.count;
  clipped = false;
  // A polygon with no corner strictly in front is behind or in the element's plane: F = 0
  // (the contour formula would give ±1 for a coplanar polygon around the point).
  bool any_front = false;
  for (std::size_t k = 0; k < c && !any_front; ++k)
    any_front = dot(n, Vec3{poly.x[k] - p.x, poly.y[k] - p.y, poly.z[k] - p.z}) > 0;
  if (!any_front) return 0;
  Vec3 prev{poly.x[c - 1] - p.x, poly.y[c - 1] - p.y, poly.z[c - 1] - p.z};
  double dprev = dot(n, prev);
  for (std::size_t k = 0; k < c; ++k) {
    const Vec3 cur{poly.x[k] - p.x, poly.y[k] - p.y, poly.z[k] - p.z};
    const double dcur = dot(n, cur);
    if ((dprev > 0 && dcur < 0) || (dprev < 0 && dcur > 0)) {
      const double t = dprev / (dprev - dcur);  // in (0, 1): the edge crosses the plane
      out[m++] = prev + (cur - prev) * t;
      clipped = true;
    }
    if (dcur >= 0) out[m++] = cur;
    else clipped = true;
    prev = cur;
    dprev = dcur;
  }
  return m;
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
  if (2 * poly.count <= kStackCorners) {
    Vec3 buf[kStackCorners];
    const std::size_t m = clip_front(p, n, poly, buf, clipped);
    return f(buf, m, clipped);
  }
  std::vector<Vec3> buf(2 * poly.count);
  const std::size_t m = clip_front(p, n, poly, buf.data(), clipped);
  return f(buf.data(), m, clipped);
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
