#include <cellrad/solver/grey_body.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace cellrad::solver {
namespace {

/// LU factorisation with partial pivoting of a row-major n × n matrix, in place.
struct Lu {
  std::size_t n = 0;
  std::vector<double> a;
  std::vector<std::size_t> pivot;

  /// False when a pivot vanishes (relative to the column's largest entry before elimination).
  bool factor() {
    pivot.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      std::size_t p = k;
      for (std::size_t i = k + 1; i < n; ++i)
        if (std::fabs(a[i * n + k]) > std::fabs(a[p * n + k])) p = i;
      if (!(std::fabs(a[p * n + k]) > 0)) return false;
      pivot[k] = p;
      if (p != k) std::swap_ranges(a.begin() + static_cast<std::ptrdiff_t>(k * n),
                                   a.begin() + static_cast<std::ptrdiff_t>((k + 1) * n),
                                   a.begin() + static_cast<std::ptrdiff_t>(p * n));
      const double d = a[k * n + k];
      for (std::size_t i = k + 1; i < n; ++i) {
        const double l = a[i * n + k] /= d;
        if (l == 0) continue;
        for (std::size_t j = k + 1; j < n; ++j) a[i * n + j] -= l * a[k * n + j];
      }
    }
    return true;
  }

  void solve(std::vector<double>& b) const {
    for (std::size_t k = 0; k < n; ++k) std::swap(b[k], b[pivot[k]]);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < i; ++j) b[i] -= a[i * n + j] * b[j];
    for (std::size_t i = n; i-- > 0;) {
      for (std::size_t j = i + 1; j < n; ++j) b[i] -= a[i * n + j] * b[j];
      b[i] /= a[i * n + i];
    }
  }
};

}  // namespace

Expected<GreyBodyResult> grey_body_exchange(const ViewFactorMatrix& m, std::span<const double> emissivity,
                                            std::span<const double> temperature_K, const GreyBodyOptions& options) {
  const std::size_t n = m.rows;
  if (emissivity.size() != n || temperature_K.size() != n)
    return Error{ErrorKind::BadInput, "one emissivity and one temperature per row are needed", "", 0};
  for (std::size_t i = 0; i < n; ++i) {
    if (!(emissivity[i] > 0 && emissivity[i] <= 1))
      return Error{ErrorKind::BadInput, "emissivity of row " + std::to_string(i) + " is not in (0, 1]", "", 0};
    if (!(temperature_K[i] >= 0 && std::isfinite(temperature_K[i])))
      return Error{ErrorKind::BadInput, "temperature of row " + std::to_string(i) + " is not a finite K >= 0", "", 0};
  }
  if (!(options.ambient_K >= 0 && std::isfinite(options.ambient_K)))
    return Error{ErrorKind::BadInput, "the ambient temperature is not a finite K >= 0", "", 0};

  // Only rows of non-zero area take part; `idx` maps the system's unknowns to rows.
  std::vector<std::size_t> idx;
  for (std::size_t i = 0; i < n; ++i)
    if (m.area[i] > 0) idx.push_back(i);
  const std::size_t k = idx.size();
  std::vector<double> unseen(k);  // 1 − Σ_j F_ij: the share of the surrounding
  Lu lu{k, std::vector<double>(k * k, 0.0), {}};
  for (std::size_t r = 0; r < k; ++r) {
    const std::size_t i = idx[r];
    double seen = 0;
    for (std::size_t c = 0; c < k; ++c) {
      const double F = m.F(i, idx[c]);
      seen += F;
      lu.a[r * k + c] = (r == c ? 1.0 : 0.0) - (1 - emissivity[i]) * F;
    }
    unseen[r] = std::max(0.0, 1 - seen);
  }
  if (!lu.factor())
    return Error{ErrorKind::SolverFailure, "the radiosity system is singular", "", 0};

  const double Eamb = kStefanBoltzmann * std::pow(options.ambient_K, 4);
  std::vector<double> J(k);
  for (std::size_t r = 0; r < k; ++r) {
    const std::size_t i = idx[r];
    J[r] = emissivity[i] * kStefanBoltzmann * std::pow(temperature_K[i], 4) + (1 - emissivity[i]) * unseen[r] * Eamb;
  }
  lu.solve(J);

  GreyBodyResult out;
  out.radiosity_W_m2.assign(n, 0.0);
  out.irradiation_W_m2.assign(n, 0.0);
  out.net_flux_W_m2.assign(n, 0.0);
  out.net_power_W.assign(n, 0.0);
  for (std::size_t r = 0; r < k; ++r) {
    const std::size_t i = idx[r];
    double H = unseen[r] * Eamb;
    for (std::size_t c = 0; c < k; ++c) H += m.F(i, idx[c]) * J[c];
    out.radiosity_W_m2[i] = J[r];
    out.irradiation_W_m2[i] = H;
    out.net_flux_W_m2[i] = J[r] - H;
    out.net_power_W[i] = m.area[i] * (J[r] - H);
    out.net_power_sum_W += out.net_power_W[i];
  }
  if (!options.exchange_factors) return out;

  // 𝓕_sj: a unit E_b at s alone (no surrounding); j absorbs ε_j A_j H_j of s's emission A_s ε_s,
  // so A_s 𝓕_sj = ε_j A_j H_j and Σ_j 𝓕_sj = ε_s when nothing escapes.
  out.exchange_factor.assign(n * n, 0.0);
  std::vector<double> b(k);
  for (std::size_t s = 0; s < k; ++s) {
    std::fill(b.begin(), b.end(), 0.0);
    b[s] = emissivity[idx[s]];
    lu.solve(b);
    double row = 0;
    for (std::size_t r = 0; r < k; ++r) {
      const std::size_t j = idx[r];
      double H = 0;
      for (std::size_t c = 0; c < k; ++c) H += m.F(j, idx[c]) * b[c];
      const double X = emissivity[j] * m.area[j] * H / m.area[idx[s]];
      out.exchange_factor[idx[s] * n + j] = X;
      row += X;
    }
    out.exchange_row_error_max = std::max(out.exchange_row_error_max, std::fabs(row - emissivity[idx[s]]));
  }
  return out;
}

}  // namespace cellrad::solver
