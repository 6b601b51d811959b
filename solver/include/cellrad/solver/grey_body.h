#pragma once
// Grey-body radiative exchange between the rows of a view-factor matrix, by the radiosity method:
// every surface diffuse and grey, of uniform emissivity, temperature and radiosity. With F the
// view factors, ε the emissivities and E_b = σT⁴, the radiosities solve
//   J_i − (1 − ε_i) Σ_j F_ij J_j = ε_i E_b,i + (1 − ε_i) (1 − Σ_j F_ij) σT_amb⁴
// (the last term: what a row does not see is a black surrounding at T_amb, 0 in an enclosure),
// and the net flux leaving surface i is q_i = J_i − H_i, H_i = Σ_j F_ij J_j + (1 − Σ_j F_ij) σT_amb⁴.
// Hottel's exchange factors 𝓕_ij (A_i 𝓕_ij σT_i⁴ of i's emission is absorbed by j) come from one
// solve per surface with a unit E_b there; in an enclosure Σ_j 𝓕_ij = ε_i.
#include <cellrad/core/expected.h>
#include <cellrad/solver/view_factor_matrix.h>

#include <span>
#include <vector>

namespace cellrad::solver {

/// Stefan–Boltzmann constant, W/(m²·K⁴) (CODATA 2018, exact in SI).
inline constexpr double kStefanBoltzmann = 5.670374419e-8;

struct GreyBodyOptions {
  double ambient_K = 0;        // temperature of what the rows do not see (open scenes), K
  bool exchange_factors = true;  // compute 𝓕 (one more back-substitution per row: O(N³) in all)
};

struct GreyBodyResult {
  std::vector<double> radiosity_W_m2;   // J_i
  std::vector<double> irradiation_W_m2; // H_i
  std::vector<double> net_flux_W_m2;    // q_i = J_i − H_i (> 0: the surface loses heat)
  std::vector<double> net_power_W;      // Q_i = A_i q_i
  /// Row-major exchange factors 𝓕_ij (rows × rows; empty unless asked for).
  std::vector<double> exchange_factor;
  double exchange_row_error_max = 0;  // max_i |Σ_j 𝓕_ij − ε_i| (0 when 𝓕 was not computed)
  double net_power_sum_W = 0;         // Σ_i Q_i: 0 in an enclosure, up to the view factors' errors
};

/// The radiosity solution for `m`'s rows with ε_i = emissivity[i] in (0, 1] and T_i =
/// temperature_K[i] >= 0. Rows of zero area take no part (all results 0). Dense Gaussian
/// elimination with partial pivoting, O(N³); an Error when the system is singular.
[[nodiscard]] Expected<GreyBodyResult> grey_body_exchange(const ViewFactorMatrix& m, std::span<const double> emissivity,
                                                          std::span<const double> temperature_K,
                                                          const GreyBodyOptions& options = {});

}  // namespace cellrad::solver
