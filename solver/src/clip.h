#pragma once
// Internal: the one Sutherland–Hodgman clip of a convex polygon to the front half-space of a
// plane, used by the scalar point kernel (form_factor.cpp: the plane of the receiving point) and
// the pair cubature (pair_form_factor.cpp: each patch against the other's plane).
#include <cellrad/meshing/vec3.h>

#include <cstddef>
#include <vector>

namespace cellrad::solver::detail {

enum class Clip : int {
  nothing = 0,  // no corner strictly in front: nothing to integrate
  whole = 1,    // no corner strictly behind: out = the polygon
  clipped = 2,  // some corner behind: out = the part in front
};

/// Clips the polygon P (n corners, signed distances sd[k] to the plane, positive in front) to the
/// closed front half-space. A corner within eps of the plane (|sd| <= eps) counts as on it: kept,
/// never moved. A crossing edge contributes the point where it meets the plane,
/// P_prev + (P_cur − P_prev)·sd_prev/(sd_prev − sd_cur). Writes m corners to out, at most 2n (n + 1
/// for a convex polygon; a non-convex one can cross at every edge).
Clip clip_front(const Vec3* P, const double* sd, std::size_t n, double eps, Vec3* out, std::size_t& m);

/// clip_front against the plane n·x = d with sd_k = n·P_k − d, into a vector (sd is scratch);
/// sd_min: the smallest signed distance.
Clip clip_to_plane(const Vec3* P, std::size_t n, const Vec3& nrm, double d, double eps, std::vector<Vec3>& out,
                   std::vector<double>& sd, double& sd_min);

}  // namespace cellrad::solver::detail
