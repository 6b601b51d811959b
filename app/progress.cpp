#include "progress.h"

#include "commands.h"

#include <cmath>
#include <csignal>
#include <cstdio>
#include <unistd.h>

namespace cellrad::app {
namespace {

std::atomic<int> g_stop{0};
static_assert(std::atomic<int>::is_always_lock_free, "the stop token is stored from a signal handler");

extern "C" void on_stop_signal(int sig) {
  int none = 0;
  if (!g_stop.compare_exchange_strong(none, sig)) {
    static constexpr char msg[] = "\ncellrad: already stopping; the current state is being written\n";
    [[maybe_unused]] const auto n = ::write(STDERR_FILENO, msg, sizeof msg - 1);
  }
}

/// "12 s", "3.4 min", "2.1 h": at most 3 significant digits.
std::string duration_text(double s) {
  char b[32];
  if (s < 100) std::snprintf(b, sizeof b, "%.3g s", s);
  else if (s < 6000) std::snprintf(b, sizeof b, "%.3g min", s / 60);
  else std::snprintf(b, sizeof b, "%.3g h", s / 3600);
  return b;
}

}  // namespace

const std::atomic<int>& install_stop_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
  return g_stop;
}

std::string signal_name(int sig) {
  if (sig == SIGINT) return "SIGINT";
  if (sig == SIGTERM) return "SIGTERM";
  return "signal " + std::to_string(sig);
}

void add_progress_options(CLI::App& sub, ProgressArgs& a) {
  sub.add_option("--progress", a.mode,
                 "progress on stderr: auto (when not --quiet), always, never; a refreshed line on a terminal, "
                 "else one line per interval")
      ->default_val("auto")->check(CLI::IsMember({"auto", "always", "never"}));
  sub.add_option("--progress-interval", a.interval_s,
                 "seconds between progress lines (default: 0.25 on a terminal, 5 otherwise)")
      ->check(finite_in(0.001, 86400));
}

ProgressLine::ProgressLine(const ProgressArgs& a, bool quiet, double tolerance, std::int64_t max_shots)
    : tty_(::isatty(STDERR_FILENO) == 1), tolerance_(tolerance), max_shots_(max_shots) {
  enabled_ = a.mode == "always" || (a.mode == "auto" && !quiet);
  interval_s_ = a.interval_s > 0 ? a.interval_s : (tty_ ? 0.25 : 5.0);
}

double ProgressLine::seconds_left(const solver::ShotProgress& p) const {
  if (history_.empty()) return -1;
  const auto& old = history_.front();
  const double dt = p.seconds - old.seconds;
  if (!(dt > 0) || p.shots <= old.shots) return -1;
  double left = -1;
  // The unshot fraction falls roughly geometrically: extrapolate log(fraction) to log(tolerance).
  if (tolerance_ > 0 && p.unshot_fraction > 0 && old.unshot_fraction > p.unshot_fraction) {
    const double rate = (std::log(old.unshot_fraction) - std::log(p.unshot_fraction)) / dt;  // per second
    left = std::max(0.0, std::log(p.unshot_fraction / tolerance_) / rate);
  }
  const double shots_per_s = double(p.shots - old.shots) / dt;
  const double to_max = double(max_shots_ - p.shots) / shots_per_s;
  if (left < 0 || to_max < left) left = to_max;
  return std::isfinite(left) ? left : -1;
}

void ProgressLine::update(const solver::ShotProgress& p) {
  if (!enabled_) return;
  while (!history_.empty() && p.seconds - history_.front().seconds > 30 && history_.size() > 1) history_.pop_front();
  const double left = seconds_left(p);
  const double rate = p.seconds > 0 ? double(p.shots) / p.seconds : 0;
  char line[256];
  std::snprintf(line, sizeof line, "cellrad: shot %lld  unshot %.3e  %.4g shots/s  elapsed %s  left %s",
                static_cast<long long>(p.shots), p.unshot_fraction, rate, duration_text(p.seconds).c_str(),
                left < 0 ? "unknown" : ("~" + duration_text(left)).c_str());
  print(line);
  history_.push_back(p);
}

void ProgressLine::update_columns(std::size_t done, std::size_t total, double seconds) {
  if (!enabled_) return;
  const double left = done > 0 ? seconds * double(total - done) / double(done) : -1;
  char line[256];
  std::snprintf(line, sizeof line, "cellrad: column %zu of %zu (%.3g %%)  elapsed %s  left %s", done, total,
                total > 0 ? 100.0 * double(done) / double(total) : 100.0, duration_text(seconds).c_str(),
                left < 0 ? "unknown" : ("~" + duration_text(left)).c_str());
  print(line);
}

void ProgressLine::print(const char* line) {
  if (tty_) {
    std::fprintf(stderr, "\r%s\033[K", line);  // \033[K: clear what a longer previous line left
    open_line_ = true;
  } else {
    std::fprintf(stderr, "%s\n", line);
  }
  std::fflush(stderr);
}

void ProgressLine::finish() {
  if (open_line_) std::fputc('\n', stderr);
  open_line_ = false;
}

}  // namespace cellrad::app
