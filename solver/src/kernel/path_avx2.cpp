// The solver kernels for the avx2 path: 4 lanes (-mavx2, no -mfma).
#define CELLRAD_KERNEL_PATH avx2
#define CELLRAD_KERNEL_WIDTH 4
#include "path.h"
