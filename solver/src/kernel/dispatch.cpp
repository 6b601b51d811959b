#include "dispatch.h"

#include <cstdio>
#include <cstdlib>
#include <string_view>

namespace cellrad::solver::kernel {

// Each path's table, defined in path_<name>.cpp (compiled with that path's -m flags).
namespace scalar { extern const Entry kEntry; }
namespace sse2 { extern const Entry kEntry; }
namespace avx2 { extern const Entry kEntry; }
namespace avx512 { extern const Entry kEntry; }

const Entry& entry(Path path) {
  switch (path) {
    case Path::scalar: return scalar::kEntry;
    case Path::sse2: return sse2::kEntry;
    case Path::avx2: return avx2::kEntry;
    case Path::avx512: return avx512::kEntry;
  }
  return sse2::kEntry;
}

const char* path_name(Path path) { return entry(path).name; }

bool cpu_supports(Path path) {
  __builtin_cpu_init();
  switch (path) {
    case Path::scalar:
    case Path::sse2: return true;  // x86-64 baseline
    case Path::avx2: return __builtin_cpu_supports("avx2");
    case Path::avx512: return __builtin_cpu_supports("avx512f");
  }
  return false;
}

namespace {

Selection select() {
  Selection s;
  s.path = cpu_supports(Path::avx512) ? Path::avx512 : (cpu_supports(Path::avx2) ? Path::avx2 : Path::sse2);
  const char* env = std::getenv("CELLRAD_CPU_PATH");
  s.requested = env ? env : "";
  if (s.requested.empty()) return s;
  for (Path p : kAllPaths) {
    if (s.requested != path_name(p)) continue;
    if (cpu_supports(p)) {
      s.path = p;
      return s;
    }
    s.refused = true;
    std::fprintf(stderr, "cellrad: CELLRAD_CPU_PATH=%s refused: this CPU lacks it; using %s\n",
                 s.requested.c_str(), path_name(s.path));
    return s;
  }
  s.refused = true;
  std::fprintf(stderr, "cellrad: CELLRAD_CPU_PATH=%s unknown (scalar, sse2, avx2 or avx512); using %s\n",
               s.requested.c_str(), path_name(s.path));
  return s;
}

}  // namespace

const Selection& selection() {
  static const Selection s = select();
  return s;
}

const Entry& active() {
  static const Entry& e = entry(selection().path);
  return e;
}

const char* active_path() { return active().name; }

}  // namespace cellrad::solver::kernel
