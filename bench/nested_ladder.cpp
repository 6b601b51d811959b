// A nested mesh ladder for a Richardson reference (issue 14): the a-priori adaptive mesh of SCENE
// from diagonal / DIVISIONS (one direct level with the concave edges, exact-shadow marking,
// --adaptive-target TARGET), then every patch split into four LEVELS times (split_patches with all
// marked), so the meshes h, h/2, h/4 are nested and graded alike; each solved with exact shadows to
// TOLERANCE. Writes OUT_<k>.csv (kind,name,absorbed_W: per group, band mean, W) for k = 0..LEVELS,
// the rows bench/richardson.py and bench/group_error.py read.
//   nested_ladder SCENE DIVISIONS LEVELS TOLERANCE TARGET OUT
#include <cellrad/pipeline/prepare.h>
#include <cellrad/pipeline/refine.h>
#include <cellrad/solver/solve.h>

#include "group_csv.h"

#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

using namespace cellrad;

int main(int argc, char** argv) {
  if (argc != 7) {
    std::fprintf(stderr, "usage: %s SCENE DIVISIONS LEVELS TOLERANCE TARGET OUT\n", argv[0]);
    return 2;
  }
  const double divisions = std::stod(argv[2]), tolerance = std::stod(argv[4]), target = std::stod(argv[5]);
  const int levels = std::stoi(argv[3]);
  const std::string out = argv[6];
  auto p = pipeline::prepare(argv[1], {.patch_size = -1, .patch_divisions = divisions, .partitions = 1});
  if (!p) {
    std::fprintf(stderr, "%s\n", p.error().to_string().c_str());
    return 1;
  }
  auto solve = [&](const partition::FrozenScene& s, double t) {
    solver::SolveOptions o;
    o.shooting.tolerance = t > 0 ? t : tolerance;
    o.shooting.shadows = solver::Shadows::Exact;
    return solver::solve(s, o);
  };
  pipeline::RefineOptions ro{.target = target, .max_levels = 1, .mode = pipeline::RefineMode::APriori, .corner_levels = 1};
  ro.variation.ray_visibility = false;
  // The a-priori mesh only: its one solve is a loose one, thrown away.
  auto r = pipeline::solve_adaptive(p->input, p->scene, ro, [&](const partition::FrozenScene& s, double) { return solve(s, 0.5); });
  if (!r) {
    std::fprintf(stderr, "%s\n", r.error().to_string().c_str());
    return 1;
  }
  partition::FrozenScene scene = std::move(r->scene);
  for (int k = 0; k <= levels; ++k) {
    if (k > 0) scene = pipeline::split_patches(scene, std::vector<std::uint8_t>(scene.size(), 1));
    const auto t0 = std::chrono::steady_clock::now();
    auto sol = solve(scene, tolerance);
    if (!sol) {
      std::fprintf(stderr, "%s\n", sol.error().to_string().c_str());
      return 1;
    }
    cellrad::bench::write_group_csv(out + "_" + std::to_string(k) + ".csv", p->input, scene, sol->irradiance);
    std::printf("level %d: %zu patches, %lld shots, unshot %.3g, %.1f s\n", k, scene.size(), static_cast<long long>(sol->shots),
                sol->unshot_fraction, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    std::fflush(stdout);
  }
  return 0;
}
