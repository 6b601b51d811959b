#include "shooting_state.h"

#include <cmath>
#include <string>

namespace cellrad::solver::detail {
namespace {

/// B = shot + unshot is formed in `sol.radiosity` (which held the shot radiosity during the
/// solve), grey solutions get three identical bands, the ledger is assembled (averaged over the
/// solved bands), and a radiosity that is not finite and >= 0 is a solver failure.
Status finish_solution(const partition::FrozenScene& s, Solution& sol, const std::array<CompensatedSum, 3>& emitted,
                       const std::array<CompensatedSum, 3>& absorbed, const std::array<CompensatedSum, 3>& escaped,
                       const std::array<double, 3>& in_flight) {
  const int bands = sol.bands;
  const std::size_t n = s.size();
  for (int b = 0; b < bands; ++b)  // during the solve `radiosity` held what was already shot
    for (std::size_t i = 0; i < n; ++i) sol.radiosity[b][i] += sol.unshot[b][i];
  for (int b = bands; b < 3; ++b) {  // grey: copy band 0 so consumers always see RGB
    sol.radiosity[b] = sol.radiosity[0];
    sol.unshot[b] = sol.unshot[0];
    sol.irradiance[b] = sol.irradiance[0];
  }
  for (int b = 0; b < bands; ++b) {
    CompensatedSum unshot;
    for (std::size_t i = 0; i < n; ++i) unshot.add(sol.unshot[b][i] * s.area[i]);
    sol.energy.emitted += emitted[b].value() / bands;
    sol.energy.absorbed += absorbed[b].value() / bands;
    sol.energy.escaped += escaped[b].value() / bands;
    sol.energy.unshot += unshot.value() / bands;
    sol.energy.in_flight += in_flight[b] / bands;
  }
  for (int b = 0; b < 3; ++b)
    for (std::size_t i = 0; i < n; ++i)
      if (!std::isfinite(sol.radiosity[b][i]) || sol.radiosity[b][i] < 0)
        return Error{ErrorKind::SolverFailure,
                     "radiosity of patch " + std::to_string(i) + " is not finite and >= 0", "", 0};
  return {};
}

}  // namespace

Status check_tolerance(double tolerance) {
  if (!(tolerance >= 0) || !std::isfinite(tolerance))
    return bad_input("", 0, "--tolerance must be a finite number >= 0");
  return {};
}

ShootingRun::ShootingRun(const partition::FrozenScene& scene)
    : s(scene), shots{scene, sol.unshot, sol.radiosity, sol.irradiance, power, scene.bands} {
  const std::size_t n = s.size();
  const int bands = s.bands;
  sol.bands = bands;
  for (int b = 0; b < bands; ++b) {
    sol.radiosity[b].assign(n, 0.0);  // shot so far (see ShotState)
    sol.unshot[b] = s.emission[b];
    sol.irradiance[b].assign(n, 0.0);
  }
  for (int b = 0; b < bands; ++b) {
    for (std::size_t i = 0; i < n; ++i) emitted[b].add(s.emission[b][i] * s.area[i]);
    emitted_total += emitted[b].value();
  }
  power.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    double dB = 0;
    for (int b = 0; b < bands; ++b) dB += sol.unshot[b][i];
    power[i] = dB * s.area[i];
  }
}

Expected<Solution> ShootingRun::snapshot(const std::array<double, 3>& in_flight) const {
  Solution copy = sol;
  if (auto st = finish_solution(s, copy, emitted, absorbed, escaped, in_flight); !st) return st.error();
  return copy;
}

Expected<Solution> ShootingRun::finish(std::chrono::steady_clock::time_point started, double build_s,
                                       const std::array<double, 3>& in_flight) {
  sol.stats.build_s = build_s;
  sol.stats.shoot_s = seconds_since(started) - build_s;
  if (auto st = finish_solution(s, sol, emitted, absorbed, escaped, in_flight); !st) return st.error();
  return std::move(sol);
}

}  // namespace cellrad::solver::detail
