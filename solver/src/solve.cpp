#include <cellrad/solver/solve.h>

namespace cellrad::solver {

Method chosen_method(const partition::FrozenScene& scene, const SolveOptions& options) {
  if (options.method != Method::Auto) return options.method;
  return scene.cells.size() > 1 ? Method::Blocked : Method::Standard;
}

Expected<Solution> solve(const partition::FrozenScene& scene, const SolveOptions& options) {
  if (chosen_method(scene, options) == Method::Blocked && options.shooting.shadows == Shadows::Exact)
    return bad_input("", 0,
                     "exact shadows are not yet available in the blocked solver (its cells see only their own "
                     "geometry); use --solver standard, or one cell");
  return chosen_method(scene, options) == Method::Blocked ? solve_blocked(scene, options.blocked)
                                                          : solve_standard(scene, options.shooting);
}

}  // namespace cellrad::solver
