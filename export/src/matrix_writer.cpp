#include <cellrad/export/atomic_file.h>
#include <cellrad/export/matrix_writer.h>

#include <nlohmann/json.hpp>

#include <array>
#include <charconv>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <initializer_list>
#include <limits>
#include <string>
#include <type_traits>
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

/// x in its shortest round-trip form (in `fmt`: general, or always scientific).
std::string shortest(double x, std::chars_format fmt = std::chars_format::general) {
  char b[32];
  const auto r = std::to_chars(b, b + sizeof b, x, fmt);
  return std::string(b, r.ptr);
}

/// Writes `path` through a buffered FILE*, atomically; `body` returns false on a failed write.
Status write_file(const std::filesystem::path& path, const std::function<bool(std::FILE*)>& body) {
  return write_atomically(path, [&](const std::filesystem::path& tmp) -> Status {
    // Messages name the target (the temporary is removed) and the OS reason (errno of the
    // failed fwrite or fclose, e.g. "No space left on device").
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) {
      const int err = errno;
      return Error{ErrorKind::Io, std::string("cannot create a temporary file beside it: ") + std::strerror(err),
                   path.string(), 0};
    }
    std::vector<char> buf(1 << 20);
    std::setvbuf(f, buf.data(), _IOFBF, buf.size());
    errno = 0;
    const bool ok = body(f);
    int err = ok ? 0 : errno;
    const int rc = std::fclose(f);
    if (rc != 0 && err == 0) err = errno;
    if (rc != 0 || !ok)
      return Error{ErrorKind::Io, err != 0 ? std::string("cannot write: ") + std::strerror(err) : std::string("cannot write"),
                   path.string(), 0};
    return {};
  });
}

bool put_line(std::FILE* f, const std::string& s) { return std::fwrite(s.data(), 1, s.size(), f) == s.size(); }

/// A CSV field: quoted (quotes doubled) when it holds a comma, quote or line break.
std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

/// Calls visit(I, J, F) for every F_IJ > 0, rows in order, then columns (rows of zero area
/// have none); stops at the first false.
template <class Visit>
bool for_each_positive(const solver::ViewFactorMatrix& m, Visit&& visit) {
  for (std::size_t I = 0; I < m.rows; ++I) {
    if (!(m.area[I] > 0)) continue;
    for (std::size_t J = 0; J < m.rows; ++J) {
      const double F = m.F(I, J);
      if (F > 0 && !visit(I, J, F)) return false;
    }
  }
  return true;
}

/// The same for a sparse matrix: its stored entries with F_IJ > 0, in the same order.
template <class Visit>
bool for_each_positive(const solver::SparseViewFactorMatrix& m, Visit&& visit) {
  for (std::size_t I = 0; I < m.rows; ++I) {
    if (!(m.area[I] > 0)) continue;
    for (std::uint64_t k = m.row_start[I]; k < m.row_start[I + 1]; ++k) {
      const double F = m.F(I, k);
      if (F > 0 && !visit(I, static_cast<std::size_t>(m.column[k]), F)) return false;
    }
  }
  return true;
}

/// A NumPy shape tuple: "(3, 3)", "(2,)", "()". Built by append: GCC 12's -Wrestrict misfires
/// on `"(" + std::string&&`.
std::string npy_shape(std::initializer_list<std::size_t> dims) {
  std::string s(1, '(');
  for (const std::size_t d : dims) s.append(std::to_string(d)).append(", ");
  if (dims.size() == 1) s.resize(s.size() - 1);  // "(2,"
  if (dims.size() > 1) s.resize(s.size() - 2);
  s.push_back(')');
  return s;
}

