#pragma once
// Adaptive subdivision at shadow boundaries and irradiance gradients (issue 14), and the error
// estimate every solve reports. A solve's strongest shooters are evaluated at each receiver's
// corners as well as its centroid (point-to-polygon factor times a visibility ray); receivers whose
// samples disagree beyond the target are split into four by their edge midpoints (in the frozen
// arrays, inside their cell and input face), and the scene is solved again, for a bounded number
// of levels. The split is in doubles on frozen patches: no CGAL here, the solver sees flat arrays.
#include <cellrad/core/expected.h>
#include <cellrad/meshing/scene.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/progressive.h>
#include <cellrad/solver/solve.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace cellrad::pipeline {

struct VariationOptions {
  int shooters = 24;  // the strongest patches by radiosity power B·A (band mean) evaluated at every
                      // receiver's samples; every emitter patch counts among them first
  bool ray_visibility = true;  // the solve's shadows are rays: the visibility part is estimated
};

/// Per patch, what the strongest shooters deliver across it, and the error estimate from it.
struct Variation {
  std::vector<double> centre;        // H(centroid) from the shooters evaluated (with visibility), W/m²
  std::vector<double> spread;        // the centroid rule's estimated error, W/m²: the larger of |mean of
                                     // the corner samples' H − H(centroid)| (a third of it where
                                     // visibility agrees) and the solution's own irradiance at the
                                     // corners against the patch's (tol::kNeighbourCurvatureShare)
  std::vector<double> vis_power;     // ray mode: Σ_s B_s F_s(centroid) × the fraction of rays from the
                                     // centroid to s's corners that disagree with the centroid ray, W/m²
  std::vector<std::uint8_t> shadow;  // 1: some shooter is visible from some samples, not from others
                                     // (or, ray mode, some of its corners from the centroid, not others)
  std::vector<std::uint32_t> group;  // the patch's input group
  std::size_t shooters = 0;          // shooters evaluated
  std::uint64_t rays = 0;            // visibility rays cast
  double seconds = 0;
};

/// The variation of the shot light across each patch of `scene` under `solution`.
[[nodiscard]] Expected<Variation> irradiance_variation(const meshing::InputScene& input,
                                                       const partition::FrozenScene& scene,
                                                       const solver::Solution& solution,
                                                       const VariationOptions& options = {});

/// A solve's own error estimate, as relative errors of a group's absorbed power (the sweep's
/// worst group power error), each the largest over the groups:
///   convergence    = per group, a bound on the power the unshot light can still add to it (each
///                    patch's unshot power × the unoccluded factor from its centroid to the group's
///                    input faces, plus the reflected rest × the largest such factor from any patch,
///                    a geometric series in the largest ρ; × the group's largest 1 − ρ) / its
///                    absorbed power;
///   discretisation = Σ_i A_i (1 − ρ_i) spread_i over the group's patches / the group's absorbed power;
///   visibility     = the same with vis_power (ray mode only: pairs whose corner samples disagree);
///   total          = the largest over groups of the sum of the three for that group.
struct ErrorEstimate {
  double convergence = 0, discretisation = 0, visibility = 0, total = 0;
  std::string worst_group;  // the group whose total is `total`
  double seconds = 0;       // wall time of estimate_error (the convergence bound's factors)
};

[[nodiscard]] ErrorEstimate estimate_error(const meshing::InputScene& input, const partition::FrozenScene& scene,
                                           const solver::Solution& solution, const Variation& variation);

/// Which patches to split: per group, the patches with the largest A_i (1 − ρ_i) spread_i
/// until what is left unmarked is within `target` of the group's absorbed power (the solution's,
/// or the shooters' sampled at the centroids when larger: a group the solve has not lit yet);
/// never one below (diagonal / tol::kMinDivision)²: such a patch is counted in at_min_size and its
/// error stays in what is left unmarked.
struct Marks {
  std::vector<std::uint8_t> split;        // per patch
  std::size_t shadow_boundary = 0;        // marked: samples disagree in visibility
  std::size_t gradient = 0;               // marked: irradiance varies, visibility agrees
  std::size_t at_min_size = 0;            // would be marked, but already at the smallest size
  std::size_t smooth = 0;                 // left whole: the group's budget holds without them
  std::size_t corner = 0;                 // marked only for lying at a concave edge (corner_levels)
};
[[nodiscard]] Marks mark_patches(const partition::FrozenScene& scene, const solver::Solution& solution,
                                 const Variation& variation, double target);

