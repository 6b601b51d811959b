// The point-to-polygon kernel over four receivers at once (AVX2 + FMA, SLEEF's atan2 with a
// documented 3.5-ulp error bound, Sleef_atan2d4_u35avx2: measured faster than the 1-ulp one, and
// 3.5 ulp of an angle is far below the form factor's own rounding over four edge terms). Compiled with -mavx2 -mfma; only called after a runtime check.
#include <cellrad/meshing/tolerances.h>
#include <cellrad/solver/form_factor.h>

#include <immintrin.h>
#include <sleef.h>

#include <numbers>

namespace cellrad::solver::detail {

void point_to_polygon_x4_avx2(const double* px, const double* py, const double* pz, const double* nx,
                              const double* ny, const double* nz, const PolygonView& poly, double* out) {
  const __m256d Px = _mm256_loadu_pd(px), Py = _mm256_loadu_pd(py), Pz = _mm256_loadu_pd(pz);
  const __m256d Nx = _mm256_loadu_pd(nx), Ny = _mm256_loadu_pd(ny), Nz = _mm256_loadu_pd(nz);
  const __m256d eps2 = _mm256_set1_pd(tol::kEdgeSineMin * tol::kEdgeSineMin), zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0);
  auto sq = [](__m256d x, __m256d y, __m256d z) {
    return _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(x, x), _mm256_mul_pd(y, y)), _mm256_mul_pd(z, z));
  };
  __m256d ax = _mm256_sub_pd(_mm256_set1_pd(poly.x[0]), Px);
  __m256d ay = _mm256_sub_pd(_mm256_set1_pd(poly.y[0]), Py);
  __m256d az = _mm256_sub_pd(_mm256_set1_pd(poly.z[0]), Pz);
  __m256d la2 = sq(ax, ay, az);
  __m256d sum = zero;
  for (std::size_t k = 0; k < poly.count; ++k) {
    const std::size_t k1 = k + 1 == poly.count ? 0 : k + 1;
    const __m256d bx = _mm256_sub_pd(_mm256_set1_pd(poly.x[k1]), Px);
    const __m256d by = _mm256_sub_pd(_mm256_set1_pd(poly.y[k1]), Py);
    const __m256d bz = _mm256_sub_pd(_mm256_set1_pd(poly.z[k1]), Pz);
    const __m256d lb2 = sq(bx, by, bz);
    // R_k × R_{k+1} = R_k × E_k with the edge E_k from the corners themselves (one broadcast
    // per edge): the error is then ε|R||E| rather than ε|R|², as in the scalar path.
    const __m256d ex = _mm256_set1_pd(poly.x[k1] - poly.x[k]);
    const __m256d ey = _mm256_set1_pd(poly.y[k1] - poly.y[k]);
    const __m256d ez = _mm256_set1_pd(poly.z[k1] - poly.z[k]);
    const __m256d cx = _mm256_sub_pd(_mm256_mul_pd(ay, ez), _mm256_mul_pd(az, ey));
    const __m256d cy = _mm256_sub_pd(_mm256_mul_pd(az, ex), _mm256_mul_pd(ax, ez));
    const __m256d cz = _mm256_sub_pd(_mm256_mul_pd(ax, ey), _mm256_mul_pd(ay, ex));
    const __m256d cl2 = sq(cx, cy, cz);
    const __m256d cl = _mm256_sqrt_pd(cl2);
    const __m256d ab = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(ax, bx), _mm256_mul_pd(ay, by)), _mm256_mul_pd(az, bz));
    const __m256d nc = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(Nx, cx), _mm256_mul_pd(Ny, cy)), _mm256_mul_pd(Nz, cz));
    // Point on the edge's line: the term's direction is undefined and its weight vanishes.
    // |c| > eps |a||b| tested squared: one square root per edge instead of three.
    const __m256d valid = _mm256_cmp_pd(cl2, _mm256_mul_pd(_mm256_mul_pd(eps2, la2), lb2), _CMP_GT_OQ);
    const __m256d safe = _mm256_blendv_pd(one, cl, valid);
    const __m256d gamma = Sleef_atan2d4_u35avx2(cl, ab);
    const __m256d term = _mm256_div_pd(_mm256_mul_pd(gamma, nc), safe);
    sum = _mm256_add_pd(sum, _mm256_and_pd(term, valid));
    ax = bx;
    ay = by;
    az = bz;
    la2 = lb2;
  }
  const __m256d F = _mm256_div_pd(sum, _mm256_set1_pd(-2.0 * std::numbers::pi));
  _mm256_storeu_pd(out, _mm256_max_pd(F, zero));
}

}  // namespace cellrad::solver::detail