/// A .npy (format 1.0) header for `descr` and `shape` ("(3, 3)", "(2,)", "()"), padded to 64.
std::string npy_header(const std::string& descr, const std::string& shape, bool fortran) {
  std::string dict = "{'descr': '" + descr + "', 'fortran_order': " + (fortran ? "True" : "False") +
                     ", 'shape': " + shape + ", }";
  const std::size_t unpadded = 10 + dict.size() + 1;
  dict += std::string((64 - unpadded % 64) % 64, ' ') + "\n";
  const auto hlen = static_cast<std::uint16_t>(dict.size());
  std::string h = std::string("\x93NUMPY\x01\x00", 8);
  h += static_cast<char>(hlen & 0xff);
  h += static_cast<char>(hlen >> 8);
  return h + dict;
}

template <class T>
std::string npy_vector(const std::string& descr, const std::vector<T>& v) {
  std::string s = npy_header(descr, npy_shape({v.size()}), false);
  const std::size_t at = s.size();
  s.resize(at + v.size() * sizeof(T));
  if (!v.empty()) std::memcpy(s.data() + at, v.data(), v.size() * sizeof(T));
  return s;
}

/// CRC-32 (zip's) of bytes appended to a running value c (start: 0); eight bytes a step through
/// eight tables (slice-by-8: the CRC pass over a large .npz at several bytes a cycle, not one).
std::uint32_t crc32(std::uint32_t c, const char* bytes, std::size_t n) {
  static const auto t = [] {
    std::array<std::array<std::uint32_t, 256>, 8> tab{};
    for (std::uint32_t k = 0; k < 256; ++k) {
      std::uint32_t v = k;
      for (int b = 0; b < 8; ++b) v = (v & 1) ? 0xEDB88320u ^ (v >> 1) : v >> 1;
      tab[0][k] = v;
    }
    for (std::size_t s = 1; s < 8; ++s)
      for (std::uint32_t k = 0; k < 256; ++k) tab[s][k] = (tab[s - 1][k] >> 8) ^ tab[0][tab[s - 1][k] & 0xff];
    return tab;
  }();
  const auto* p = reinterpret_cast<const unsigned char*>(bytes);
  const auto le32 = [](const unsigned char* q) {
    return std::uint32_t{q[0]} | std::uint32_t{q[1]} << 8 | std::uint32_t{q[2]} << 16 | std::uint32_t{q[3]} << 24;
  };
  c ^= 0xFFFFFFFFu;
  for (; n >= 8; n -= 8, p += 8) {
    const std::uint32_t lo = c ^ le32(p), hi = le32(p + 4);
    c = t[7][lo & 0xff] ^ t[6][(lo >> 8) & 0xff] ^ t[5][(lo >> 16) & 0xff] ^ t[4][lo >> 24] ^ t[3][hi & 0xff] ^
        t[2][(hi >> 8) & 0xff] ^ t[1][(hi >> 16) & 0xff] ^ t[0][hi >> 24];
  }
  for (; n > 0; --n, ++p) c = t[0][(c ^ *p) & 0xff] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

void le(std::string& s, std::uint64_t v, int bytes) {
  for (int k = 0; k < bytes; ++k) s += static_cast<char>((v >> (8 * k)) & 0xff);
}

/// Receives a member's bytes piece by piece; false stops (a failed write).
using ByteSink = std::function<bool(const char*, std::size_t)>;

/// A stored zip member whose `size` bytes `produce` hands to a sink, the same every call (it is
/// called twice: for the CRC, which the local header needs first, then to write).
struct ZipMember {
  std::string name;
  std::uint64_t size = 0;
  std::function<bool(const ByteSink&)> produce;
};

/// A zip archive of stored (uncompressed) members, as numpy.load reads an .npz, written to f
/// without holding any member in memory.
bool write_zip(std::FILE* f, const std::vector<ZipMember>& members) {
  std::string central;
  std::uint64_t offset = 0;
  for (const auto& mb : members) {
    std::uint32_t crc = 0;
    mb.produce([&](const char* p, std::size_t n) { return crc = crc32(crc, p, n), true; });
    // Local file header: version 2.0, no flags, method 0 (stored), DOS time 1980-01-01 00:00.
    std::string h;
    le(h, 0x04034b50, 4), le(h, 20, 2), le(h, 0, 2), le(h, 0, 2), le(h, 0, 2), le(h, 0x21, 2);
    le(h, crc, 4), le(h, mb.size, 4), le(h, mb.size, 4), le(h, mb.name.size(), 2), le(h, 0, 2);
    h += mb.name;
    if (!put_line(f, h)) return false;
    std::uint64_t written = 0;
    if (!mb.produce([&](const char* p, std::size_t n) { return written += n, std::fwrite(p, 1, n, f) == n; }) ||
        written != mb.size)
      return false;
    le(central, 0x02014b50, 4), le(central, 20, 2), le(central, 20, 2), le(central, 0, 2), le(central, 0, 2);
    le(central, 0, 2), le(central, 0x21, 2), le(central, crc, 4), le(central, mb.size, 4);
    le(central, mb.size, 4), le(central, mb.name.size(), 2), le(central, 0, 2), le(central, 0, 2);
    le(central, 0, 2), le(central, 0, 2), le(central, 0, 4), le(central, offset, 4);
    central += mb.name;
    offset += h.size() + mb.size;
  }
  std::string end = central;
  le(end, 0x06054b50, 4), le(end, 0, 2), le(end, 0, 2), le(end, members.size(), 2), le(end, members.size(), 2);
  le(end, central.size(), 4), le(end, offset, 4), le(end, 0, 2);
  return put_line(f, end);
}

/// Values of type T handed to a sink in buffered pieces.
template <class T>
class Pieces {
 public:
  explicit Pieces(const ByteSink& sink) : sink_(sink) { buf_.reserve(kSize); }
  bool add(T v) {
    buf_.push_back(v);
    return buf_.size() < kSize || flush();
  }
  bool flush() {
    const bool ok = buf_.empty() || sink_(reinterpret_cast<const char*>(buf_.data()), buf_.size() * sizeof(T));
    buf_.clear();
    return ok;
  }

 private:
  static constexpr std::size_t kSize = 1 << 14;
  const ByteSink& sink_;
  std::vector<T> buf_;
};

/// A member holding a .npy header and then values produced by `each(pieces)`.
template <class T, class Each>
ZipMember npy_member(std::string name, const std::string& descr, std::uint64_t count, Each each) {
  const std::string h = npy_header(descr, npy_shape({static_cast<std::size_t>(count)}), false);
  return {std::move(name), h.size() + count * sizeof(T), [h, each](const ByteSink& sink) {
            if (!sink(h.data(), h.size())) return false;
            Pieces<T> p(sink);
            return each(p) && p.flush();
          }};
}

/// A member of fixed bytes.
ZipMember bytes_member(std::string name, std::string bytes) {
  const std::uint64_t n = bytes.size();
  return {std::move(name), n, [b = std::move(bytes)](const ByteSink& sink) { return sink(b.data(), b.size()); }};
}

/// SciPy CSR members of m's F_IJ > 0 (each array produced from the matrix as it is written).
template <class Index, class M>
std::vector<ZipMember> npz_csr(const M& m, std::size_t nnz, const std::string& index_descr) {
  std::string shape = npy_header("<i8", npy_shape({2}), false);
  for (int k = 0; k < 2; ++k) le(shape, m.rows, 8);
  std::vector<ZipMember> out;
  out.push_back(npy_member<Index>("indices.npy", index_descr, nnz, [&m](Pieces<Index>& p) {
    return for_each_positive(m, [&](std::size_t, std::size_t J, double) { return p.add(static_cast<Index>(J)); });
  }));
  out.push_back(npy_member<Index>("indptr.npy", index_descr, m.rows + 1, [&m](Pieces<Index>& p) {
    std::vector<Index> count(m.rows, 0);
    for_each_positive(m, [&](std::size_t I, std::size_t, double) { return ++count[I], true; });
    Index at = 0;
    if (!p.add(at)) return false;
    for (const Index c : count)
      if (!p.add(at += c)) return false;
    return true;
  }));
  out.push_back(bytes_member("format.npy", npy_header("|S3", npy_shape({}), false) + "csr"));
  out.push_back(bytes_member("shape.npy", shape));
  out.push_back(npy_member<double>("data.npy", "<f8", nnz, [&m](Pieces<double>& p) {
    return for_each_positive(m, [&](std::size_t, std::size_t, double F) { return p.add(F); });
  }));
  return out;
}

template <class M>
std::size_t count_positive(const M& m) {
  std::size_t nnz = 0;
  for_each_positive(m, [&](std::size_t, std::size_t, double) { return ++nnz, true; });
  return nnz;
}

/// The CSV, Matrix Market and .npz writers, for a dense or a sparse matrix.
template <class M>
Status csv_of(const std::filesystem::path& path, const M& m, std::span<const MatrixRowLabel> labels) {
  const bool named = labels.size() == m.rows && m.rows > 0;
  std::vector<std::string> names;
  if (named)
    for (const auto& l : labels) names.push_back(csv_field(l.name));
  return write_file(path, [&](std::FILE* f) {
    if (std::fputs(named ? "i,j,F_ij,name_i,name_j,area_i_m2\n" : "i,j,F_ij\n", f) < 0) return false;
    char line[96];
    return for_each_positive(m, [&](std::size_t I, std::size_t J, double F) {
      char* const end = line + sizeof line;
      char* p = put(put(put(line, end, I, ','), end, J, ','), end, F, named ? ',' : '\n');
      if (!p || std::fwrite(line, 1, static_cast<std::size_t>(p - line), f) != static_cast<std::size_t>(p - line))
        return false;
      return !named || put_line(f, names[I] + "," + names[J] + "," + shortest(m.area[I]) + "\n");
    });
  });
}

template <class M>
Status mtx_of(const std::filesystem::path& path, const M& m, std::span<const MatrixRowLabel> labels) {
  const std::size_t nnz = count_positive(m);
  return write_file(path, [&](std::FILE* f) {
    std::string head = "%%MatrixMarket matrix coordinate real general\n"
                       "% cellrad view factors F_ij (row i sees column j), 1-based\n";
    if (labels.size() == m.rows)
      for (std::size_t I = 0; I < m.rows; ++I) {
        std::string name = labels[I].name;
        for (char& c : name)
          if (c == '\n' || c == '\r') c = ' ';
        head += "% row " + std::to_string(I + 1) + ": area_m2 " + shortest(labels[I].area_m2) + " " + name + "\n";
      }
    head += std::to_string(m.rows) + " " + std::to_string(m.rows) + " " + std::to_string(nnz) + "\n";
    if (!put_line(f, head)) return false;
    char line[96];
    return for_each_positive(m, [&](std::size_t I, std::size_t J, double F) {
      char* const end = line + sizeof line;
      char* p = put(put(put(line, end, I + 1, ' '), end, J + 1, ' '), end, F, '\n');
      return p && std::fwrite(line, 1, static_cast<std::size_t>(p - line), f) == static_cast<std::size_t>(p - line);
    });
  });
}

template <class M>
Status npz_of(const std::filesystem::path& path, const M& m) {
  const std::size_t nnz = count_positive(m);
  // Zip entries and offsets without Zip64 are 32-bit: the data array (8 bytes an entry) bounds it.
  if (static_cast<double>(nnz) * 12 + static_cast<double>(m.rows) * 8 > 4.0e9)
    return Error{ErrorKind::BadInput,
                 std::to_string(nnz) + " non-zero factors exceed what an .npz without Zip64 holds (4 GiB); "
                 "write .mtx instead", path.string(), 0};
  const bool wide = nnz > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()) ||
                    m.rows > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max());
  const auto members = wide ? npz_csr<std::int64_t>(m, nnz, "<i8") : npz_csr<std::int32_t>(m, nnz, "<i4");
  return write_file(path, [&](std::FILE* f) { return write_zip(f, members); });
}

