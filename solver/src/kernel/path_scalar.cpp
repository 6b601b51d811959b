// The solver kernels for the scalar path (1 lane); compile flags in solver/CMakeLists.txt.
#define CELLRAD_KERNEL_PATH scalar
#define CELLRAD_KERNEL_WIDTH 1
#include "point_kernel.h"
#include "facing_kernel.h"

namespace cellrad::solver::kernel::scalar {
extern const Entry kEntry;
constinit const Entry kEntry{Path::scalar, "scalar", W, form_factors, form_factors_bounded, classify_receivers,
                             classify_patch_pairs};
}  // namespace cellrad::solver::kernel::scalar
