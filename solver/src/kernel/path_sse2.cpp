// The solver kernels for the sse2 path (2 lanes); compile flags in solver/CMakeLists.txt.
#define CELLRAD_KERNEL_PATH sse2
#define CELLRAD_KERNEL_WIDTH 2
#include "point_kernel.h"
#include "facing_kernel.h"

namespace cellrad::solver::kernel::sse2 {
extern const Entry kEntry;
constinit const Entry kEntry{Path::sse2, "sse2", W, form_factors, form_factors_bounded, classify_receivers,
                             classify_patch_pairs};
}  // namespace cellrad::solver::kernel::sse2