/// The sidecar JSON of a matrix file.
Status write_sidecar(const std::filesystem::path& path, std::size_t rows, const char* how,
                     std::span<const MatrixRowLabel> labels) {
  nlohmann::json j;
  j["matrix"] = path.filename().string();
  j["rows"] = rows;
  j["load"] = how;
  auto& out = j["surfaces"] = nlohmann::json::array();
  for (std::size_t I = 0; I < labels.size(); ++I) {
    nlohmann::json r = {{"index", I}, {"name", labels[I].name}, {"area_m2", labels[I].area_m2},
                        {"group", labels[I].group}};
    if (labels[I].face >= 0) {
      r["face"] = labels[I].face;
      r["material"] = labels[I].material;
      r["location"] = labels[I].location;
    }
    out.push_back(std::move(r));
  }
  return write_text_atomically(matrix_sidecar_path(path), j.dump(1) + "\n");
}

constexpr const char* kLoadCsv = "pandas.read_csv(path): one line per F_ij > 0, rows i and columns j 0-based";
constexpr const char* kLoadNpy = "numpy.load(path): F[i, j], rows and columns 0-based";
constexpr const char* kLoadMtx = "scipy.io.mmread(path): coordinate entries 1-based in the file, 0-based once read";
constexpr const char* kLoadNpz = "scipy.sparse.load_npz(path): CSR, F[i, j] 0-based";

