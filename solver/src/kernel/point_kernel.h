#pragma once
// Internal: the point-to-polygon kernel over W receivers at once, written once over GCC vector
// types of W = CELLRAD_KERNEL_WIDTH doubles. Included once by each path_<name>.cpp through
// path.h; that file defines CELLRAD_KERNEL_WIDTH and CELLRAD_KERNEL_PATH (= <name>) and is
// compiled with the path's -m flags, so the code lands in kernel::<name>.
//
// F from points p (unit normals n) to a polygon in front of all their tangent planes:
//   F = -1/(2π) Σ_k γ_k n·ĉ_k,  c_k = (v_k − p) × e_k,  e_k = v_{k+1} − v_k,  γ_k = atan2(|c_k|, R_k·R_{k+1}).
// c_k from the edge e_k rather than R_{k+1}: its rounding error is ε|R||e| rather than ε|R|², which
// keeps a small polygon seen from far away accurate. γ is our own polynomial atan, not libm's:
// every lane runs the same IEEE operations in the same order at every width, and no multiply-add
// is fused (-ffp-contract=off), so every path gives the same bits.
#include <cellrad/solver/tolerances.h>
#include <cellrad/solver/form_factor.h>

#include "dispatch.h"

#include <immintrin.h>

#include <cstddef>
#include <cstring>
#include <numbers>

#if !defined(CELLRAD_KERNEL_WIDTH) || !defined(CELLRAD_KERNEL_PATH)
#error "define CELLRAD_KERNEL_WIDTH (lanes) and CELLRAD_KERNEL_PATH (namespace) before including point_kernel.h"
#endif

