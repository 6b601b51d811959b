#pragma once
// The solver's one entry: progressive radiosity on a frozen scene, by the method the scene and the
// options call for.
#include <cellrad/core/expected.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/blocked.h>
#include <cellrad/solver/progressive.h>

namespace cellrad::solver {

enum class Method {
  Auto,      // Blocked when the scene has more than one cell, else Standard
  Standard,  // the paper's Figure 1 over the whole scene (solve_standard)
  Blocked,   // the paper's Figure 3: cells in turn, copies between them (solve_blocked)
};

struct SolveOptions {
  Method method = Method::Auto;
  ShootingOptions shooting;  // read by Standard: tolerance (unshot / emitted power), max shots,
                             // row cache (MiB), ray re-use, row batches
  BlockedOptions blocked;    // read by Blocked: the same stopping and cache fields, and the cell
                             // visibility (exact, portal or octahedral masks, R×R texels)
};

/// The method `solve` runs: options.method, or for Auto the rule above.
[[nodiscard]] Method chosen_method(const partition::FrozenScene& scene, const SolveOptions& options);

/// Solves `scene` by chosen_method(scene, options). With one cell both methods give bitwise the
/// same radiosity and energies (a pair's visibility ray is cast in one direction whichever asks).
[[nodiscard]] Expected<Solution> solve(const partition::FrozenScene& scene, const SolveOptions& options = {});

}  // namespace cellrad::solver
