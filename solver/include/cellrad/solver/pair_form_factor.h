#pragma once
// Area-to-area form factors of one patch pair: the accuracy ladder on top of the analytic
// point-to-polygon kernel (form_factor.h). View-factor matrices over many pairs: view_factor_matrix.h.
//
// F_{j→i} = (1/A_j) ∫_{A_j} F_{dA(x)→i} dA(x): the integral over the receiver j of the point kernel
// towards the shooter i, clipped to each other's front half-spaces. The inner (shooter) integral
// is analytic, so the receiver quadrature integrates a bounded function even for pairs sharing an
// edge (there it has a d·log d singularity, not a 1/r² one).
//   order Q        Q = 1: the area centroid (the paper's method). Q >= 2: Q×Q tensor Gauss–
//                  Legendre on quads (bilinear map), the same on the three kites of a triangle
//                  (a fully symmetric triangle rule of 3Q² points), convex polygons as a fan of
//                  triangles.
//   tolerance EPS  global adaptive subdivision of the receiver (quads into 4 by their bilinear
//                  map, triangles into 4 by midpoints): the cell with the largest disagreement
//                  between its own rule and its four children's is split next, until the sum of
//                  disagreements is below max(EPS·|F|, abs tolerance, tol::kAreaFFAbsFloor). Refinement
//                  concentrates at a shared edge by itself, so such pairs converge.
//                  A far pair (unclipped, not touching, unshadowed, a triangle or quad receiver)
//                  first climbs the ladder: the receiver rule of order q on the whole receiver
//                  against order q + 1, from the lowest q <= Q its separation predicts is enough
//                  (tol::kAreaFFLadderMargin) up to Q; it keeps order q + 1 at the first rung
//                  where their disagreement meets the tolerance (it is the error estimate, the
//                  rule's disagreement with a less accurate one, as for a refined cell), else it
//                  is subdivided at Q as above.
//   abs tolerance  a pair also stops when its error bound is below this (F units): far pairs
//                  with small F then stop at a low order (thermal use: an absolute error per entry).
//   vis samples S  for a pair that something may occlude: S rays from each receiver point to S
//                  stratified shooter points, jittered by a hash of the two patch ids (the same
//                  for any thread count and run). The blocked rays estimate the blocked part B
//                  of the point kernel K (Monte Carlo of cos·cos/(π r²) over the blocked
//                  samples: unbiased, and exactly 0 when every ray is open); the point's
//                  unoccluded fraction is V = 1 − B/K and the pair's F is the receiver
//                  quadrature of K·V. Receiver and shooter are also refined where the kernel
//                  needs it (see tolerance above); the visibility of a shadowed pair is sampled
//                  at every final receiver point.
#include <cellrad/solver/tolerances.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/form_factor.h>

#include <cstdint>
#include <limits>
#include <vector>

namespace cellrad::solver {

class RayCaster;
class ShaftBvh;

/// Highest receiver order Q accepted (Gauss–Legendre tables are built up to this).
inline constexpr int kMaxFormFactorOrder = 16;

struct FormFactorOptions {
  int order = 1;             // Q in [1, kMaxFormFactorOrder]: receiver points per direction
  double tolerance = 0;      // EPS > 0: adaptive subdivision to this relative error; 0: fixed order
  double absolute_tolerance = 0;  // adaptive: a pair also stops when its error bound is <= this (a
                                  // form factor; 0: relative only, above tol::kAreaFFAbsFloor)
  int vis_samples = 0;       // S >= 0: rays per receiver point for pairs that may be occluded
  bool exact_shadows = false;  // view-factor matrices: occluders clipped out of the shooter at each
                               // receiver point (occluded_form_factor.h) instead of S rays
  int max_depth = tol::kAreaFFMaxDepth;                      // adaptive: subdivision levels
  long long max_evaluations = tol::kAreaFFMaxEvaluations;   // adaptive: kernel calls per pair
  double length_scale_m = 0; // plane-side decisions use tol::kPlaneSideRel × this (0: the pair's size)
};

/// How one pair was computed.
struct PairMethod {
  int order = 0;                 // receiver points per direction used (raised to √S when shadowed)
  int depth = 0;                 // deepest subdivision level reached (0: the receiver as a whole)
  std::uint64_t rays = 0;        // visibility rays cast
  std::uint64_t evaluations = 0; // point-kernel evaluations
  bool converged = true;         // adaptive: met the tolerance within the depth and evaluation caps
  bool clipped = false;          // part of one patch lay behind the other's plane and was cut off
  bool shadowed = false;         // visibility was sampled
};

struct PairFormFactor {
  double F = 0;
  /// Adaptive mode: bound on |F − F_exact| from the quadrature (sum of level disagreements), the
  /// kernel's rounding, and (shadowed pairs) twice the visibility sampling's standard error.
  /// Fixed order: NaN (not estimated).
  double error_estimate = std::numeric_limits<double>::quiet_NaN();
  PairMethod method;
};

/// A convex planar patch: corners counter-clockwise about `normal` (unit), its area and an id
/// (seeds the visibility jitter).
struct PatchRef {
  PolygonView polygon;
  Vec3 normal;
  double area = 0;
  std::uint32_t id = 0;
};

/// Visibility for one pair: a ray caster over the scene and the offset (m) that lifts ray ends
/// off both patches. No caster: the pair is unoccluded.
struct PairVisibility {
  const RayCaster* rays = nullptr;
  double ray_offset_m = 0;
  /// Exact shadows (when set, instead of rays): the scene the patch ids index and a shaft BVH over
  /// it; the receiver's and shooter's PatchRef::id must be their patch indices.
  const partition::FrozenScene* scene = nullptr;
  const ShaftBvh* shadows = nullptr;
};

/// F_{receiver→shooter}. Thread-safe.
[[nodiscard]] PairFormFactor area_form_factor(const PatchRef& receiver, const PatchRef& shooter,
                                              const FormFactorOptions& options, const PairVisibility& vis = {});

/// The receiver rule of order Q on a convex polygon: points and weights (m², summing to its area).
struct QuadratureRule {
  std::vector<Vec3> points;
  std::vector<double> weights;
};
[[nodiscard]] QuadratureRule receiver_rule(const PolygonView& polygon, int order);

/// The kernel the quadrature evaluates: point_to_polygon for a point whose tangent plane the
/// polygon does not cross, through the CPU path chosen at start-up (cpu_path.h; bit-identical
/// results on every path: no FMA contraction, same operation order). Exposed for tests and benches.
[[nodiscard]] double point_to_polygon_unclipped(const Vec3& p, const Vec3& n, const PolygonView& polygon);

}  // namespace cellrad::solver
