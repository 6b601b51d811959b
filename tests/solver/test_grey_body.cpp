// Grey-body exchange by the radiosity method (grey_body.h) on view-factor matrices whose
// closed forms are known: two infinite parallel plates (F_12 = F_21 = 1) and concentric spheres
// (F_12 = 1, F_21 = A_1/A_2, F_22 = 1 − A_1/A_2). Part of the test_solver module.
#include <cellrad/solver/grey_body.h>

#include <boost/test/unit_test.hpp>

#include <cmath>
#include <vector>

using namespace cellrad::solver;

namespace {

/// Two rows of areas a1, a2 with the view factors F (row-major), stored as exchange areas.
ViewFactorMatrix two_surfaces(double a1, double a2, const double (&F)[2][2]) {
  ViewFactorMatrix m;
  m.rows = 2;
  m.area = {a1, a2};
  m.exchange.assign(4, 0.0);
  for (std::size_t I = 0; I < 2; ++I)
    for (std::size_t J = 0; J < 2; ++J) m.exchange[J * 2 + I] = m.area[I] * F[I][J];
  return m;
}

double sigma_T4(double T) { return kStefanBoltzmann * T * T * T * T; }

}  // namespace

BOOST_AUTO_TEST_SUITE(grey_body)

BOOST_AUTO_TEST_CASE(infinite_parallel_plates_match_the_closed_form) {
  const auto m = two_surfaces(1.0, 1.0, {{0.0, 1.0}, {1.0, 0.0}});
  const std::vector<double> eps{0.8, 0.3}, T{900.0, 300.0};
  const auto g = grey_body_exchange(m, eps, T);
  BOOST_REQUIRE(g.ok());
  const double script_F = 1 / (1 / eps[0] + 1 / eps[1] - 1);
  const double q = (sigma_T4(T[0]) - sigma_T4(T[1])) * script_F;
  BOOST_TEST(g->net_flux_W_m2[0] == q, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(g->net_flux_W_m2[1] == -q, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(std::fabs(g->net_power_sum_W) <= 1e-9 * q);
  // Hottel's 𝓕_12 of the plates; each row's 𝓕 sums to its emissivity (nothing escapes).
  BOOST_REQUIRE(g->exchange_factor.size() == 4u);
  BOOST_TEST(g->exchange_factor[0 * 2 + 1] == script_F, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(g->exchange_factor[1 * 2 + 0] == script_F, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(g->exchange_row_error_max <= 1e-12);
  // Black plates: q = σ(T1⁴ − T2⁴), J = σT⁴.
  const auto black = grey_body_exchange(m, std::vector<double>{1.0, 1.0}, T);
  BOOST_REQUIRE(black.ok());
  BOOST_TEST(black->net_flux_W_m2[0] == sigma_T4(T[0]) - sigma_T4(T[1]), boost::test_tools::tolerance(1e-12));
  BOOST_TEST(black->radiosity_W_m2[1] == sigma_T4(T[1]), boost::test_tools::tolerance(1e-12));
}

BOOST_AUTO_TEST_CASE(concentric_spheres_match_the_closed_form) {
  const double r1 = 0.3, r2 = 1.0, a1 = r1 * r1, a2 = r2 * r2;  // areas ∝ r² (4π cancels)
  const auto m = two_surfaces(a1, a2, {{0.0, 1.0}, {a1 / a2, 1 - a1 / a2}});
  const std::vector<double> eps{0.5, 0.2}, T{700.0, 350.0};
  const auto g = grey_body_exchange(m, eps, T);
  BOOST_REQUIRE(g.ok());
  const double q1 = (sigma_T4(T[0]) - sigma_T4(T[1])) / (1 / eps[0] + (a1 / a2) * (1 / eps[1] - 1));
  BOOST_TEST(g->net_flux_W_m2[0] == q1, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(g->net_power_W[1] == -a1 * q1, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(g->exchange_row_error_max <= 1e-12);
}

BOOST_AUTO_TEST_CASE(an_open_scene_loses_to_the_ambient_and_bad_inputs_are_refused) {
  // One black plate seeing nothing: q = σ(T⁴ − T_amb⁴).
  const auto m = two_surfaces(1.0, 1.0, {{0.0, 0.0}, {0.0, 0.0}});
  const std::vector<double> eps{1.0, 0.5}, T{500.0, 500.0};
  const auto g = grey_body_exchange(m, eps, T, {.ambient_K = 300, .exchange_factors = false});
  BOOST_REQUIRE(g.ok());
  BOOST_TEST(g->net_flux_W_m2[0] == sigma_T4(500) - sigma_T4(300), boost::test_tools::tolerance(1e-12));
  BOOST_TEST(g->net_flux_W_m2[1] == 0.5 * (sigma_T4(500) - sigma_T4(300)), boost::test_tools::tolerance(1e-12));
  BOOST_TEST(g->exchange_factor.empty());
  BOOST_TEST(!grey_body_exchange(m, std::vector<double>{0.0, 0.5}, T).ok());  // ε = 0
  BOOST_TEST(!grey_body_exchange(m, std::vector<double>{1.5, 0.5}, T).ok());
  BOOST_TEST(!grey_body_exchange(m, eps, std::vector<double>{-1.0, 300.0}).ok());
  BOOST_TEST(!grey_body_exchange(m, eps, std::vector<double>{300.0}).ok());
}

BOOST_AUTO_TEST_SUITE_END()