/// What split_patches did.
struct SplitStats {
  std::size_t parents = 0, children = 0;
  std::size_t points_added = 0;
  std::size_t kept_flat = 0;  // marked parents left whole: a child would have had no area
};

/// `scene` with each marked patch replaced by its children: a triangle or a quadrilateral into
/// four by its edge midpoints (and the quadrilateral's centre), an n-gon into n quadrilaterals
/// about its vertex centre. Children keep the parent's cell (each cell's range stays contiguous),
/// input face, material, normal and corner order; their areas sum to the parent's within
/// tol::kSplitAreaRel. Midpoints of an edge shared by two split patches are one shared point.
[[nodiscard]] partition::FrozenScene split_patches(const partition::FrozenScene& scene,
                                                   const std::vector<std::uint8_t>& split, SplitStats* stats = nullptr);

/// How the levels are marked.
enum class RefineMode {
  /// Before any full solve: each level marks from the emitters' direct light alone (B = E, every
  /// emitter patch a shooter, with visibility: the lights' shadow boundaries, the blocks' contact
  /// lines), after an optional loose solve on the first mesh for the interreflection gradients;
  /// then one solve of the final mesh.
  APriori,
  /// Solve, mark from the solution, split, solve the refined scene anew, per level.
  Resolve,
};

struct RefineOptions {
  double target = 5e-3;  // per group: the discretisation estimate left unmarked, relative to its absorbed power
  int max_levels = 3;    // refinement levels (Resolve: after the first solve; 0: none)
  RefineMode mode = RefineMode::Resolve;
  double coarse_tolerance = 0;  // APriori: first a solve of the unrefined scene to this tolerance,
                                // marked like a Resolve level (0: none)
  int corner_levels = 0;        // APriori: the first this many direct levels also split every patch
                                // at a concave edge (concave_edge_patches), at most max_levels
  VariationOptions variation;
};

/// One level of refinement: what was marked and why, and the solve after it.
struct RefineLevel {
  std::size_t patches_before = 0, patches_after = 0;
  Marks marks;                  // the counts (marks.split is dropped)
  SplitStats split;
  std::uint64_t rays = 0;       // the marking's visibility rays
  double mark_s = 0, solve_s = 0;  // solve_s: the solve whose solution this level marked from
                                   // (APriori's coarse solve), or the solve after it (Resolve)
  std::int64_t shots = 0;
  bool direct = false;             // marked from the emitters' direct light alone (no solve)
};

struct AdaptiveResult {
  partition::FrozenScene scene;  // the refined scene
  solver::Solution solution;     // its solve
  std::vector<RefineLevel> levels;
  bool stopped_smooth = false;   // the last level marked nothing (every group within the target)
  Variation variation;           // on the final scene and solution (for the error estimate)
  double seconds = 0;
};

/// Per patch, 1 where it meets another input face at a concave edge: a corner of the patch lies on
/// the other face's plane (within tol::kOnPlaneRel of the diagonal, inside the face's bounding box)
/// and its centroid in front of it (the wall-floor and block-floor lines, where the kernel between
/// the two faces' neighbouring patches is singular and the constant-patch rule errs most).
[[nodiscard]] std::vector<std::uint8_t> concave_edge_patches(const partition::FrozenScene& scene);

/// The solution of the emitters alone: B = E, no irradiance (what the direct marking shoots).
[[nodiscard]] solver::Solution emitters_only(const partition::FrozenScene& scene);

/// `solve(scene, tolerance)`: the caller's solve (its options, effects and monitor); tolerance 0
/// means the caller's own, > 0 replaces it (APriori's coarse solve).
using LevelSolve = std::function<Expected<solver::Solution>(const partition::FrozenScene&, double tolerance)>;

/// Resolve: solves `scene`, then up to options.max_levels times: marks, splits, solves the refined
/// scene anew (rows and B from scratch: light already shot with the coarse patches' factors would
/// keep the coarse shadow boundaries), until nothing is marked; one solve per level.
/// APriori: the optional coarse solve and its marks, then up to max_levels direct-light markings
/// (until nothing is marked), then one solve of the final scene.
[[nodiscard]] Expected<AdaptiveResult> solve_adaptive(const meshing::InputScene& input, partition::FrozenScene scene,
                                                      const RefineOptions& options, const LevelSolve& solve);

}  // namespace cellrad::pipeline