/// The matrix in the format of path's extension and its sidecar; .npy only from a dense matrix.
template <class M>
Status matrix_of(const std::filesystem::path& path, const M& m, std::span<const MatrixRowLabel> labels) {
  auto format = matrix_format(path);
  if (!format) return format.error();
  Status st;
  const char* how = "";
  switch (*format) {
    case MatrixFormat::Csv: st = csv_of(path, m, labels), how = kLoadCsv; break;
    case MatrixFormat::Npy:
      if constexpr (std::is_same_v<M, solver::ViewFactorMatrix>) st = write_view_factor_npy(path, m), how = kLoadNpy;
      else
        return Error{ErrorKind::BadInput, "a sparse matrix is written as .csv, .mtx or .npz, not as dense .npy",
                     path.string(), 0};
      break;
    case MatrixFormat::Mtx: st = mtx_of(path, m, labels), how = kLoadMtx; break;
    case MatrixFormat::Npz: st = npz_of(path, m), how = kLoadNpz; break;
  }
  if (!st) return st;
  return write_sidecar(path, m.rows, how, labels);
}

}  // namespace

std::vector<MatrixRowLabel> matrix_row_labels(const meshing::InputScene& in, std::span<const std::string> group_rows,
                                              std::span<const std::uint32_t> face_rows, std::span<const double> area) {
  std::vector<MatrixRowLabel> out(area.size());
  for (std::size_t I = 0; I < area.size(); ++I) {
    auto& l = out[I];
    l.area_m2 = area[I];
    if (!group_rows.empty()) {
      l.name = l.group = I < group_rows.size() ? group_rows[I] : std::string();
      continue;
    }
    const std::size_t f = I < face_rows.size() ? face_rows[I] : I;
    l.face = static_cast<std::int64_t>(f);
    l.name = "face " + std::to_string(f);
    if (f < in.face_group.size()) l.group = in.groups[in.face_group[f]];
    if (f < in.face_material.size()) l.material = in.materials[in.face_material[f]].name;
    if (f < in.face_count()) l.location = in.face_location(f);
  }
  return out;
}

