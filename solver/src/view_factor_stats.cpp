#include <cellrad/solver/view_factor_stats.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace cellrad::solver {
namespace {

/// The per-row NaNs of rows of no area and the extremes over the others.
void finish(ViewFactorRowStats& r, const std::vector<double>& area, bool estimated) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r.row_sum_min = std::numeric_limits<double>::infinity();
  r.row_sum_max = -r.row_sum_min;
  for (std::size_t I = 0; I < area.size(); ++I) {
    if (!(area[I] > 0)) {
      r.row_sum[I] = r.reciprocity[I] = r.error[I] = nan;
      continue;
    }
    ++r.rows_used;
    r.row_sum_min = std::min(r.row_sum_min, r.row_sum[I]);
    r.row_sum_max = std::max(r.row_sum_max, r.row_sum[I]);
    r.reciprocity_max = std::max(r.reciprocity_max, r.reciprocity[I]);
    if (estimated) r.row_error_max = std::max(r.row_error_max, r.error[I]);
  }
}

}  // namespace

ViewFactorRowStats row_stats(const ViewFactorMatrix& m) {
  ViewFactorRowStats r;
  const std::size_t n = m.rows;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r.row_sum.assign(n, 0.0);
  r.reciprocity.assign(n, 0.0);
  // The matrix's per-row estimates when it has them, else (a matrix built by hand) its entries'.
  const bool per_row = m.row_error_sum.size() == n && m.row_error_max.size() == n;
  const bool per_entry = !per_row && !m.error.empty();
  r.error.assign(n, per_row || per_entry ? 0.0 : nan);
  for (std::size_t J = 0; J < n; ++J)
    for (std::size_t I = 0; I < n; ++I) {
      const double F = m.F(I, J);
      r.row_sum[I] += F;
      r.pairs_nonzero += F > 0;
      if (per_entry) {
        const double e = m.F_error(I, J);
        r.error[I] += e;
        r.error_max = std::max(r.error_max, e);
      }
    }
  if (per_row)
    for (std::size_t I = 0; I < n; ++I) {
      r.error[I] = m.row_error_sum[I];
      r.error_max = std::max(r.error_max, m.row_error_max[I]);
    }
  // Reciprocity over tiles, so that both G(I,J) and G(J,I) come from cache; none to check when the
  // matrix is symmetric by construction (every entry 0).
  constexpr std::size_t B = 64;
  for (std::size_t I0 = 0; I0 < (m.symmetric ? 0 : n); I0 += B)
    for (std::size_t J0 = I0; J0 < n; J0 += B)
      for (std::size_t J = J0; J < std::min(n, J0 + B); ++J)
        for (std::size_t I = I0; I < std::min(n, I0 + B); ++I) {
          if (J <= I && J0 == I0) continue;
          const double a = m.exchange[J * n + I], b = m.exchange[I * n + J], mx = std::max(a, b);
          if (!(mx > 0)) continue;
          const double e = std::fabs(a - b) / mx;
          r.reciprocity[I] = std::max(r.reciprocity[I], e);
          r.reciprocity[J] = std::max(r.reciprocity[J], e);
        }
  finish(r, m.area, per_row || per_entry);
  return r;
}

ViewFactorRowStats row_stats(const SparseViewFactorMatrix& m) {
  ViewFactorRowStats r;
  const std::size_t n = m.rows;
  r.row_sum.assign(n, 0.0);
  r.reciprocity.assign(n, 0.0);
  const bool per_row = m.row_error_sum.size() == n && m.row_error_max.size() == n;
  r.error.assign(n, per_row ? 0.0 : std::numeric_limits<double>::quiet_NaN());
  for (std::size_t I = 0; I < n; ++I)
    for (std::uint64_t k = m.row_start[I]; k < m.row_start[I + 1]; ++k) {
      const double F = m.F(I, k);
      r.row_sum[I] += F;
      r.pairs_nonzero += F > 0;
    }
  if (per_row)
    for (std::size_t I = 0; I < n; ++I) {
      r.error[I] = m.row_error_sum[I];
      r.error_max = std::max(r.error_max, m.row_error_max[I]);
    }
  // Every entry (I, J), J > I, against its mirror (J, I) (0 when absent), and every (J, I), J > I,
  // whose mirror is absent: the dense pass's pairs with max > 0.
  const auto mirror = [&](std::size_t I, std::size_t J) {
    const auto b = m.column.begin() + static_cast<std::ptrdiff_t>(m.row_start[I]);
    const auto e = m.column.begin() + static_cast<std::ptrdiff_t>(m.row_start[I + 1]);
    const auto it = std::lower_bound(b, e, static_cast<std::uint32_t>(J));
    return it != e && *it == J ? m.exchange[static_cast<std::size_t>(it - m.column.begin())] : 0.0;
  };
  for (std::size_t I = 0; I < (m.symmetric ? 0 : n); ++I)
    for (std::uint64_t k = m.row_start[I]; k < m.row_start[I + 1]; ++k) {
      const std::size_t J = m.column[k];
      if (J == I) continue;
      const double a = m.exchange[k], b = mirror(J, I);
      if (J < I && b != 0) continue;  // counted from row J
      const double mx = std::max(a, b);
      if (!(mx > 0)) continue;
      const double e = std::fabs(a - b) / mx;
      r.reciprocity[I] = std::max(r.reciprocity[I], e);
      r.reciprocity[J] = std::max(r.reciprocity[J], e);
    }
  finish(r, m.area, per_row);
  return r;
}

}  // namespace cellrad::solver
