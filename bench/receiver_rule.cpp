// The receiver's point rule against the area-averaged rule (issue 14, round 5): one mesh of SCENE
// (uniform from diagonal / DIVISIONS, split: that mesh with every patch split into four LEVELS
// times, or the a-priori adaptive mesh with exact marking at TARGET,
// LEVELS direct levels, CORNER concave-edge levels), its exact-shadow coupling with the centroid
// rule (solver::exact_shadow_coupling) and with the area-averaged rule (area_averaged_coupling),
// each solved densely to 1e-13 (no convergence error). Writes OUT_centroid.csv and OUT_averaged.csv
// (kind,name,absorbed_W per group, band mean) for bench/group_error.py and bench/richardson.py, and
// prints per rule the closure Σ_j A_j M_ji / A_i over the shooters (1 in a closed scene).
// ORDER (default 2) is the averaged rule's n × n Gauss cubature per receiver.
//   receiver_rule SCENE DIVISIONS uniform|apriori|split TARGET LEVELS CORNER OUT [centroid|averaged|both [ORDER]]
#include <cellrad/pipeline/prepare.h>
#include <cellrad/pipeline/refine.h>
#include <cellrad/pipeline/refine_reference.h>
#include <cellrad/solver/solve.h>

#include "group_csv.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

using namespace cellrad;

int main(int argc, char** argv) {
  if (argc < 8 || argc > 10) {
    std::fprintf(stderr, "usage: %s SCENE DIVISIONS uniform|apriori|split TARGET LEVELS CORNER OUT [centroid|averaged|both [ORDER]]\n", argv[0]);
    return 2;
  }
  // Checked number arguments: a bad one is named and exits 2 (std::stod would throw and abort).
  auto number = [&](int k, double lo, double hi) {
    char* end = nullptr;
    const double v = std::strtod(argv[k], &end);
    if (end == argv[k] || *end != '\0' || !std::isfinite(v) || v < lo || v > hi) {
      std::fprintf(stderr, "%s: argument %d '%s' is not a number in [%g, %g]\n", argv[0], k, argv[k], lo, hi);
      std::exit(2);
    }
    return v;
  };
  const double divisions = number(2, 1, 1e4), target = number(4, 0, 1);
  const std::string mode = argv[3], out = argv[7], which = argc >= 9 ? argv[8] : "both";
  const int order = argc == 10 ? static_cast<int>(number(9, 1, 16)) : 2;
  const int levels = static_cast<int>(number(5, 0, 12)), corner = static_cast<int>(number(6, 0, 12));
  if (mode != "uniform" && mode != "apriori" && mode != "split") {
    std::fprintf(stderr, "%s: mode '%s' is not uniform, apriori or split\n", argv[0], mode.c_str());
    return 2;
  }
  if (which != "both" && which != "centroid" && which != "averaged") {
    std::fprintf(stderr, "%s: rule '%s' is not centroid, averaged or both\n", argv[0], which.c_str());
    return 2;
  }
  auto p = pipeline::prepare(argv[1], {.patch_size = -1, .patch_divisions = divisions, .partitions = 1});
  if (!p) {
    std::fprintf(stderr, "%s\n", p.error().to_string().c_str());
    return 1;
  }
  partition::FrozenScene scene = p->scene;
  if (mode == "apriori") {
    pipeline::RefineOptions ro{.target = target, .max_levels = levels, .mode = pipeline::RefineMode::APriori,
                               .corner_levels = corner};
    ro.variation.ray_visibility = false;
    auto r = pipeline::solve_adaptive(p->input, p->scene, ro, [&](const partition::FrozenScene& s, double) {
      solver::SolveOptions o;
      o.shooting.tolerance = 0.5;
      o.shooting.shadows = solver::Shadows::Exact;
      return solver::solve(s, o);
    });
    if (!r) {
      std::fprintf(stderr, "%s\n", r.error().to_string().c_str());
      return 1;
    }
    scene = std::move(r->scene);
  } else if (mode == "split") {  // the uniform mesh with every patch split into four LEVELS times (nested)
    for (int k = 0; k < levels; ++k) scene = pipeline::split_patches(scene, std::vector<std::uint8_t>(scene.size(), 1));
  }
  const std::size_t N = scene.size();
  std::printf("%s %s diag/%g: %zu patches, %zu receiver points at most\n", argv[1], mode.c_str(), divisions, N,
              pipeline::receiver_points(scene, order).max_points());
  for (const std::string rule : {"centroid", "averaged"}) {
    if (which != "both" && which != rule) continue;
    const auto t0 = std::chrono::steady_clock::now();
    auto M = rule == "centroid" ? solver::exact_shadow_coupling(scene) : pipeline::area_averaged_coupling(scene, order);
    if (!M) {
      std::fprintf(stderr, "%s\n", M.error().to_string().c_str());
      return 1;
    }
    const double t_build = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    double lo = 1e300, hi = -1e300, mean = 0;
    for (std::size_t i = 0; i < N; ++i) {
      double sum = 0;
      for (std::size_t j = 0; j < N; ++j) sum += scene.area[j] * (*M)[j * N + i];
      const double c = sum / scene.area[i];
      lo = std::min(lo, c), hi = std::max(hi, c), mean += c / double(N);
    }
    const auto sol = pipeline::solve_dense(scene, *M);
    if (!sol.converged) {  // its group powers would carry a convergence error: no CSV
      std::fprintf(stderr, "%s: the %s rule's dense solve did not converge in %d iterations\n", argv[0], rule.c_str(),
                   sol.iterations);
      return 1;
    }
    const double t_all = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    cellrad::bench::write_group_csv(out + "_" + rule + ".csv", p->input, scene, sol.irradiance);
    std::printf("%s: coupling %.1f s, solve %d iterations (converged %d), total %.1f s; closure min %.6f mean %.6f max %.6f\n",
                rule.c_str(), t_build, sol.iterations, int(sol.converged), t_all, lo, mean, hi);
    std::fflush(stdout);
  }
  return 0;
}
