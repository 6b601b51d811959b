// The solver kernels for the avx512 path (8 lanes); compile flags in solver/CMakeLists.txt.
#define CELLRAD_KERNEL_PATH avx512
#define CELLRAD_KERNEL_WIDTH 8
#include "point_kernel.h"
#include "facing_kernel.h"

namespace cellrad::solver::kernel::avx512 {
extern const Entry kEntry;
constinit const Entry kEntry{Path::avx512, "avx512", W, form_factors, form_factors_bounded, classify_receivers,
                             classify_patch_pairs};
}  // namespace cellrad::solver::kernel::avx512
