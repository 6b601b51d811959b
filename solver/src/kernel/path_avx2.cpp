// The solver kernels for the avx2 path (4 lanes); compile flags in solver/CMakeLists.txt.
#define CELLRAD_KERNEL_PATH avx2
#define CELLRAD_KERNEL_WIDTH 4
#include "point_kernel.h"
#include "facing_kernel.h"

namespace cellrad::solver::kernel::avx2 {
extern const Entry kEntry;
constinit const Entry kEntry{Path::avx2, "avx2", W, form_factors, form_factors_bounded, classify_receivers,
                             classify_patch_pairs};
}  // namespace cellrad::solver::kernel::avx2
