// The point-to-polygon kernel, four receivers per call: AVX2 + FMA (compiled with -mavx2 -mfma).
#include <immintrin.h>
#include <sleef.h>

#include "form_factor_kernel.h"

namespace cellrad::solver::detail {
namespace {
struct Avx2 {
  typedef double V __attribute__((vector_size(32)));
  static V sqrt(V x) { return V(_mm256_sqrt_pd(__m256d(x))); }
  static V atan2(V y, V x) { return V(Sleef_atan2d4_u35avx2(__m256d(y), __m256d(x))); }
};
}  // namespace

void point_to_polygon_x4_avx2(const double* px, const double* py, const double* pz, const double* nx,
                              const double* ny, const double* nz, const PolygonView& poly, double* out) {
  point_to_polygon_lanes<Avx2>(px, py, pz, nx, ny, nz, poly, out);
}

}  // namespace cellrad::solver::detail
