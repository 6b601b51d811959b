#pragma once
// How closely a view-factor matrix keeps its two laws: closure (Σ_J F_IJ = 1 in a closed scene)
// and reciprocity (A_I F_IJ = A_J F_JI), with the summed error estimates, per row and overall.
// Reported, never used to correct the matrix (enforce_closure does that, on request).
#include <cellrad/solver/area_form_factor.h>
#include <cellrad/solver/view_factor_matrix.h>

#include <cstddef>
#include <vector>

namespace cellrad::solver {

struct ViewFactorRowStats {
  /// Per row: Σ_J F_IJ; max_J |A_I F_IJ − A_J F_JI| / max(A_I F_IJ, A_J F_JI); Σ_J of the
  /// pair error estimates (NaN when the matrix has none). NaN for rows of zero area.
  std::vector<double> row_sum, reciprocity, error;
  /// Over the rows of non-zero area; row_sum_min/max are +inf/−inf when there is none.
  double row_sum_min = 0, row_sum_max = 0, reciprocity_max = 0;
  double error_max = 0;      // largest single pair estimate |error of F_IJ| (0 when none)
  double row_error_max = 0;  // largest per-row sum of the estimates (0 when none)
  std::size_t rows_used = 0;      // rows of non-zero area
  std::size_t pairs_nonzero = 0;  // (I, J) with F_IJ > 0
};

/// The statistics of `m`, one pass over the matrix plus one cache-tiled pass for reciprocity.
[[nodiscard]] ViewFactorRowStats row_stats(const ViewFactorMatrix& m);
/// The same statistics of a sparse matrix, bit for bit those of the dense one it equals (row sums
/// in column order; reciprocity finds each entry's mirror by bisection in its row).
[[nodiscard]] ViewFactorRowStats row_stats(const SparseViewFactorMatrix& m);

}  // namespace cellrad::solver