Expected<MatrixFormat> matrix_format(const std::filesystem::path& path) {
  const std::string ext = path.extension().string();
  if (ext == ".csv") return MatrixFormat::Csv;
  if (ext == ".npy") return MatrixFormat::Npy;
  if (ext == ".mtx") return MatrixFormat::Mtx;
  if (ext == ".npz") return MatrixFormat::Npz;
  return Error{ErrorKind::BadInput,
               "the extension chooses the matrix format: .csv (sparse i,j,F_ij), .npy (dense NumPy), "
               ".mtx (sparse Matrix Market) or .npz (sparse SciPy CSR); '" + ext + "' is none of them",
               path.string(), 0};
}

bool is_sparse(MatrixFormat f) { return f != MatrixFormat::Npy; }

std::filesystem::path matrix_sidecar_path(const std::filesystem::path& matrix) {
  return std::filesystem::path(matrix.string() + ".json");
}

Status write_view_factor_matrix(const std::filesystem::path& path, const solver::ViewFactorMatrix& m,
                                std::span<const MatrixRowLabel> labels) {
  return matrix_of(path, m, labels);
}

Status write_view_factor_matrix(const std::filesystem::path& path, const solver::SparseViewFactorMatrix& m,
                                std::span<const MatrixRowLabel> labels) {
  return matrix_of(path, m, labels);
}

