// The solver kernels for the avx512 path: 8 lanes (-mavx512f).
#define CELLRAD_KERNEL_PATH avx512
#define CELLRAD_KERNEL_WIDTH 8
#include "path.h"
