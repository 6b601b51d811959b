#pragma once
// Internal invariants (not input validation: bad input is an Error value at module borders).
//   CELLRAD_CHECK(cond)   always evaluated; on failure prints file:line and the condition to
//                         stderr and aborts. For invariants whose breach would corrupt results.
//   CELLRAD_DCHECK(cond)  the same in debug builds; compiled out (cond not evaluated) under
//                         NDEBUG, so it costs nothing in release hot loops.
#include <cstdio>
#include <cstdlib>

namespace cellrad::detail {
[[noreturn]] inline void check_failed(const char* cond, const char* file, int line) {
  std::fprintf(stderr, "%s:%d: internal check failed: %s\n", file, line, cond);
  std::abort();
}
}  // namespace cellrad::detail

#define CELLRAD_CHECK(cond) \
  ((cond) ? static_cast<void>(0) : ::cellrad::detail::check_failed(#cond, __FILE__, __LINE__))

#ifdef NDEBUG
#define CELLRAD_DCHECK(cond) static_cast<void>(sizeof(static_cast<bool>(cond)))
#else
#define CELLRAD_DCHECK(cond) CELLRAD_CHECK(cond)
#endif
