#include <cellrad/export/atomic_file.h>
#include <cellrad/export/matrix_writer.h>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

namespace cellrad::exporting {
namespace {

/// Appends x (shortest round-trip form) and `sep` at p; nullptr if it does not fit.
template <class T>
char* put(char* p, char* end, T x, char sep) {
  if (!p) return nullptr;
  const auto r = std::to_chars(p, end, x);
  if (r.ec != std::errc() || r.ptr == end) return nullptr;
  *r.ptr = sep;
  return r.ptr + 1;
}

/// Writes `path` through a buffered FILE*, atomically; `body` returns false on a failed write.
Status write_file(const std::filesystem::path& path, const std::function<bool(std::FILE*)>& body) {
  return write_atomically(path, [&](const std::filesystem::path& tmp) -> Status {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) return Error{ErrorKind::Io, "cannot open for writing", tmp.string(), 0};
    std::vector<char> buf(1 << 20);
    std::setvbuf(f, buf.data(), _IOFBF, buf.size());
    const bool ok = body(f);
    if (std::fclose(f) != 0 || !ok) return Error{ErrorKind::Io, "cannot write file", tmp.string(), 0};
    return {};
  });
}

}  // namespace

Status write_view_factor_csv(const std::filesystem::path& path, const solver::ViewFactorMatrix& m) {
  return write_file(path, [&](std::FILE* f) {
    if (std::fputs("i,j,F_ij\n", f) < 0) return false;
    const std::size_t n = m.rows;
    char line[96];
    for (std::size_t I = 0; I < n; ++I) {
      if (!(m.area[I] > 0)) continue;
      for (std::size_t J = 0; J < n; ++J) {
        const double F = m.F(I, J);
        if (!(F > 0)) continue;
        char* const end = line + sizeof line;
        char* p = put(put(put(line, end, I, ','), end, J, ','), end, F, '\n');
        if (!p || std::fwrite(line, 1, static_cast<std::size_t>(p - line), f) != static_cast<std::size_t>(p - line))
          return false;
      }
    }
    return true;
  });
}

Status write_view_factor_npy(const std::filesystem::path& path, const solver::ViewFactorMatrix& m) {
  return write_file(path, [&](std::FILE* f) {
    const std::size_t n = m.rows;
    std::string dict = "{'descr': '<f8', 'fortran_order': True, 'shape': (" + std::to_string(n) + ", " +
                       std::to_string(n) + "), }";
    // The header (magic, version, length, dict, newline) is padded to a multiple of 64 bytes.
    const std::size_t unpadded = 10 + dict.size() + 1;
    dict += std::string((64 - unpadded % 64) % 64, ' ') + "\n";
    const std::uint16_t hlen = static_cast<std::uint16_t>(dict.size());
    const unsigned char magic[8] = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0};
    const unsigned char len[2] = {static_cast<unsigned char>(hlen & 0xff), static_cast<unsigned char>(hlen >> 8)};
    if (std::fwrite(magic, 1, 8, f) != 8 || std::fwrite(len, 1, 2, f) != 2 ||
        std::fwrite(dict.data(), 1, dict.size(), f) != dict.size())
      return false;
    std::vector<double> col(n);
    for (std::size_t J = 0; J < n; ++J) {
      for (std::size_t I = 0; I < n; ++I) col[I] = m.F(I, J);
      if (std::fwrite(col.data(), sizeof(double), n, f) != n) return false;
    }
    return true;
  });
}

Status write_pair_report(const std::filesystem::path& path, const solver::ViewFactorMatrix& m) {
  const std::size_t n = m.rows;
  if (m.order.size() != n * n || m.depth.size() != n * n || m.rays.size() != n * n)
    return Error{ErrorKind::SolverFailure, "the matrix was computed without pair methods", path.string(), 0};
  return write_file(path, [&](std::FILE* f) {
    if (std::fputs("i,j,F_ij,error_estimate,order,depth,rays\n", f) < 0) return false;
    for (std::size_t I = 0; I < n; ++I)
      for (std::size_t J = 0; J < n; ++J) {
        const double F = m.F(I, J);
        if (!(F > 0)) continue;
        const std::size_t k = J * n + I;
        const double e = m.F_error(I, J);
        if (std::fprintf(f, "%zu,%zu,%.17g,%s,%u,%u,%u\n", I, J, F,
                         std::isnan(e) ? "" : std::to_string(e).c_str(), static_cast<unsigned>(m.order[k]),
                         static_cast<unsigned>(m.depth[k]), static_cast<unsigned>(m.rays[k])) < 0)
          return false;
      }
    return true;
  });
}

}  // namespace cellrad::exporting
