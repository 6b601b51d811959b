#pragma once
// Golden view factors and the polygon helper shared by the view-factor tests and
// bench/viewfactor_ladder.cpp: the catalog formulas (Howell C-11, C-14) in long double, and a
// convex planar polygon with its Newell normal and area as a solver::PatchRef.
#include <cellrad/solver/area_form_factor.h>
#include <cellrad/solver/form_factor.h>

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <vector>

namespace cellrad::testing {

using ld = long double;
inline constexpr ld piL = 3.141592653589793238462643383279502884L;

/// Howell C-11: directly opposed parallel rectangles a×b at distance c.
inline double catalog_parallel(ld a, ld b, ld c) {
  const ld X = a / c, Y = b / c;
  const ld sx = std::sqrt(1 + X * X), sy = std::sqrt(1 + Y * Y);
  const ld t = std::log(std::sqrt((1 + X * X) * (1 + Y * Y) / (1 + X * X + Y * Y))) + X * sy * std::atan(X / sy) +
               Y * sx * std::atan(Y / sx) - X * std::atan(X) - Y * std::atan(Y);
  return static_cast<double>(2 / (piL * X * Y) * t);
}

/// Howell C-14: from a rectangle of width w to a perpendicular one of height h, common edge l.
inline double catalog_perpendicular(ld l, ld w, ld h) {
  const ld H = h / l, W = w / l, H2 = H * H, W2 = W * W, S = std::sqrt(H2 + W2);
  const ld a = (1 + W2) * (1 + H2) / (1 + W2 + H2);
  const ld b = W2 * (1 + W2 + H2) / ((1 + W2) * (W2 + H2));
  const ld c = H2 * (1 + H2 + W2) / ((1 + H2) * (H2 + W2));
  const ld t = W * std::atan(1 / W) + H * std::atan(1 / H) - S * std::atan(1 / S) +
               (std::log(a) + W2 * std::log(b) + H2 * std::log(c)) / 4;
  return static_cast<double>(t / (piL * W));
}

/// A convex planar polygon with its Newell normal and area.
struct Poly {
  std::vector<double> x, y, z;
  Vec3 n;
  double area = 0;
  std::uint32_t id = 0;
  Poly(std::initializer_list<Vec3> pts, std::uint32_t id_ = 0) : Poly(std::vector<Vec3>(pts), id_) {}
  Poly(const std::vector<Vec3>& pts, std::uint32_t id_) : id(id_) {
    for (const auto& p : pts) { x.push_back(p.x); y.push_back(p.y); z.push_back(p.z); }
    Vec3 N;
    for (std::size_t k = 1; k + 1 < pts.size(); ++k) N += cross(pts[k] - pts[0], pts[k + 1] - pts[0]);
    area = 0.5 * length(N);
    n = N / length(N);
  }
  [[nodiscard]] solver::PolygonView view() const { return {x.data(), y.data(), z.data(), x.size()}; }
  [[nodiscard]] solver::PatchRef ref() const { return {view(), n, area, id}; }
};

}  // namespace cellrad::testing
