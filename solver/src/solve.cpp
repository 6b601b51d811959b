#include <cellrad/solver/solve.h>

namespace cellrad::solver {

Method chosen_method(const partition::FrozenScene& scene, const SolveOptions& options) {
  if (options.method != Method::Auto) return options.method;
  return scene.cells.size() > 1 ? Method::Blocked : Method::Standard;
}

Expected<Solution> solve(const partition::FrozenScene& scene, const SolveOptions& options) {
  return chosen_method(scene, options) == Method::Blocked ? solve_blocked(scene, options.blocked)
                                                          : solve_standard(scene, options.shooting);
}

}  // namespace cellrad::solver
