// Row sums, reciprocity and error estimates of a view-factor matrix (view_factor_stats.h), on
// matrices small enough to work out by hand. Part of the test_solver module.
#include <cellrad/solver/view_factor_stats.h>

#include <boost/test/unit_test.hpp>

#include <cmath>
#include <limits>

using namespace cellrad::solver;

namespace {

/// Rows of area 1, 2 and 0 with the exchange areas G (row I, column J), stored column-major.
ViewFactorMatrix matrix(const double (&G)[3][3], bool with_error) {
  ViewFactorMatrix m;
  m.rows = 3;
  m.area = {1.0, 2.0, 0.0};
  m.exchange.assign(9, 0.0);
  for (std::size_t I = 0; I < 3; ++I)
    for (std::size_t J = 0; J < 3; ++J) m.exchange[J * 3 + I] = G[I][J];
  if (with_error) {
    m.error.assign(9, 0.0);
    m.error[1 * 3 + 0] = 0.01;  // |error of A_0 F_01|
    m.error[0 * 3 + 1] = 0.04;  // |error of A_1 F_10|
  }
  return m;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(view_factor_stats)

BOOST_AUTO_TEST_CASE(row_sums_reciprocity_and_estimates_by_hand) {
  // F_00 = 0, F_01 = 0.5; F_10 = 0.5 / 2 · (1 + 0.2) = 0.3, F_11 = 0.25: A_1 F_10 = 0.6 vs
  // A_0 F_01 = 0.5, so the pair's reciprocity error is 0.1 / 0.6.
  const double G[3][3] = {{0.0, 0.5, 0.0}, {0.6, 0.5, 0.0}, {0.0, 0.0, 0.0}};
  const auto r = row_stats(matrix(G, true));
  BOOST_TEST(r.rows_used == 2u);
  BOOST_TEST(r.pairs_nonzero == 3u);
  const auto tol = boost::test_tools::tolerance(1e-15);
  BOOST_TEST(r.row_sum[0] == 0.5, tol);
  BOOST_TEST(r.row_sum[1] == 0.55, tol);
  BOOST_TEST(r.reciprocity[0] == 0.1 / 0.6, tol);
  BOOST_TEST(r.reciprocity[1] == 0.1 / 0.6, tol);
  BOOST_TEST(r.reciprocity_max == 0.1 / 0.6, tol);
  BOOST_TEST(r.row_sum_min == 0.5, tol);
  BOOST_TEST(r.row_sum_max == 0.55, tol);
  BOOST_TEST(r.error[0] == 0.01, tol);  // per row: Σ_J |error of F_IJ| = error / A_I
  BOOST_TEST(r.error[1] == 0.02, tol);
  BOOST_TEST(r.error_max == 0.02, tol);
  BOOST_TEST(r.row_error_max == 0.02, tol);
  // A row of zero area takes part in nothing and reports NaN.
  BOOST_TEST(std::isnan(r.row_sum[2]));
  BOOST_TEST(std::isnan(r.reciprocity[2]));
  BOOST_TEST(std::isnan(r.error[2]));
}

BOOST_AUTO_TEST_CASE(no_estimates_means_nan_per_row_and_zero_overall) {
  const double G[3][3] = {{0.0, 0.5, 0.0}, {0.5, 0.0, 0.0}, {0.0, 0.0, 0.0}};
  const auto r = row_stats(matrix(G, false));
  BOOST_TEST(std::isnan(r.error[0]));
  BOOST_TEST(std::isnan(r.error[1]));
  BOOST_TEST(r.error_max == 0.0);
  BOOST_TEST(r.row_error_max == 0.0);
  BOOST_TEST(r.reciprocity_max == 0.0);  // G symmetric
}

BOOST_AUTO_TEST_CASE(reciprocity_pairs_rows_across_tiles) {
  // More rows than one 64-row tile: the only asymmetric pair, (3, 100), sits in two tiles.
  ViewFactorMatrix m;
  m.rows = 130;
  m.area.assign(m.rows, 1.0);
  m.exchange.assign(m.rows * m.rows, 0.0);
  m.exchange[100 * m.rows + 3] = 0.4;  // G(3, 100)
  m.exchange[3 * m.rows + 100] = 0.5;  // G(100, 3)
  const auto r = row_stats(m);
  BOOST_TEST(r.reciprocity[3] == 0.2, boost::test_tools::tolerance(1e-15));
  BOOST_TEST(r.reciprocity[100] == 0.2, boost::test_tools::tolerance(1e-15));
  BOOST_TEST(r.reciprocity[4] == 0.0);
  BOOST_TEST(r.rows_used == 130u);
  BOOST_TEST(r.pairs_nonzero == 2u);
  BOOST_TEST(r.row_sum_min == 0.0);
  BOOST_TEST(r.row_sum_max == 0.5);
}

BOOST_AUTO_TEST_SUITE_END()
