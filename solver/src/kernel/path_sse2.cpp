// The solver kernels for the sse2 path: 2 lanes (-msse2).
#define CELLRAD_KERNEL_PATH sse2
#define CELLRAD_KERNEL_WIDTH 2
#include "path.h"
