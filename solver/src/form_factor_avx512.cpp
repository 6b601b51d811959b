// The point-to-polygon kernel, eight receivers per call: AVX-512F (compiled with -mavx512f).
#include <immintrin.h>
#include <sleef.h>

#include "form_factor_kernel.h"

namespace cellrad::solver::detail {
namespace {
struct Avx512 {
  typedef double V __attribute__((vector_size(64)));
  static V sqrt(V x) { return V(_mm512_maskz_sqrt_pd(0xFF, __m512d(x))); }  // maskz: no "undefined" source
  static V atan2(V y, V x) { return V(Sleef_atan2d8_u35avx512f(__m512d(y), __m512d(x))); }
};
}  // namespace

void point_to_polygon_x8_avx512(const double* px, const double* py, const double* pz, const double* nx,
                                const double* ny, const double* nz, const PolygonView& poly, double* out) {
  point_to_polygon_lanes<Avx512>(px, py, pz, nx, ny, nz, poly, out);
}

}  // namespace cellrad::solver::detail
