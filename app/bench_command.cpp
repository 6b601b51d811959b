// `cellrad bench partitions`: solve time against the number of partitions p (the paper's
// sections 4-5, Figure 5). For each p the scene is prepared once, then solved --repeat times;
// the median solve wall time is reported with the run's statistics, as a table and a CSV.
#include "commands.h"

#include <cellrad/export/atomic_file.h>
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/residual.h>
#include <cellrad/solver/solve.h>

#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace cellrad::app {
namespace {

// Residual "auto" computes the O(N²) mean residual only up to this many patches.
constexpr std::size_t kAutoResidualMaxPatches = 12000;

struct BenchArgs {
  std::string scene;
  std::string p_list = "1,2,4,6,8,12,16";
  std::string csv;
  int repeat = 3;
  double patch_size = -1;
  double tolerance = 1e-3;
  std::int64_t max_shots = 10'000'000;
  std::string residual = "auto";
  BlockedArgs blocked;
  int threads = 0;
};

struct Row {
  int p = 1;
  std::string grid;
  std::size_t patches = 0;
  std::uint32_t ppc_min = 0, ppc_max = 0;
  double prepare_s = 0;
  std::string solver;
  std::vector<double> solve_times;
  double solve_s = 0;  // median
  double build_s = 0, shoot_s = 0;  // last run
  std::int64_t shots = 0;
  bool converged = false;
  double unshot_fraction = 0;
  std::uint64_t rays = 0, mask_rays = 0, copies_forwarded = 0, copies_stopped = 0, copies_left_scene = 0;
  double emitted_W = 0, escaped_W = 0, imbalance_W = 0;
  std::optional<double> mean_residual;
  double residual_s = 0;
  std::optional<double> speedup;
};

Expected<std::vector<int>> parse_p_list(const std::string& s) {
  std::vector<int> ps;
  std::stringstream in(s);
  std::string item;
  auto bad = [&s](const std::string& why) {
    return bad_input("", 0, "--p must be a comma-separated list of integers in [1, 4096] (" + why + "), got '" + s + "'");
  };
  if (s.empty()) return bad("empty");
  while (std::getline(in, item, ',')) {
    int v = 0;
    try {
      std::size_t used = 0;
      v = std::stoi(item, &used);
      if (used != item.size()) throw std::invalid_argument("");
    } catch (const std::exception&) {
      return bad("'" + item + "' is not an integer");
    }
    if (v < 1 || v > 4096) return bad(std::to_string(v) + " is out of range");
    if (std::find(ps.begin(), ps.end(), v) != ps.end()) return bad(std::to_string(v) + " is repeated");
    ps.push_back(v);
  }
  if (ps.empty() || s.back() == ',') return bad("empty entry");
  return ps;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::string num(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", x);
  return buf;
}

std::string csv_text(const std::vector<Row>& rows, const BenchArgs& a, int threads) {
  std::string t =
      "p,grid,patches,patches_per_cell_min,patches_per_cell_max,prepare_s,solver,repeat,solve_s,solve_min_s,"
      "solve_max_s,speedup,build_s,shoot_s,shots,converged,unshot_fraction,rays,mask_rays,copies_forwarded,"
      "copies_stopped,copies_left_scene,emitted_W,escaped_W,imbalance_W,mean_residual,residual_s,tolerance,"
      "max_shots,visibility,mask_kind,mask_res,threads\n";
  for (const auto& r : rows) {
    const auto [lo, hi] = std::minmax_element(r.solve_times.begin(), r.solve_times.end());
    const bool blocked = r.solver == "blocked";
    t += std::to_string(r.p) + "," + r.grid + "," + std::to_string(r.patches) + "," + std::to_string(r.ppc_min) + "," +
         std::to_string(r.ppc_max) + "," + num(r.prepare_s) + "," + r.solver + "," +
         std::to_string(r.solve_times.size()) + "," + num(r.solve_s) + "," + num(*lo) + "," + num(*hi) + "," +
         (r.speedup ? num(*r.speedup) : "") + "," + num(r.build_s) + "," + num(r.shoot_s) + "," +
         std::to_string(r.shots) + "," + (r.converged ? "true" : "false") + "," + num(r.unshot_fraction) + "," +
         std::to_string(r.rays) + "," + std::to_string(r.mask_rays) + "," + std::to_string(r.copies_forwarded) + "," +
         std::to_string(r.copies_stopped) + "," + std::to_string(r.copies_left_scene) + "," + num(r.emitted_W) + "," +
         num(r.escaped_W) + "," + num(r.imbalance_W) + "," + (r.mean_residual ? num(*r.mean_residual) : "") + "," +
         (r.mean_residual ? num(r.residual_s) : "") + "," + num(a.tolerance) + "," + std::to_string(a.max_shots) +
         "," + (blocked ? a.blocked.visibility : "") + "," + (blocked && a.blocked.visibility == "masks" ? a.blocked.mask_kind : "") + "," +
         (blocked && a.blocked.visibility == "masks" ? std::to_string(a.blocked.mask_res) : "") + "," + std::to_string(threads) + "\n";
  }
  return t;
}

void print_table(const std::vector<Row>& rows) {
  std::printf("%4s %-7s %7s %13s %6s %9s %9s %9s %7s %9s %11s %10s %9s %8s %8s %10s %10s %9s\n", "p", "grid", "patches",
              "patches/cell", "conv", "shots", "unshot", "solve_s", "speedup", "prepare_s", "rays", "mask_rays",
              "fwd", "stopped", "left", "escaped_W", "imbal_W", "residual");
  for (const auto& r : rows) {
    char ppc[32], sp[16], res[16];
    std::snprintf(ppc, sizeof ppc, "%u-%u", r.ppc_min, r.ppc_max);
    if (r.speedup) std::snprintf(sp, sizeof sp, "%.2f", *r.speedup); else std::snprintf(sp, sizeof sp, "-");
    if (r.mean_residual) std::snprintf(res, sizeof res, "%.4g", *r.mean_residual); else std::snprintf(res, sizeof res, "-");
    std::printf("%4d %-7s %7zu %13s %6s %9lld %9.2e %9.3f %7s %9.3f %11llu %10llu %9llu %8llu %8llu %10.4g %10.2e %9s\n",
                r.p, r.grid.c_str(), r.patches, ppc, r.converged ? "yes" : "NO", static_cast<long long>(r.shots),
                r.unshot_fraction, r.solve_s, sp, r.prepare_s, static_cast<unsigned long long>(r.rays),
                static_cast<unsigned long long>(r.mask_rays), static_cast<unsigned long long>(r.copies_forwarded),
                static_cast<unsigned long long>(r.copies_stopped), static_cast<unsigned long long>(r.copies_left_scene),
                r.escaped_W, r.imbalance_W, res);
  }
}

int run(const BenchArgs& a) {
  auto ps = parse_p_list(a.p_list);
  if (!ps) return fail(ps.error());
  const fs::path scene_path(a.scene);
  std::error_code ec;
  if (!fs::is_regular_file(scene_path, ec)) return fail(bad_input(a.scene, 0, "no such scene file"));
  {
    const exporting::OutputTarget outs[] = {{a.csv, "--csv"}};
    const std::string inputs[] = {a.scene};
    if (auto st = prepare_outputs(outs, inputs); !st) return fail(st.error());
    if (auto st = check_extension(a.csv, "--csv", {".csv"}); !st) return fail(st.error());
  }
  std::optional<tbb::global_control> threads;
  if (a.threads > 0) threads.emplace(tbb::global_control::max_allowed_parallelism, a.threads);
  const int nthreads = a.threads > 0 ? a.threads : tbb::info::default_concurrency();
  using clock = std::chrono::steady_clock;
  auto since = [](clock::time_point t0) { return std::chrono::duration<double>(clock::now() - t0).count(); };

  std::fprintf(stderr, "cellrad bench partitions: %s, p = %s, repeat %d, %d threads\n", scene_path.c_str(),
               a.p_list.c_str(), a.repeat, nthreads);
  std::vector<Row> rows;
  for (const int p : *ps) {
    Row r;
    r.p = p;
    const auto t0 = clock::now();
    pipeline::PrepareOptions popt;
    popt.patch_size = a.patch_size;
    popt.partitions = p;
    auto prepared = pipeline::prepare(scene_path, popt);
    if (!prepared) return fail(prepared.error());
    r.prepare_s = since(t0);
    const auto& scene = prepared->scene;
    r.grid = std::to_string(scene.grid[0]) + "x" + std::to_string(scene.grid[1]) + "x" + std::to_string(scene.grid[2]);
    r.patches = scene.size();
    r.ppc_min = ~0u;
    for (const auto& c : scene.cells) { r.ppc_min = std::min(r.ppc_min, c.size()); r.ppc_max = std::max(r.ppc_max, c.size()); }
    const solver::SolveOptions so{.method = solver::Method::Auto,
                                  .shooting = {.tolerance = a.tolerance, .max_shots = a.max_shots,
                                               .cache_mb = a.blocked.cache_mb, .reuse_rays = !a.blocked.no_ray_reuse},
                                  .blocked = blocked_options(a.blocked, a.tolerance, a.max_shots)};
    r.solver = solver::chosen_method(scene, so) == solver::Method::Blocked ? "blocked" : "standard";

    std::optional<solver::Solution> last;
    for (int k = 0; k < a.repeat; ++k) {
      last.reset();  // free the previous run's solution before the next one
      const auto t1 = clock::now();
      auto sol = solver::solve(scene, so);
      const double s = since(t1);
      if (!sol) return fail(sol.error());
      r.solve_times.push_back(s);
      std::fprintf(stderr, "  p=%-3d run %d/%d: %.3f s, %lld shots%s\n", p, k + 1, a.repeat, s,
                   static_cast<long long>(sol->shots), sol->converged ? "" : " (not converged)");
      last = std::move(*sol);
    }
    const auto& sol = *last;
    r.solve_s = median(r.solve_times);
    r.build_s = sol.stats.build_s;
    r.shoot_s = sol.stats.shoot_s;
    r.shots = sol.shots;
    r.converged = sol.converged;
    r.unshot_fraction = sol.unshot_fraction;
    r.rays = sol.stats.rays;
    r.mask_rays = sol.stats.mask_rays;
    r.copies_forwarded = sol.stats.copies_forwarded;
    r.copies_stopped = sol.stats.copies_stopped;
    r.copies_left_scene = sol.stats.copies_left_scene;
    r.emitted_W = sol.energy.emitted;
    r.escaped_W = sol.energy.escaped;
    r.imbalance_W = sol.energy.imbalance();
    const bool want_residual = a.residual == "on" || (a.residual == "auto" && r.patches <= kAutoResidualMaxPatches);
    if (want_residual) {
      auto res = solver::mean_residual(scene, sol);
      if (!res) return fail(res.error());
      r.mean_residual = res->mean_residual;
      r.residual_s = res->seconds;
      std::fprintf(stderr, "  p=%-3d mean residual %.6g (%.3f s)\n", p, r.mean_residual.value(), r.residual_s);
    }
    rows.push_back(std::move(r));
    // Rewritten (atomically) after every p, so a long sweep that dies keeps the p's it finished.
    if (auto st = exporting::write_text_atomically(a.csv, csv_text(rows, a, nthreads)); !st) return fail(st.error());
  }
  const auto p1 = std::find_if(rows.begin(), rows.end(), [](const Row& r) { return r.p == 1; });
  if (p1 != rows.end())
    for (auto& r : rows) r.speedup = r.solve_s > 0 ? p1->solve_s / r.solve_s : 0.0;
  if (auto st = exporting::write_text_atomically(a.csv, csv_text(rows, a, nthreads)); !st) return fail(st.error());

  std::printf("cellrad bench partitions: %s  (solve_s = median of %d run%s; tolerance %.1e, max shots %lld, %s%s, %d threads)\n",
              scene_path.c_str(), a.repeat, a.repeat == 1 ? "" : "s", a.tolerance, static_cast<long long>(a.max_shots),
              a.blocked.visibility.c_str(),
              a.blocked.visibility == "masks" ? (" " + a.blocked.mask_kind + " " + std::to_string(a.blocked.mask_res) + "x" + std::to_string(a.blocked.mask_res)).c_str() : "",
              nthreads);
  print_table(rows);
  std::printf("wrote %s\n", a.csv.c_str());
  if (std::any_of(rows.begin(), rows.end(), [](const Row& r) { return !r.converged; }))
    std::fprintf(stderr, "cellrad: warning: some runs stopped at --max-shots before reaching the tolerance\n");
  return kExitOk;
}

}  // namespace

Command add_bench(CLI::App& app) {
  auto args = std::make_shared<BenchArgs>();
  auto* bench = app.add_subcommand("bench", "benchmarks");
  bench->require_subcommand(1);
  auto* sub = bench->add_subcommand("partitions", "solve time vs number of partitions p (paper Fig. 5); table + CSV");
  sub->add_option("scene", args->scene, "Wavefront OBJ scene")->required();
  sub->add_option("--p", args->p_list, "comma-separated partition counts; p = 1 uses the standard solver")
      ->default_val("1,2,4,6,8,12,16");
  sub->add_option("--csv", args->csv, "CSV output (written atomically)")->required();
  sub->add_option("--repeat", args->repeat, "solves per p; the median wall time is reported")
      ->default_val(3)->check(CLI::Range(1, 1000));
  sub->add_option("--patch-size", args->patch_size,
                  "longest patch edge in metres; 0 keeps input faces whole (default: bbox diagonal / 40)")
      ->check(finite_in(0, 1e12));
  sub->add_option("--tolerance", args->tolerance, "stop when unshot / emitted power < this")
      ->default_val(1e-3)->check(finite_in(0, 1, true));
  sub->add_option("--max-shots", args->max_shots, "stop after this many shots")
      ->default_val(10'000'000)->check(CLI::PositiveNumber);
  sub->add_option("--residual", args->residual,
                  "mean residual of the last run: on, off, or auto (on when patches <= 12000)")
      ->default_val("auto")->check(CLI::IsMember({"auto", "on", "off"}));
  add_blocked_options(*sub, args->blocked);
  sub->add_option("--threads", args->threads, "worker threads (default 0: all cores)")
      ->default_val(0)->check(CLI::NonNegativeNumber);
  // main() runs the command whose `sub` was parsed: that is the leaf, `bench partitions`.
  return {sub, [args] { return run(*args); }};
}

}  // namespace cellrad::app