Status write_view_factor_csv(const std::filesystem::path& path, const solver::ViewFactorMatrix& m,
                             std::span<const MatrixRowLabel> labels) {
  return csv_of(path, m, labels);
}

Status write_view_factor_npy(const std::filesystem::path& path, const solver::ViewFactorMatrix& m) {
  return write_file(path, [&](std::FILE* f) {
    const std::size_t n = m.rows;
    const std::string h = npy_header("<f8", npy_shape({n, n}), true);
    if (!put_line(f, h)) return false;
    std::vector<double> col(n);
    for (std::size_t J = 0; J < n; ++J) {
      for (std::size_t I = 0; I < n; ++I) col[I] = m.F(I, J);
      if (std::fwrite(col.data(), sizeof(double), n, f) != n) return false;
    }
    return true;
  });
}

Status write_view_factor_mtx(const std::filesystem::path& path, const solver::ViewFactorMatrix& m,
                             std::span<const MatrixRowLabel> labels) {
  return mtx_of(path, m, labels);
}

Status write_view_factor_npz(const std::filesystem::path& path, const solver::ViewFactorMatrix& m) {
  return npz_of(path, m);
}

Status write_pair_report(const std::filesystem::path& path, const solver::ViewFactorMatrix& m) {
  const std::size_t n = m.rows;
  if (m.order.size() != n * n || m.depth.size() != n * n || m.rays.size() != n * n)
    return Error{ErrorKind::SolverFailure, "the matrix was computed without pair methods", path.string(), 0};
  return write_file(path, [&](std::FILE* f) {
    if (std::fputs("i,j,F_ij,error_estimate,order,depth,rays\n", f) < 0) return false;
    return for_each_positive(m, [&](std::size_t I, std::size_t J, double F) {
      const std::size_t k = J * n + I;
      const double e = m.F_error(I, J);
      return std::fprintf(f, "%zu,%zu,%s,%s,%u,%u,%u\n", I, J, shortest(F).c_str(),
                          std::isnan(e) ? "" : shortest(e, std::chars_format::scientific).c_str(), static_cast<unsigned>(m.order[k]),
                          static_cast<unsigned>(m.depth[k]), static_cast<unsigned>(m.rays[k])) >= 0;
    });
  });
}

Status write_heat_flux_csv(const std::filesystem::path& path, std::span<const MatrixRowLabel> labels,
                           std::span<const double> emissivity, std::span<const double> temperature_K,
                           const solver::GreyBodyResult& g) {
  return write_file(path, [&](std::FILE* f) {
    if (!put_line(f, "i,name,area_m2,emissivity,T_K,radiosity_W_m2,irradiation_W_m2,q_W_m2,Q_W\n")) return false;
    for (std::size_t I = 0; I < labels.size(); ++I) {
      std::string line = std::to_string(I);
      line.append(",").append(csv_field(labels[I].name));
      for (const double v : {labels[I].area_m2, emissivity[I], temperature_K[I], g.radiosity_W_m2[I],
                             g.irradiation_W_m2[I], g.net_flux_W_m2[I], g.net_power_W[I]})
        line.append(",").append(shortest(v));
      if (!put_line(f, line + "\n")) return false;
    }
    return true;
  });
}

}  // namespace cellrad::exporting
