#pragma once
// Sums that must balance: energy ledgers over millions of updates, form-factor totals.
#include <cmath>

namespace cellrad {

/// Neumaier's compensated sum: the rounding error of each addition is kept in `c`, so the value
/// is accurate to a few ulps of the largest partial sum whatever the order and signs.
struct CompensatedSum {
  double sum = 0, c = 0;
  void add(double x) {
    const double t = sum + x;
    c += std::fabs(sum) >= std::fabs(x) ? (sum - t) + x : (x - t) + sum;
    sum = t;
  }
  [[nodiscard]] double value() const { return sum + c; }
};

}  // namespace cellrad
