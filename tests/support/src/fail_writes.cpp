// LD_PRELOAD seam for the disk-full and kill tests:
// - write(2) to a cellrad temporary file (a path with ".tmp.", or with CELLRAD_FAIL_WRITES_MATCHING
//   when set) fails with ENOSPC once CELLRAD_FAIL_WRITES_AFTER bytes have gone to such files in
//   this process, as on a file system that fills up part-way through an output. Other writes pass.
// - CELLRAD_KILL_AFTER_RENAMES=N: the process kills itself (SIGKILL, as `kill -9` or the OOM
//   killer would) right after its N-th rename(2) of a cellrad temporary file over its target.
#include <dlfcn.h>

#include <cerrno>
#include <csignal>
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
  static const char* match = std::getenv("CELLRAD_FAIL_WRITES_MATCHING");
  return std::strstr(target, match ? match : ".tmp.") != nullptr;
}
int g_renames = 0;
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


extern "C" int rename(const char* from, const char* to) {
  using RenameFn = int (*)(const char*, const char*);
  static const auto real = reinterpret_cast<RenameFn>(::dlsym(RTLD_NEXT, "rename"));
  static const char* kill_text = std::getenv("CELLRAD_KILL_AFTER_RENAMES");
  const int rc = real(from, to);
  if (rc == 0 && kill_text && std::strstr(from, ".tmp.") != nullptr && ++g_renames == std::atoi(kill_text))
    ::kill(::getpid(), SIGKILL);
  return rc;
}
