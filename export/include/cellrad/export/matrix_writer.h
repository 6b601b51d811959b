#pragma once
// The view-factor matrix as files, the format chosen by the extension: sparse CSV (.csv), dense
// NumPy (.npy), sparse Matrix Market (.mtx) and sparse SciPy CSR (.npz); beside each, a sidecar
// `<file>.json` naming every row (area, group, material, input face, file:line). Also the
// per-pair method report. Each file is written atomically (write_atomically); a failed write
// leaves no file behind.
#include <cellrad/core/expected.h>
#include <cellrad/meshing/scene.h>
#include <cellrad/solver/area_form_factor.h>
#include <cellrad/solver/grey_body.h>

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace cellrad::exporting {

/// What a matrix row is: an input face, or an OBJ group (then face = -1, material and location
/// empty).
struct MatrixRowLabel {
  std::string name;      // "face 12" or the group's name
  std::string group;     // the face's OBJ group ("(default)" when it has none)
  std::string material;  // the face's material name
  std::string location;  // "file:line" of the face (or "file: face #k" for binary formats)
  std::int64_t face = -1;  // input face index in file order
  double area_m2 = 0;
};

/// One label per row, in row order; `area` is the matrix's per-row area. Rows are the input
/// faces (row I is face `face_rows[I]`, or face I when `face_rows` is empty), or, when
/// `group_rows` is not empty, the groups it names (row I = group_rows[I]).
[[nodiscard]] std::vector<MatrixRowLabel> matrix_row_labels(const meshing::InputScene& in,
                                                            std::span<const std::string> group_rows,
                                                            std::span<const std::uint32_t> face_rows,
                                                            std::span<const double> area);

enum class MatrixFormat { Csv, Npy, Mtx, Npz };

/// The format named by the path's extension; anything else is refused with the accepted ones.
[[nodiscard]] Expected<MatrixFormat> matrix_format(const std::filesystem::path& path);
[[nodiscard]] bool is_sparse(MatrixFormat f);

/// The sidecar of a matrix file: `F.npy` -> `F.npy.json`.
[[nodiscard]] std::filesystem::path matrix_sidecar_path(const std::filesystem::path& matrix);

/// Writes the matrix in the format of `path`'s extension, and its sidecar JSON (rows, labels,
/// format, how to load it).
[[nodiscard]] Status write_view_factor_matrix(const std::filesystem::path& path, const solver::ViewFactorMatrix& m,
                                              std::span<const MatrixRowLabel> labels);

/// The same for a sparse matrix (.csv, .mtx or .npz; .npy refused): the same bytes as the dense
/// matrix it equals.
[[nodiscard]] Status write_view_factor_matrix(const std::filesystem::path& path,
                                              const solver::SparseViewFactorMatrix& m,
                                              std::span<const MatrixRowLabel> labels);

/// CSV `i,j,F_ij,name_i,name_j,area_i_m2` (header line first) for every F_ij > 0, rows in
/// order, then columns; each number in its shortest form that reads back to the same double;
/// names quoted when they hold a comma or a quote. Without labels: `i,j,F_ij` only.
[[nodiscard]] Status write_view_factor_csv(const std::filesystem::path& path, const solver::ViewFactorMatrix& m,
                                           std::span<const MatrixRowLabel> labels = {});

/// NumPy .npy (format 1.0): float64 (rows, rows), Fortran order, F_IJ at [I, J]; rows of zero
/// area are all 0.
[[nodiscard]] Status write_view_factor_npy(const std::filesystem::path& path, const solver::ViewFactorMatrix& m);

/// Matrix Market `coordinate real general`, 1-based, F_IJ > 0 only, rows in order; comment lines
/// `% row I: area_m2 name` name the rows first.
[[nodiscard]] Status write_view_factor_mtx(const std::filesystem::path& path, const solver::ViewFactorMatrix& m,
                                           std::span<const MatrixRowLabel> labels = {});

/// SciPy's save_npz layout (scipy.sparse.load_npz reads it): an uncompressed zip of data.npy
/// (<f8), indices.npy and indptr.npy (<i4, or <i8 past 2^31 entries), shape.npy (<i8, 2) and
/// format.npy (|S3 "csr"), streamed from the matrix (no member held in memory). Refused past the 4 GiB a zip entry without Zip64 can hold.
[[nodiscard]] Status write_view_factor_npz(const std::filesystem::path& path, const solver::ViewFactorMatrix& m);

/// CSV `i,j,F_ij,error_estimate,order,depth,rays` per row pair with F_ij > 0: how it was computed.
/// Numbers in shortest round-trip form, the error estimate always in scientific notation (empty
/// when the matrix has none). Needs a matrix computed with ViewFactorOptions::pair_methods
/// (otherwise an Error, and nothing is written).
[[nodiscard]] Status write_pair_report(const std::filesystem::path& path, const solver::ViewFactorMatrix& m);

/// CSV `i,name,area_m2,emissivity,T_K,radiosity_W_m2,irradiation_W_m2,q_W_m2,Q_W` per row
/// (shortest round-trip numbers, names quoted as in write_view_factor_csv): the grey-body solution.
[[nodiscard]] Status write_heat_flux_csv(const std::filesystem::path& path, std::span<const MatrixRowLabel> labels,
                                         std::span<const double> emissivity, std::span<const double> temperature_K,
                                         const solver::GreyBodyResult& g);

}  // namespace cellrad::exporting