namespace cellrad::solver::kernel::CELLRAD_KERNEL_PATH {
namespace {

constexpr std::size_t W = CELLRAD_KERNEL_WIDTH;
typedef double V __attribute__((vector_size(8 * CELLRAD_KERNEL_WIDTH)));

constexpr double kPi = std::numbers::pi;
// atan(u) = u + u·s·P(s), s = u², |u| <= tan(π/8): Chebyshev interpolant of degree 10 in s,
// computed in 50-digit arithmetic (mpmath); relative error 5e-18 before rounding. Tested
// against std::atan2 in tests/solver/test_viewfactors.cpp and tests/solver/test_kernel_paths.cpp.
constexpr double kAtanP[11] = {
    -0.3333333333333333016,   0.19999999999995520678, -0.14285714284666542922,
    0.11111111015256361727,   -0.090909045781239018905, 0.076921831908260865637,
    -0.066645114473819480001, 0.058581489128022098816, -0.050854497379402598613,
    0.039231658295587191303,  -0.019176887119062258989};
constexpr double kTanPi8 = 0.41421356237309504880;
// (kEdgeSineMin)²: the edge-line test on squared lengths, no square roots.
constexpr double kEdgeSine2 = tol::kEdgeSineMin * tol::kEdgeSineMin;

inline V vsqrt(V x) {
#if CELLRAD_KERNEL_WIDTH == 8
  return (V)_mm512_maskz_sqrt_pd(0xFF, (__m512d)x);  // maskz: _mm512_sqrt_pd warns -Wmaybe-uninitialized (GCC 12)
#elif CELLRAD_KERNEL_WIDTH == 4
  return (V)_mm256_sqrt_pd((__m256d)x);
#elif CELLRAD_KERNEL_WIDTH == 2
  return (V)_mm_sqrt_pd((__m128d)x);
#else
  V r;
  r[0] = __builtin_sqrt(x[0]);
  return r;
#endif
}

inline V load(const double* p) {
  V v;
  std::memcpy(&v, p, sizeof(V));
  return v;
}

/// W receivers from index 0 of the given arrays. kCompensated: Neumaier's sum over the edges
/// (polygons with many corners add many terms of both signs); kBound: also Σ|term|/(2π) to F_abs.
template <bool kCompensated, bool kBound>
__attribute__((always_inline)) inline void lanes(const PolygonView& s, const double* px, const double* py,
                                                 const double* pz, const double* qx, const double* qy,
                                                 const double* qz, double* K, double* Kabs) {
  const V x = load(px), y = load(py), z = load(pz), nx = load(qx), ny = load(qy), nz = load(qz);
  const V zero = x - x;
  V sum = zero, comp = zero, asum = zero;
  V ax = s.x[0] - x, ay = s.y[0] - y, az = s.z[0] - z;
  V aa = ax * ax + ay * ay + az * az;
  const V ax0 = ax, ay0 = ay, az0 = az, aa0 = aa;
  for (std::size_t k = 0; k < s.count; ++k) {
    const std::size_t k1 = k + 1 < s.count ? k + 1 : 0;
    V bx, by, bz, bb;
    if (k1 != 0) {
      bx = s.x[k1] - x; by = s.y[k1] - y; bz = s.z[k1] - z;
      bb = bx * bx + by * by + bz * bz;
    } else {
      bx = ax0; by = ay0; bz = az0; bb = aa0;
    }
    const double ex = s.x[k1] - s.x[k], ey = s.y[k1] - s.y[k], ez = s.z[k1] - s.z[k];
    const V cx = ay * ez - az * ey, cy = az * ex - ax * ez, cz = ax * ey - ay * ex;
    const V Y2 = cx * cx + cy * cy + cz * cz;
    // Point on (or within rounding of) the edge's line: the term's direction is undefined and its
    // weight vanishes, so it is dropped.
    const auto keep = Y2 > kEdgeSine2 * (aa * bb);
    const V Y = vsqrt(Y2);
    const V X = ax * bx + ay * by + az * bz;
    // γ = atan2(Y, X), Y >= 0: fold to [0, π/4] ∪ reduce about π/4, polynomial, unfold.
    const V aX = X < 0 ? -X : X;
    const auto swap = Y > aX;
    const V p = swap ? aX : Y, q = swap ? Y : aX;
    const auto red = p > kTanPi8 * q;
    // One division serves both quotients: u = num/den and n·c/Y, through 1/(den·Y).
    const V num = red ? p - q : p, den = red ? p + q : q;
    const V inv = 1.0 / (den * Y);
    const V u = num * Y * inv;
    const V s2 = u * u;
    // Estrin's scheme: depth 6 instead of Horner's 20, the loop is latency-bound otherwise.
    const V s4 = s2 * s2, s8 = s4 * s4;
    const V p01 = kAtanP[0] + kAtanP[1] * s2, p23 = kAtanP[2] + kAtanP[3] * s2, p45 = kAtanP[4] + kAtanP[5] * s2,
            p67 = kAtanP[6] + kAtanP[7] * s2, p89 = kAtanP[8] + kAtanP[9] * s2;
    const V P = (p01 + s4 * p23) + s8 * ((p45 + s4 * p67) + s8 * (p89 + s4 * kAtanP[10]));
    V g = u + u * (s2 * P);
    g = red ? g + kPi / 4 : g;
    g = swap ? kPi / 2 - g : g;
    g = X < 0 ? kPi - g : g;
    const V nc = nx * cx + ny * cy + nz * cz;
    const V term = keep ? g * (nc * den * inv) : zero;
    if constexpr (kCompensated) {
      const V t = sum + term;
      const V as = sum < 0 ? -sum : sum;
      const V at = term < 0 ? -term : term;
      comp += as >= at ? (sum - t) + term : (term - t) + sum;
      sum = t;
    } else {
      sum += term;
    }
    if constexpr (kBound) asum += term < 0 ? -term : term;
    ax = bx; ay = by; az = bz; aa = bb;
  }
  V F = -(sum + comp) / (2 * kPi);
  F = F > 0 ? (F < 1 ? F : zero + 1) : zero;
  std::memcpy(K, &F, sizeof(V));
  if constexpr (kBound) {
    const V A = asum / (2 * kPi);
    std::memcpy(Kabs, &A, sizeof(V));
  }
}

/// All receivers, W at a time; the tail padded with copies of the last receiver (the same lanes,
/// the same bits).
template <bool kCompensated, bool kBound>
__attribute__((always_inline)) inline void run(const PolygonView& s, const PointsView& b, double* K, double* Kabs) {
  const std::size_t n = b.count;
  std::size_t i = 0;
  for (; i + W <= n; i += W)
    lanes<kCompensated, kBound>(s, b.x + i, b.y + i, b.z + i, b.nx + i, b.ny + i, b.nz + i, K + i,
                                kBound ? Kabs + i : nullptr);
  if (i < n) {
    double t[6][W], k[W], a[W];
    const double* src[6] = {b.x, b.y, b.z, b.nx, b.ny, b.nz};
    for (int c = 0; c < 6; ++c)
      for (std::size_t l = 0; l < W; ++l) t[c][l] = src[c][i + l < n ? i + l : n - 1];
    lanes<kCompensated, kBound>(s, t[0], t[1], t[2], t[3], t[4], t[5], k, a);
    for (std::size_t l = 0; i + l < n; ++l) {
      K[i + l] = k[l];
      if constexpr (kBound) Kabs[i + l] = a[l];
    }
  }
}

void form_factors(const PolygonView& poly, const PointsView& r, double* F) {
  if (poly.count < 3) {
    for (std::size_t k = 0; k < r.count; ++k) F[k] = 0;
    return;
  }
  run<false, false>(poly, r, F, nullptr);
}

void form_factors_bounded(const PolygonView& poly, const PointsView& r, double* F, double* F_abs) {
  if (poly.count < 3) {
    for (std::size_t k = 0; k < r.count; ++k) F[k] = F_abs[k] = 0;
    return;
  }
  if (poly.count > kPlainSumCorners) run<true, true>(poly, r, F, F_abs);
  else run<false, true>(poly, r, F, F_abs);
}

}  // namespace
}  // namespace cellrad::solver::kernel::CELLRAD_KERNEL_PATH
