#pragma once
// Which CPU path the solver's SIMD kernels run (solver/src/kernel/dispatch.h): chosen once at the
// first kernel call, the widest the CPU has unless CELLRAD_CPU_PATH=scalar|sse2|avx2|avx512 forces
// one (a path the CPU lacks is refused with a message on stderr, and the default runs instead).
// Every path gives the same bits.

namespace cellrad::solver::kernel {

/// "scalar", "sse2", "avx2" or "avx512".
[[nodiscard]] const char* active_path();

}  // namespace cellrad::solver::kernel
