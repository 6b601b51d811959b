// LD_PRELOAD seam for the disk-full tests: write(2) to a cellrad temporary file (a path with
// ".tmp.") fails with ENOSPC once CELLRAD_FAIL_WRITES_AFTER bytes have gone to such files in this
// process, as on a file system that fills up part-way through an output. Other writes pass.
#include <dlfcn.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sys/types.h>
#include <unistd.h>

namespace {
using WriteFn = ssize_t (*)(int, const void*, size_t);
long long g_written = 0;

bool is_temporary(int fd) {
  char link[64], target[4096];
  std::snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
  const ssize_t n = ::readlink(link, target, sizeof target - 1);
  if (n <= 0) return false;
  target[n] = '\0';
  return std::strstr(target, ".tmp.") != nullptr;
}
}  // namespace

extern "C" ssize_t write(int fd, const void* buf, size_t count) {
  static const auto real = reinterpret_cast<WriteFn>(::dlsym(RTLD_NEXT, "write"));
  static const char* limit_text = std::getenv("CELLRAD_FAIL_WRITES_AFTER");
  if (limit_text && is_temporary(fd)) {
    const long long limit = std::atoll(limit_text);
    if (g_written + static_cast<long long>(count) > limit) {
      errno = ENOSPC;
      return -1;
    }
    g_written += static_cast<long long>(count);
  }
  return real(fd, buf, count);
}
