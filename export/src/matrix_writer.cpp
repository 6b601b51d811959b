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

std::uint32_t crc32(std::string_view bytes) {
  static const auto table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t n = 0; n < 256; ++n) {
      std::uint32_t c = n;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[n] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : bytes) c = table[(c ^ b) & 0xff] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

void le(std::string& s, std::uint64_t v, int bytes) {
  for (int k = 0; k < bytes; ++k) s += static_cast<char>((v >> (8 * k)) & 0xff);
}

/// A zip archive of stored (uncompressed) entries, as numpy.load reads an .npz.
std::string zip_stored(const std::vector<std::pair<std::string, std::string>>& entries) {
  std::string out, central;
  for (const auto& [name, data] : entries) {
    const std::uint32_t crc = crc32(data);
    const std::size_t offset = out.size();
    // Local file header: version 2.0, no flags, method 0 (stored), DOS time 1980-01-01 00:00.
    le(out, 0x04034b50, 4), le(out, 20, 2), le(out, 0, 2), le(out, 0, 2), le(out, 0, 2), le(out, 0x21, 2);
    le(out, crc, 4), le(out, data.size(), 4), le(out, data.size(), 4), le(out, name.size(), 2), le(out, 0, 2);
    out += name;
    out += data;
    le(central, 0x02014b50, 4), le(central, 20, 2), le(central, 20, 2), le(central, 0, 2), le(central, 0, 2);
    le(central, 0, 2), le(central, 0x21, 2), le(central, crc, 4), le(central, data.size(), 4);
    le(central, data.size(), 4), le(central, name.size(), 2), le(central, 0, 2), le(central, 0, 2);
    le(central, 0, 2), le(central, 0, 2), le(central, 0, 4), le(central, offset, 4);
    central += name;
  }
  const std::size_t cd_offset = out.size();
  out += central;
  le(out, 0x06054b50, 4), le(out, 0, 2), le(out, 0, 2), le(out, entries.size(), 2), le(out, entries.size(), 2);
  le(out, central.size(), 4), le(out, cd_offset, 4), le(out, 0, 2);
  return out;
}

template <class Index>
std::string npz_csr(const solver::ViewFactorMatrix& m, const std::string& index_descr) {
  std::vector<double> data;
  std::vector<Index> indices, indptr{0};
  indptr.reserve(m.rows + 1);
  for (std::size_t I = 0; I < m.rows; ++I) {
    if (m.area[I] > 0)
      for (std::size_t J = 0; J < m.rows; ++J)
        if (const double F = m.F(I, J); F > 0) {
          data.push_back(F);
          indices.push_back(static_cast<Index>(J));
        }
    indptr.push_back(static_cast<Index>(data.size()));
  }
  const std::vector<std::int64_t> shape{static_cast<std::int64_t>(m.rows), static_cast<std::int64_t>(m.rows)};
  return zip_stored({{"indices.npy", npy_vector(index_descr, indices)},
                     {"indptr.npy", npy_vector(index_descr, indptr)},
                     {"format.npy", npy_header("|S3", npy_shape({}), false) + "csr"},
                     {"shape.npy", npy_vector("<i8", shape)},
                     {"data.npy", npy_vector("<f8", data)}});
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
  auto format = matrix_format(path);
  if (!format) return format.error();
  Status st;
  const char* how = "";
  switch (*format) {
    case MatrixFormat::Csv:
      st = write_view_factor_csv(path, m, labels);
      how = "pandas.read_csv(path): one line per F_ij > 0, rows i and columns j 0-based";
      break;
    case MatrixFormat::Npy:
      st = write_view_factor_npy(path, m);
      how = "numpy.load(path): F[i, j], rows and columns 0-based";
      break;
    case MatrixFormat::Mtx:
      st = write_view_factor_mtx(path, m, labels);
      how = "scipy.io.mmread(path): coordinate entries 1-based in the file, 0-based once read";
      break;
    case MatrixFormat::Npz:
      st = write_view_factor_npz(path, m);
      how = "scipy.sparse.load_npz(path): CSR, F[i, j] 0-based";
      break;
  }
  if (!st) return st;
  nlohmann::json j;
  j["matrix"] = path.filename().string();
  j["rows"] = m.rows;
  j["load"] = how;
  auto& rows = j["surfaces"] = nlohmann::json::array();
  for (std::size_t I = 0; I < labels.size(); ++I) {
    nlohmann::json r = {{"index", I}, {"name", labels[I].name}, {"area_m2", labels[I].area_m2},
                        {"group", labels[I].group}};
    if (labels[I].face >= 0) {
      r["face"] = labels[I].face;
      r["material"] = labels[I].material;
      r["location"] = labels[I].location;
    }
    rows.push_back(std::move(r));
  }
  return write_text_atomically(matrix_sidecar_path(path), j.dump(1) + "\n");
}

Status write_view_factor_csv(const std::filesystem::path& path, const solver::ViewFactorMatrix& m,
                             std::span<const MatrixRowLabel> labels) {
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
  std::size_t nnz = 0;
  for_each_positive(m, [&](std::size_t, std::size_t, double) { return ++nnz, true; });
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

Status write_view_factor_npz(const std::filesystem::path& path, const solver::ViewFactorMatrix& m) {
  std::size_t nnz = 0;
  for_each_positive(m, [&](std::size_t, std::size_t, double) { return ++nnz, true; });
  // Zip entries and offsets without Zip64 are 32-bit: the data array (8 bytes an entry) bounds it.
  if (static_cast<double>(nnz) * 12 + static_cast<double>(m.rows) * 8 > 4.0e9)
    return Error{ErrorKind::BadInput,
                 std::to_string(nnz) + " non-zero factors exceed what an .npz without Zip64 holds (4 GiB); "
                 "write .mtx instead", path.string(), 0};
  const bool wide = nnz > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()) ||
                    m.rows > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max());
  const std::string zip = wide ? npz_csr<std::int64_t>(m, "<i8") : npz_csr<std::int32_t>(m, "<i4");
  return write_bytes_atomically(path, zip);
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
