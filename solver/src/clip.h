#pragma once
// Internal: the one Sutherland–Hodgman clip of a convex polygon to the front half-space of a
// plane, used by the scalar point kernel (form_factor.cpp: the plane of the receiving point) and
// the pair cubature (pair_form_factor.cpp: each patch against the other's plane).
#include <cellrad/core/vec3.h>

#include <cstddef>
#include <vector>

namespace cellrad::solver::detail {

enum class Clip : int {
  nothing = 0,  // no corner strictly in front: nothing to integrate
  whole = 1,    // no corner strictly behind: out = the polygon
  clipped = 2,  // some corner behind: out = the part in front
};

/// Which of the three cases clip_front has, from the signed distances alone (no copy).
inline Clip clip_case(const double* sd, std::size_t n, double eps) {
  bool front = false, back = false;
  for (std::size_t k = 0; k < n; ++k) {
    front = front || sd[k] > eps;
    back = back || sd[k] < -eps;
  }
  return !front ? Clip::nothing : (back ? Clip::clipped : Clip::whole);
}

/// The part in front for the Clip::clipped case: m corners to out (at most 2n).
inline std::size_t clip_crossing(const Vec3* P, const double* sd, std::size_t n, double eps, Vec3* out) {
  auto side = [&](std::size_t k) { return sd[k] > eps ? 1 : (sd[k] < -eps ? -1 : 0); };
  std::size_t m = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t kp = k == 0 ? n - 1 : k - 1;
    const int cp = side(kp), cc = side(k);
    if (cp * cc < 0) {
      const double t = sd[kp] / (sd[kp] - sd[k]);  // in (0, 1): the edge crosses the plane
      out[m++] = P[kp] + (P[k] - P[kp]) * t;
    }
    if (cc >= 0) out[m++] = P[k];
  }
  return m;
}

/// Clips the polygon P (n corners, signed distances sd[k] to the plane, positive in front) to the
/// closed front half-space. A corner within eps of the plane (|sd| <= eps) counts as on it: kept,
/// never moved. A crossing edge contributes the point where it meets the plane,
/// P_prev + (P_cur − P_prev)·sd_prev/(sd_prev − sd_cur). Writes m corners to out, at most 2n (n + 1
/// for a convex polygon; a non-convex one can cross at every edge).
inline Clip clip_front(const Vec3* P, const double* sd, std::size_t n, double eps, Vec3* out, std::size_t& m) {
  const Clip c = clip_case(sd, n, eps);
  m = 0;
  if (c == Clip::whole)
    for (; m < n; ++m) out[m] = P[m];
  else if (c == Clip::clipped)
    m = clip_crossing(P, sd, n, eps, out);
  return c;
}

/// clip_front against the plane n·x = d with sd_k = n·P_k − d, into a vector (sd is scratch);
/// sd_min: the smallest signed distance.
Clip clip_to_plane(const Vec3* P, std::size_t n, const Vec3& nrm, double d, double eps, std::vector<Vec3>& out,
                   std::vector<double>& sd, double& sd_min);

}  // namespace cellrad::solver::detail
