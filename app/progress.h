#pragma once
// What a long solve shows and how it stops early: the progress line on stderr, and SIGINT /
// SIGTERM turned into the solver's stop token (the solver itself does no I/O and knows no signals).
#include <cellrad/solver/progressive.h>

#include <CLI/CLI.hpp>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <string>

namespace cellrad::app {

/// Installs handlers for SIGINT and SIGTERM that only store the signal's number in the returned
/// token (the first one wins; a second signal is reported on stderr with write(2) and otherwise
/// ignored, so no write in progress is cut short). They stay installed until the process exits.
[[nodiscard]] const std::atomic<int>& install_stop_handlers();

/// "SIGINT", "SIGTERM", or "signal N".
[[nodiscard]] std::string signal_name(int sig);

/// The exit status after a stop by `sig`: 128 + sig (130 for SIGINT, 143 for SIGTERM), the shell's.
[[nodiscard]] inline int stop_exit_code(int sig) { return 128 + sig; }

/// --progress auto|always|never and --progress-interval, as `solve` and `viewfactors` take them.
struct ProgressArgs {
  std::string mode = "auto";
  double interval_s = -1;  // < 0: 0.25 s on a terminal, 5 s otherwise
};
void add_progress_options(CLI::App& sub, ProgressArgs& a);

/// The progress line on stderr: on a terminal one line refreshed in place (\r), otherwise one
/// plain line per interval. Shots, unshot fraction, shots per second, elapsed time, and the time
/// left, estimated from how fast log(unshot fraction) has fallen over the last 30 s of lines
/// towards log(tolerance) (or from the shot rate towards max_shots, whichever comes first);
/// "unknown" while it cannot be estimated (too early, or the fraction is not falling).
class ProgressLine {
 public:
  ProgressLine(const ProgressArgs& a, bool quiet, double tolerance, std::int64_t max_shots);
  [[nodiscard]] bool enabled() const { return enabled_; }
  [[nodiscard]] double interval_s() const { return interval_s_; }
  void update(const solver::ShotProgress& p);
  /// viewfactors: "column D of T (P %)", elapsed, and the time left at the mean rate so far.
  void update_columns(std::size_t done, std::size_t total, double seconds);
  /// Ends a refreshed line with a newline (nothing otherwise).
  void finish();
  /// The estimate `update` prints, in seconds; < 0 when unknown. For tests of the formula too.
  [[nodiscard]] double seconds_left(const solver::ShotProgress& p) const;

 private:
  void print(const char* line);

  bool enabled_ = false, tty_ = false, open_line_ = false;
  double interval_s_ = 5, tolerance_;
  std::int64_t max_shots_;
  std::deque<solver::ShotProgress> history_;
};

}  // namespace cellrad::app
