// The solver kernels for the scalar path: one lane (no -m flag: the x86-64 baseline).
#define CELLRAD_KERNEL_PATH scalar
#define CELLRAD_KERNEL_WIDTH 1
#include "path.h"
