#pragma once
// Internal: one CPU path's translation unit. A path_<name>.cpp defines CELLRAD_KERNEL_PATH (= <name>,
// the namespace) and CELLRAD_KERNEL_WIDTH (lanes), includes this header, and is compiled with that
// path's -m flags (solver/CMakeLists.txt); the result is kernel::<name>::kEntry for dispatch.cpp.
#include "point_kernel.h"
#include "facing_kernel.h"

#define CELLRAD_KERNEL_NAME_(x) #x
#define CELLRAD_KERNEL_NAME(x) CELLRAD_KERNEL_NAME_(x)

namespace cellrad::solver::kernel::CELLRAD_KERNEL_PATH {
extern const Entry kEntry;
constinit const Entry kEntry{Path::CELLRAD_KERNEL_PATH, CELLRAD_KERNEL_NAME(CELLRAD_KERNEL_PATH), W, form_factors,
                             form_factors_bounded, classify_receivers, classify_patch_pairs};
}  // namespace cellrad::solver::kernel::CELLRAD_KERNEL_PATH
