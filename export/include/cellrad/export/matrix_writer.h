#pragma once
// The view-factor matrix as files: sparse CSV, dense NumPy .npy, and the per-pair method report.
// Each is written atomically (write_atomically); a failed write leaves no file behind.
#include <cellrad/core/expected.h>
#include <cellrad/solver/area_form_factor.h>

#include <filesystem>

namespace cellrad::exporting {

/// CSV `i,j,F_ij` (header line first) for every F_ij > 0, rows in order, then columns; each
/// number in its shortest form that reads back to the same double.
[[nodiscard]] Status write_view_factor_csv(const std::filesystem::path& path, const solver::ViewFactorMatrix& m);

/// NumPy .npy (format 1.0): float64 (rows, rows), Fortran order, F_IJ at [I, J]; rows of zero
/// area are all 0.
[[nodiscard]] Status write_view_factor_npy(const std::filesystem::path& path, const solver::ViewFactorMatrix& m);

/// CSV `i,j,F_ij,error_estimate,order,depth,rays` per row pair with F_ij > 0: how it was computed.
/// The error estimate is empty when the matrix has none. Needs a matrix computed with
/// ViewFactorOptions::pair_methods (otherwise an Error, and nothing is written).
[[nodiscard]] Status write_pair_report(const std::filesystem::path& path, const solver::ViewFactorMatrix& m);

}  // namespace cellrad::exporting
