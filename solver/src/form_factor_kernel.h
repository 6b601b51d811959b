#pragma once
// Internal: the point-to-polygon kernel over W receivers at once, written once over GCC vector
// types and compiled per instruction set (form_factor_avx2.cpp: 4 lanes, -mavx2 -mfma;
// form_factor_avx512.cpp: 8 lanes, -mavx512f). SLEEF's atan2 with a documented 3.5-ulp bound
// (the u35 variants: measured faster than the 1-ulp ones, and 3.5 ulp of an angle is far below
// the form factor's own rounding over its edge terms). Only called after a runtime CPU check.
#include <cellrad/meshing/tolerances.h>
#include <cellrad/solver/form_factor.h>

#include <cstring>
#include <numbers>

namespace cellrad::solver::detail {
namespace {

/// Ops: using V (the vector type), static V sqrt(V), static V atan2(V y, V x).
template <class Ops>
void point_to_polygon_lanes(const double* px, const double* py, const double* pz, const double* nx, const double* ny,
                            const double* nz, const PolygonView& poly, double* out) {
  using V = typename Ops::V;
  constexpr int W = sizeof(V) / sizeof(double);
  auto load = [](const double* p) {
    V v;
    std::memcpy(&v, p, sizeof(V));
    return v;
  };
  auto set1 = [](double x) {
    V v;
    for (int k = 0; k < W; ++k) v[k] = x;
    return v;
  };
  const V Px = load(px), Py = load(py), Pz = load(pz), Nx = load(nx), Ny = load(ny), Nz = load(nz);
  const V eps2 = set1(tol::kEdgeSineMin * tol::kEdgeSineMin), zero = set1(0.0), one = set1(1.0);
  V ax = set1(poly.x[0]) - Px, ay = set1(poly.y[0]) - Py, az = set1(poly.z[0]) - Pz;
  V la2 = ax * ax + ay * ay + az * az;
  V sum = zero;
  for (std::size_t k = 0; k < poly.count; ++k) {
    const std::size_t k1 = k + 1 == poly.count ? 0 : k + 1;
    const V bx = set1(poly.x[k1]) - Px, by = set1(poly.y[k1]) - Py, bz = set1(poly.z[k1]) - Pz;
    const V lb2 = bx * bx + by * by + bz * bz;
    // R_k × R_{k+1} = R_k × E_k with the edge E_k from the corners themselves (one broadcast
    // per edge): the error is then ε|R||E| rather than ε|R|², as in the scalar path.
    const V ex = set1(poly.x[k1] - poly.x[k]), ey = set1(poly.y[k1] - poly.y[k]), ez = set1(poly.z[k1] - poly.z[k]);
    const V cx = ay * ez - az * ey, cy = az * ex - ax * ez, cz = ax * ey - ay * ex;
    const V cl2 = cx * cx + cy * cy + cz * cz;
    const V cl = Ops::sqrt(cl2);
    const V ab = ax * bx + ay * by + az * bz;
    const V nc = Nx * cx + Ny * cy + Nz * cz;
    // Point on the edge's line: the term's direction is undefined and its weight vanishes.
    // |c| > eps |a||b| tested squared: one square root per edge instead of three.
    const auto valid = cl2 > eps2 * la2 * lb2;
    const V safe = valid ? cl : one;
    const V term = Ops::atan2(cl, ab) * nc / safe;
    sum += valid ? term : zero;
    ax = bx;
    ay = by;
    az = bz;
    la2 = lb2;
  }
  const V F = sum / set1(-2.0 * std::numbers::pi);
  const V clamped = F > zero ? F : zero;
  std::memcpy(out, &clamped, sizeof(V));
}

}  // namespace
}  // namespace cellrad::solver::detail
