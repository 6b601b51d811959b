// The form-factor accuracy ladder: what each setting costs in time and buys in accuracy.
//   order  --ff-order Q = 1..8 (fixed receiver rule)
//   tol    --ff-tol EPS = 1e-2..1e-10 (adaptive, receiver order 2)
//   vis    --vis-samples S = 1..64 (an obstructed pair, adaptive EPS 1e-6)
// over the golden pairs (catalog formulas Howell C-11 / C-14), a closed cube with each face split
// N×N (5400 patches at N = 30, the performance case) and an obstructed pair (against a
// seeded 10⁷-sample Monte Carlo). Writes one CSV row per (setting, case).
//
//   build/bench/viewfactor_ladder [--out bench/results/viewfactor_ladder.csv] [--cubes 10,30]
//                                 [--threads 0] [--repeat 2] [--max-setting-s 120] [--skip-cube]
//                                 [--only-cube-q1]
// A cube's tolerance sweep stops (rows marked skipped) after a setting that took longer than
// --max-setting-s: every tighter one costs more.
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/area_form_factor.h>

#include <cellrad/testing/catalog.h>

#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

using namespace cellrad;
using namespace cellrad::solver;
namespace fs = std::filesystem;

namespace {

using cellrad::testing::catalog_parallel;
using cellrad::testing::catalog_perpendicular;
using cellrad::testing::ld;
using cellrad::testing::piL;
using cellrad::testing::Poly;

struct Golden {
  Poly r, s;
  double F;
};

std::vector<Golden> golden() {
  std::vector<Golden> g;
  for (auto [a, b, c] : {std::array<double, 3>{1, 1, 1}, {2, 1, 0.5}, {0.3, 3, 1}})
    g.push_back({Poly({{0, 0, 0}, {a, 0, 0}, {a, b, 0}, {0, b, 0}}, 0), Poly({{0, 0, c}, {0, b, c}, {a, b, c}, {a, 0, c}}, 1),
                 catalog_parallel(a, b, c)});
  for (auto [l, w, h] : {std::array<double, 3>{1, 1, 1}, {1, 2, 0.5}, {2, 0.4, 1.5}})
    g.push_back({Poly({{0, 0, 0}, {l, 0, 0}, {l, w, 0}, {0, w, 0}}, 0), Poly({{0, 0, 0}, {0, 0, h}, {l, 0, h}, {l, 0, 0}}, 1),
                 catalog_perpendicular(l, w, h)});
  return g;
}

double cpu_now() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

double wall_now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// Unit cube, every face split n×n, fronts inward; one OBJ group per cube face.
fs::path write_cube(int n) {
  const fs::path p = fs::temp_directory_path() / ("cellrad_cube_" + std::to_string(n) + ".obj");
  std::ofstream f(p);
  f.precision(17);
  int v = 0;
  // Each face: origin o, in-plane axes u, w with u × w pointing inward.
  struct Face { Vec3 o, u, w; const char* name; };
  const Face faces[6] = {{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, "bottom"}, {{0, 0, 1}, {0, 1, 0}, {1, 0, 0}, "top"},
                         {{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, "front"},  {{0, 1, 0}, {1, 0, 0}, {0, 0, 1}, "back"},
                         {{0, 0, 0}, {0, 1, 0}, {0, 0, 1}, "left"},   {{1, 0, 0}, {0, 0, 1}, {0, 1, 0}, "right"}};
  for (const auto& F : faces) {
    f << "g " << F.name << "\n";
    for (int a = 0; a < n; ++a)
      for (int b = 0; b < n; ++b) {
        const double u0 = static_cast<double>(a) / n, u1 = static_cast<double>(a + 1) / n;
        const double w0 = static_cast<double>(b) / n, w1 = static_cast<double>(b + 1) / n;
        for (auto [uu, ww] : {std::pair{u0, w0}, {u1, w0}, {u1, w1}, {u0, w1}}) {
          const Vec3 q = F.o + F.u * uu + F.w * ww;
          f << "v " << q.x << " " << q.y << " " << q.z << "\n";
        }
        f << "f " << v + 1 << " " << v + 2 << " " << v + 3 << " " << v + 4 << "\n";
        v += 4;
      }
  }
  return p;
}

/// Two unit squares 1 apart facing each other with an opaque 0.5 × 0.5 square half way,
/// off-centre (0.1 .. 0.6)², facing down.
fs::path write_obstructed() {
  const fs::path p = fs::temp_directory_path() / "cellrad_obstructed.obj";
  std::ofstream(p) << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                      "v 0 0 1\nv 0 1 1\nv 1 1 1\nv 1 0 1\n"
                      "v 0.1 0.1 0.5\nv 0.1 0.6 0.5\nv 0.6 0.6 0.5\nv 0.6 0.1 0.5\n"
                      "f 1 2 3 4\nf 5 6 7 8\nf 9 10 11 12\n";
  return p;
}

/// Seeded brute-force Monte Carlo of F(bottom → top) with the occluder above: mean and
/// standard error.
std::pair<double, double> obstructed_monte_carlo(std::size_t samples) {
  std::mt19937_64 rng(20240601);
  std::uniform_real_distribution<double> u(0, 1);
  double sum = 0, sum2 = 0;
  for (std::size_t k = 0; k < samples; ++k) {
    const Vec3 x{u(rng), u(rng), 0}, y{u(rng), u(rng), 1};
    const Vec3 d = y - x;
    const Vec3 m = x + d * 0.5;  // where the segment crosses z = 0.5
    const bool blocked = m.x > 0.1 && m.x < 0.6 && m.y > 0.1 && m.y < 0.6;
    const double r2 = dot(d, d);
    const double g = blocked ? 0.0 : d.z * d.z / (std::numbers::pi * r2 * r2);  // A_top = 1
    sum += g;
    sum2 += g * g;
  }
  const double mean = sum / samples, var = sum2 / samples - mean * mean;
  return {mean, std::sqrt(var / samples)};
}

struct Row {
  std::string sweep, setting, kase;
  int order = 0;
  double tol = 0;
  int S = 0;
  double time_s = 0, cpu_s = NAN, time_cold_s = NAN, max_err = NAN, row_sum_err = NAN, recip = NAN, est_max = NAN;
  std::uint64_t evals = 0, rays = 0, not_converged = 0;
};

std::string fmt(double x) {
  if (std::isnan(x)) return "";
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", x);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  fs::path out = "bench/results/viewfactor_ladder.csv";
  std::vector<int> cubes{30};
  int threads = 0, repeat = 2;
  double max_setting_s = 120;
  bool skip_cube = false, only_q1 = false;
  for (int a = 1; a < argc; ++a) {
    const std::string s = argv[a];
    auto next = [&]() -> std::string { return a + 1 < argc ? argv[++a] : ""; };
    if (s == "--out") out = next();
    else if (s == "--cubes" || s == "--cube-n") {
      cubes.clear();
      std::stringstream ss(next());
      for (std::string t; std::getline(ss, t, ',');) cubes.push_back(std::stoi(t));
    } else if (s == "--max-setting-s") max_setting_s = std::stod(next());
    else if (s == "--threads") threads = std::stoi(next());
    else if (s == "--repeat") repeat = std::max(1, std::stoi(next()));
    else if (s == "--skip-cube") skip_cube = true;
    else if (s == "--only-cube-q1") only_q1 = true;
    else {
      std::fprintf(stderr, "usage: %s [--out CSV] [--cubes N,N..] [--threads T] [--repeat R] [--max-setting-s S] [--skip-cube] [--only-cube-q1]\n", argv[0]);
      return 2;
    }
  }
  std::optional<tbb::global_control> gc;
  if (threads > 0) gc.emplace(tbb::global_control::max_allowed_parallelism, threads);
  const int used_threads = threads > 0 ? threads : tbb::info::default_concurrency();

  struct Setting {
    std::string sweep;
    int Q;
    double eps;
    int S;
  };
  std::vector<Setting> settings;
  for (int Q = 1; Q <= 8; ++Q) settings.push_back({"order", Q, 0, 0});
  for (double e : {1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10}) settings.push_back({"tol", 2, e, 0});
  auto name = [](const Setting& s) {
    std::ostringstream o;
    if (s.sweep == "order") o << "Q=" << s.Q;
    else if (s.sweep == "tol") o << "EPS=" << s.eps << " Q=" << s.Q;
    else o << "S=" << s.S << " EPS=" << s.eps << " Q=" << s.Q;
    return o.str();
  };
  std::vector<Row> rows;
  auto emit = [&](const Row& r) {
    rows.push_back(r);
    std::printf("%-6s %-22s %-12s t=%9.4f s (cpu %7.3f, first %7.3f)  err=%-10s rowsum=%-10s recip=%-10s evals=%llu rays=%llu nc=%llu\n",
                r.sweep.c_str(), r.setting.c_str(), r.kase.c_str(), r.time_s, r.cpu_s, r.time_cold_s, fmt(r.max_err).c_str(),
                fmt(r.row_sum_err).c_str(), fmt(r.recip).c_str(), static_cast<unsigned long long>(r.evals),
                static_cast<unsigned long long>(r.rays), static_cast<unsigned long long>(r.not_converged));
    std::fflush(stdout);
  };

  // 1. Golden pairs (single pairs, one thread: the time is the sum over the six pairs).
  const auto G = golden();
  if (!only_q1)
    for (const auto& s : settings) {
      Row r{s.sweep, name(s), "golden6"};
      r.order = s.Q;
      r.tol = s.eps;
      FormFactorOptions o;
      o.order = s.Q;
      o.tolerance = s.eps;
      double best = 1e300, err = 0, est = 0;
      for (int rep = 0; rep < repeat; ++rep) {
        const double t0 = wall_now();
        err = 0;
        est = 0;
        r.evals = 0;
        r.not_converged = 0;
        for (const auto& g : G) {
          const auto f = area_form_factor(g.r.ref(), g.s.ref(), o);
          err = std::max(err, std::fabs(f.F - g.F));
          if (!std::isnan(f.error_estimate)) est = std::max(est, f.error_estimate);
          r.evals += f.method.evaluations;
          r.not_converged += !f.method.converged;
        }
        best = std::min(best, wall_now() - t0);
      }
      r.time_s = best;
      r.max_err = err;
      r.est_max = s.eps > 0 ? est : NAN;
      emit(r);
    }

  // 2. The subdivided cube: the full patch matrix; row sums, reciprocity, and the face-to-face
  //    factors aggregated from it against the catalog.
  for (const int cube_n : skip_cube ? std::vector<int>{} : cubes) {
    const auto path = write_cube(cube_n);
    auto prep = pipeline::prepare(path, {.patch_size = 0, .partitions = 1, .grid = "", .require_emitter = false});
    if (!prep) {
      std::fprintf(stderr, "%s\n", prep.error().to_string().c_str());
      return 1;
    }
    const auto& scene = prep->scene;
    const std::size_t N = scene.size();
    std::printf("cube %dx%d per face: %zu patches, prepare %.3f s\n", cube_n, cube_n, N,
                prep->load_s + prep->mesh_s + prep->partition_s);
    std::vector<std::uint32_t> row(N);
    for (std::size_t p = 0; p < N; ++p) row[p] = static_cast<std::uint32_t>(p);
    // Which cube face each patch is on (its OBJ group, in file order), for the aggregation.
    std::vector<int> face(N);
    for (std::size_t p = 0; p < N; ++p) face[p] = static_cast<int>(prep->input.face_group[scene.source_face[p]]) - 1;
    for (std::size_t p = 0; p < N; ++p)
      if (face[p] < 0 || face[p] > 5) { std::fprintf(stderr, "unexpected group\n"); return 1; }
    const double Fopp = catalog_parallel(1, 1, 1), Fadj = catalog_perpendicular(1, 1, 1);
    bool too_slow = false;
    for (const auto& s : settings) {
      if (only_q1 && !(s.sweep == "order" && s.Q == 1)) continue;
      if (too_slow && s.sweep == "tol") {
        Row r{s.sweep, name(s), "cube" + std::to_string(cube_n) + " (skipped)"};
        r.order = s.Q;
        r.tol = s.eps;
        r.time_s = NAN;
        emit(r);
        continue;
      }
      Row r{s.sweep, name(s), "cube" + std::to_string(cube_n)};
      r.order = s.Q;
      r.tol = s.eps;
      ViewFactorOptions o;
      o.pair.order = s.Q;
      o.pair.tolerance = s.eps;
      // The first run includes faulting in the matrix's pages (N² doubles, 233 MB at N = 5400);
      // later runs reuse them (`reuse`) and measure the computation alone.
      double best = 1e300;
      std::optional<ViewFactorMatrix> m;
      // Slow settings once: their page faults are noise next to their computation.
      const int reps = s.sweep == "tol" && s.eps < 1e-4 ? 1 : repeat;
      for (int rep = 0; rep < reps; ++rep) {
        const double t0 = wall_now(), c0 = cpu_now();
        auto res = view_factor_matrix(scene, row, N, o, m ? &*m : nullptr);
        const double t = wall_now() - t0, c = cpu_now() - c0;
        if (!res) { std::fprintf(stderr, "%s\n", res.error().to_string().c_str()); return 1; }
        if (rep == 0) r.time_cold_s = t;
        if (t < best) r.cpu_s = c;
        best = std::min(best, t);
        m.emplace(std::move(res.value()));
      }
      r.time_s = best;
      if (s.sweep == "tol" && r.time_cold_s > max_setting_s) too_slow = true;
      double rs = 0, recip = 0, est = 0;
      std::vector<double> rowsum(N, 0.0);
      for (std::size_t J = 0; J < N; ++J)
        for (std::size_t I = 0; I < N; ++I) rowsum[I] += m->exchange[J * N + I];
      for (std::size_t I = 0; I < N; ++I) rs = std::max(rs, std::fabs(rowsum[I] / m->area[I] - 1));
      for (std::size_t J = 0; J < N; ++J)
        for (std::size_t I = J + 1; I < N; ++I) {
          const double a = m->exchange[J * N + I], b = m->exchange[I * N + J], mx = std::max(a, b);
          if (mx > 0) recip = std::max(recip, std::fabs(a - b) / mx);
        }
      for (const double e : m->row_error_max) est = std::max(est, e);  // adaptive: per row
      // Face-to-face: A_f F_fg = Σ_{i∈f, j∈g} A_i F_ij.
      double agg[6][6] = {}, farea[6] = {};
      for (std::size_t I = 0; I < N; ++I) farea[face[I]] += m->area[I];
      for (std::size_t J = 0; J < N; ++J)
        for (std::size_t I = 0; I < N; ++I) agg[face[I]][face[J]] += m->exchange[J * N + I];
      double err = 0;
      for (int f = 0; f < 6; ++f)
        for (int g = 0; g < 6; ++g) {
          if (f == g) continue;
          const bool opposite = (f / 2 == g / 2);
          err = std::max(err, std::fabs(agg[f][g] / farea[f] - (opposite ? Fopp : Fadj)));
        }
      r.max_err = err;
      r.row_sum_err = rs;
      r.recip = recip;
      r.est_max = m->error.empty() ? NAN : est;
      r.evals = m->stats.evaluations;
      r.rays = m->stats.rays;
      r.not_converged = m->stats.not_converged_pairs;
      emit(r);
    }
  }

  // 3. Visibility samples on the obstructed pair (adaptive EPS 1e-6, order 2).
  if (!only_q1) {
    const auto [mc, se] = obstructed_monte_carlo(10'000'000);
    std::printf("obstructed pair: Monte Carlo F = %.7f ± %.1e (10^7 samples)\n", mc, se);
    auto prep = pipeline::prepare(write_obstructed(), {.patch_size = 0, .partitions = 1, .grid = "", .require_emitter = false});
    if (!prep) return 1;
    const auto& scene = prep->scene;
    std::vector<std::uint32_t> row(scene.size());
    for (std::size_t p = 0; p < scene.size(); ++p) row[p] = scene.source_face[p];
    for (int S : {1, 2, 4, 8, 16, 32, 64}) {
      Setting st{"vis", 2, 1e-6, S};
      Row r{"vis", name(st), "obstructed"};
      r.order = 2;
      r.tol = 1e-6;
      r.S = S;
      ViewFactorOptions o;
      o.pair.order = 2;
      o.pair.tolerance = 1e-6;
      o.pair.vis_samples = S;
      o.pair_methods = true;  // keeps F_error(0, 1)
      const double t0 = wall_now();
      auto m = view_factor_matrix(scene, row, 3, o);
      r.time_s = wall_now() - t0;
      if (!m) return 1;
      r.max_err = std::fabs(m->F(0, 1) - mc);
      r.est_max = m->F_error(0, 1);
      r.rays = m->stats.rays;
      r.evals = m->stats.evaluations;
      emit(r);
    }
  }

  fs::create_directories(out.parent_path().empty() ? fs::path(".") : out.parent_path());
  std::ofstream csv(out);
  csv << "# cellrad bench/viewfactor_ladder, threads=" << used_threads << ", repeat=" << repeat
      << " (time_s: best run; time_first_run_s includes faulting in the N^2 matrix); cubes split NxN per face; golden6 = Howell C-11 (1x1x1, 2x1x0.5, 0.3x3x1) + C-14 (1x1x1, 1x2x0.5, 2x0.4x1.5);"
         " cube error = face-to-face factors aggregated from the patch matrix vs the catalog;"
         " obstructed error vs a seeded 1e7-sample Monte Carlo\n";
  csv << "sweep,setting,case,order,tol,vis_samples,time_s,cpu_s,time_first_run_s,max_error_vs_analytic,max_row_sum_error,"
         "max_reciprocity_rel,max_error_estimate,evaluations,rays,not_converged\n";
  for (const auto& r : rows)
    csv << r.sweep << ",\"" << r.setting << "\"," << r.kase << "," << r.order << "," << fmt(r.tol) << "," << r.S << ","
        << fmt(r.time_s) << "," << fmt(r.cpu_s) << "," << fmt(r.time_cold_s) << "," << fmt(r.max_err) << "," << fmt(r.row_sum_err) << "," << fmt(r.recip) << ","
        << fmt(r.est_max) << "," << r.evals << "," << r.rays << "," << r.not_converged << "\n";
  std::printf("wrote %s\n", out.c_str());
  return 0;
}
