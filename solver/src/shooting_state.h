#pragma once
// Internal: the start and the finish every shooting solve shares (standard and blocked): the
// initial radiosity and unshot radiosity, the power ledger, the shooter powers, and at the end the
// Solution with its energy ledger.
#include <cellrad/core/expected.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/progressive.h>

#include <array>
#include <chrono>
#include <vector>

#include "coupling.h"

namespace cellrad::solver::detail {

/// "--tolerance must be a finite number >= 0" unless it is.
[[nodiscard]] Status check_tolerance(double tolerance);

/// One solve's state from its first shot to its Solution. At the start every patch's unshot
/// radiosity is its emission and nothing is shot; the scene's grey-or-colour band count is the
/// number of bands solved. Not movable: `shots` refers into it.
class ShootingRun {
 public:
  explicit ShootingRun(const partition::FrozenScene& s);
  ShootingRun(const ShootingRun&) = delete;
  ShootingRun& operator=(const ShootingRun&) = delete;

  /// Unshot power over emitted power, the convergence measure (0 when nothing is emitted).
  [[nodiscard]] double fraction(double unshot_power) const {
    return emitted_total > 0 ? unshot_power / emitted_total : 0.0;
  }
  /// Ends the solve: the timings (build_s of the `started` wall time was spent building), then
  /// finish_solution with `in_flight` W per band still travelling. The run is spent afterwards.
  [[nodiscard]] Expected<Solution> finish(std::chrono::steady_clock::time_point started, double build_s,
                                          const std::array<double, 3>& in_flight = {});

  /// Between two shots, with sol.shots and sol.unshot_fraction current: calls the monitor's
  /// on_progress when it is due (`in_flight()`: the W per band travelling, for its state), and
  /// returns true (setting sol.stopped) when its stop token is set. Without a monitor: false.
  template <class InFlight>
  [[nodiscard]] bool poll(const SolveMonitor* m, const InFlight& in_flight) {
    if (!m) return false;
    if (m->on_progress && sol.shots != last_progress_shots_) {
      const bool by_count = m->every_shots > 0 && sol.shots % m->every_shots == 0;
      const auto now = std::chrono::steady_clock::now();
      if (by_count || (m->every_s > 0 && std::chrono::duration<double>(now - last_progress_).count() >= m->every_s)) {
        last_progress_ = now;
        last_progress_shots_ = sol.shots;
        const ShotProgress p{sol.shots, sol.unshot_fraction, std::chrono::duration<double>(now - started_).count()};
        m->on_progress(p, [&]() { return snapshot(in_flight()); });
      }
    }
    // After the call: a stop it asked for ends the solve at this very shot.
    if (m->stop && m->stop->load(std::memory_order_relaxed) != 0) return sol.stopped = true;
    return false;
  }

  /// The Solution the solve would return if it ended now (the run itself is unchanged).
  [[nodiscard]] Expected<Solution> snapshot(const std::array<double, 3>& in_flight) const;

  const partition::FrozenScene& s;
  Solution sol;
  std::vector<double> power;  // Σ_b ΔB_b · A per patch, W: what the shooter selection scans
  std::array<CompensatedSum, 3> emitted, absorbed, escaped;  // W per band
  double emitted_total = 0;   // Σ over bands, W
  ShotState shots;

 private:
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now(), last_progress_ = started_;
  std::int64_t last_progress_shots_ = 0;
};

[[nodiscard]] inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace cellrad::solver::detail
