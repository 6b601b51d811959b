#pragma once
// The solver's tolerances (facing, rays, the point kernel, adaptive form factors, closure),
// each with its unit and its reason (shared ones: core/tolerances.h).
#include <cstddef>

namespace cellrad::tol {

/// A point closer than this fraction of diag to a patch's plane counts as lying in it when the
/// solver decides whether two patches face each other. Unit: 1 (relative to diag, m).
/// Reason: coplanar patches (e.g. neighbours on one wall) have centroids at ±1e-16·diag from each
/// other's planes after rounding; they must not interact. 1e-10·diag is 10⁶ times that noise and
/// far below any real gap.
inline constexpr double kPlaneSideRel = 1e-10;

/// Ray endpoints are pushed off their patches along the patch normal by this fraction of diag.
/// Unit: 1 (relative to diag, m). Reason: Embree stores geometry in float (relative precision
/// 6e-8 of the coordinate magnitude, and coordinates are recentred so |p| <= diag/2); a grazing
/// ray whose origin rounds below its own plane would otherwise re-hit a coplanar neighbour.
/// 1e-5·diag is ~300 float ulps of the largest coordinate. Occluders thinner than this are missed.
inline constexpr double kRayOffsetRel = 1e-5;

/// A pair's ray offset is at most this fraction of the pair's separation (the smaller of the two
/// centroids' heights over each other's planes), so facing patches closer than 2·kRayOffsetRel·diag
/// are not pushed past each other. Unit: 1 (relative to the separation, m). Reason: a quarter
/// keeps both offset ends strictly between the two planes with the middle half of the gap free.
inline constexpr double kRayOffsetGapFraction = 0.25;

/// Pairs whose shrunk offset falls below this fraction of diag are closer than Embree's float
/// geometry resolves (relative precision 6e-8 of coordinates up to diag/2, so ~3e-8·diag): their
/// ray answers are not trusted and `solve` warns, pointing to --shadows exact (no rays). Unit: 1
/// (relative to diag, m). Reason: 1e-7·diag is ~3 float ulps of the largest coordinate.
inline constexpr double kRayResolutionRel = 1e-7;

/// The point-to-polygon kernel drops an edge's term when |R_k × R_{k+1}| is below this fraction
/// of |R_k|·|R_{k+1}|. Unit: 1 (sine of the angle the edge subtends). Reason: the point is then
/// on the edge's line, the term's direction is undefined and its weight γ_k·sin → 0, so dropping
/// it changes F by at most ~1e-15 and avoids 0/0.
inline constexpr double kEdgeSineMin = 1e-15;

/// Adaptive area-to-area form factors (`--ff-tol EPS`) stop when the estimated error of a pair is
/// below max(EPS·|F|, this). Unit: 1 (a form factor). Reason: a relative tolerance alone would
/// chase pairs with F ~ 1e-13 (far, grazing) forever; 1e-14 is ~50 ulps of the largest possible F
/// (1) and ~100× the rounding noise of one kernel evaluation, so it never stops a pair that
/// matters and every pair can reach it.
inline constexpr double kAreaFFAbsFloor = 1e-14;

/// Deepest receiver subdivision of the adaptive form factor. Unit: levels (each halves a cell's
/// width). Reason: level 30 cells are 1e-9 of the receiver's size (area 1e-18 of it), ~1e7 ulps of
/// a recentred coordinate: still well resolved in double. The deepest refinement is at the ends
/// of a shared edge, where a cell's whole area counts as error until it is below the tolerance:
/// EPS = 1e-10 needs level ~18-26 there, so the cap is reached only by pathological pairs.
inline constexpr int kAreaFFMaxDepth = 30;

/// Kernel evaluations one pair may spend in adaptive mode before it stops and reports
/// `converged = false` with its current error estimate. Unit: evaluations. Reason: a pair whose
/// receiver and shooter nearly touch over a whole area (parallel faces 1e-6 apart) has a boundary
/// layer as thin as the gap; resolving it to 1e-10 would take ~1e8 evaluations. 2^22 (~40 ms)
/// bounds one pair's cost while shared-edge pairs reach 1e-10 in 1e5-1e6 (order 2-4).
inline constexpr long long kAreaFFMaxEvaluations = 1LL << 22;

/// Exact shadows, adaptive: a penumbra pair's receiver is cut at the planes of its visibility
/// events (pair_form_factor.cpp, split_pieces) into at most this many convex pieces; the events
/// past the cap are not split (their leaves keep the level disagreement, not a bound). Unit:
/// pieces. Reason: a performance limit (each piece costs at least one root cell's 5 Q² occluded
/// evaluations): the plates stay far below it; on a room with two boxes (12 occluder faces) a
/// few pairs reach it.
inline constexpr int kShadowMaxPieces = 64;

/// Adaptive form factors trust a receiver cell's disagreement between two levels as its error
/// only if every shooter edge that is not in the receiver's plane is at least this many cell
/// radii from the cell's centre; closer cells also count their whole area as possible error
/// (the kernel lies in [0, 1]). Unit: 1 (distance / cell radius). Reason: the point kernel varies
/// on the scale of the distance to the nearest such edge (a thin layer along the rim of two
/// faces 1e-6 apart); a Gauss rule on a cell 3 radii away sees it as smooth, one on a cell that
/// reaches the edge can agree with its children while both miss the layer.
inline constexpr double kAreaFFAdmissibleRadii = 3.0;

/// The adaptive form factor's ladder (far pairs): the first receiver order q it tries is the
/// lowest with (r/d)^(2q) <= this × max(EPS, A_abs / F_max), r the receiver's radius, d a lower
/// bound of the pair's distance (corner means' distance minus both radii), F_max = A_S/(π d²) >=
/// the point kernel. Unit: 1 (a multiple of the requested relative error). Reason: (r/d)^(2q) is
/// the worst case of a q-point Gauss rule on a kernel varying on the scale d; real pairs do
/// better (the corner-mean distance is a lower bound, the cosines are below 1), and a start too
/// low costs only that rung. On the 30 × 30 cube (5400 faces, --ff-abs-tol 1e-7, one run each)
/// 0.5, 2 and 8 took 178, 138 and 106 M kernel evaluations; the default --ff-tol 1e-6 203 M at 2
/// and 189 M at 8. Only a predictor: an order is kept only when its disagreement with the next
/// order meets the tolerance.
inline constexpr double kAreaFFLadderMargin = 8.0;

/// A receiver quad takes the a-priori bounded rule (cubature_bound.h) when it is a parallelogram
/// up to |c0 + c2 − c1 − c3| <= this × (|e1| + |e2|) (half-sides e1, e2); the rest enters the
/// bound as a band along the boundary. Unit: 1 (relative to the half-sides). Reason: quads split
/// from a rectangle in double are parallelograms to ~1e-16; 1e-9 admits them with a band term
/// ~1e-9 of F, far below any tolerance asked, and sends real trapezoids to the adaptive path.
inline constexpr double kAffineSkewRel = 1e-9;

/// Relative round-up of the bounded rule's and the ladder's geometric bounds (a radius from
/// sqrt of a sum of squares, a table value from pow and divisions): each is multiplied by
/// 1 + this so that it stays an upper bound after rounding. Unit: 1 (relative). Reason: the few
/// operations behind each are within ~10 ulps (~2e-15) of exact; 1e-12 covers that by ~500×
/// and moves no bound by a visible amount.
inline constexpr double kBoundRoundUpRel = 1e-12;

/// Highest Gauss–Legendre order per direction the bounded rule may take before a pair goes to
/// the ladder and the adaptive subdivision. Unit: points per direction. Reason: the rule table's
/// maximum (kMaxFormFactorOrder); a pair needing more is so close (δ = D/h ≲ 2) that the
/// subdivision, which refines only towards the near edge, is cheaper than 16² points.
inline constexpr int kAreaFFBoundMaxOrder = 16;

/// `--enforce-closure` rescales the symmetrised exchange matrix until every row sum is within
/// this of 1 (or within γ(rows), the rounding bound of a row's sum, if that is larger; it also
/// stops when an iteration no longer halves the worst row). Unit: 1 (row sum of view factors).
/// Reason: 4e-15 is ~20 ulps of 1, the rounding floor of summing a few dozen factors.
inline constexpr double kClosureRowSumTol = 4e-15;

/// The blocked solver's cell shoots its best patch only when that patch's unshot power is at least
/// this fraction of the largest any cell had at its last visit. Unit: 1 (power ratio). Reason:
/// Figure 3 shoots every cell's local maximum, however small; with many cells most of those shots
/// carry almost nothing and each still sends copies everywhere its light may go (Cornell box at
/// 0.1 m, 64 cells: 4022 shots for 483 patches, 192 k copies; the standard solver: 1165 shots).
/// 1/2 keeps each sweep's shots within a factor 2 of the global maximum, the standard solver's
/// choice, while a sweep still shoots in every cell whose light matters.
inline constexpr double kBlockedShootFraction = 0.5;

/// Effect analysis (unreachable light): an input face's patches count as one plane when their
/// normals differ from the first's by at most this. Unit: 1 (length of a difference of unit
/// normals). Reason: the face-level test must imply the patch-level facing test's answer, which
/// has the band kPlaneSideRel·diag; a normal error δ moves a plane distance by ≤ δ·diag, so
/// 1e-12 (100× the rounding of one face's normals, ~1e-16 to 1e-14) keeps that error under 1 %
/// of the band. A face whose patches differ by more (a triangulated non-planar face) is treated
/// as facing everything: never left out.
inline constexpr double kEffectsCoplanarNormal = 1e-12;

/// Effect analysis (unreachable light): the most (reached face, other face) tests the search for
/// unreachable faces may make before it gives up and keeps every patch. Unit: face pairs.
/// Reason: the search is O(F²) in the worst case; 5·10⁷ tests take ~0.2 s on one core, below a
/// coarse solve of a scene with that many faces, while every data scene (at most ~10⁴ faces)
/// finishes well inside it.
inline constexpr long long kEffectsMaxFacePairs = 50'000'000;

/// Effect analysis (occlusion): the most point-against-plane tests the search for a possible
/// occluder may make before it gives up and keeps occlusion on. Unit: tests. Reason: in a convex
/// scene every patch scans every shared point (N·P); 10⁸ tests take ~0.1 s on one core, while a
/// room decides at its first furniture patch (its walls by the bounding box alone, one test each).
inline constexpr long long kEffectsMaxPointTests = 100'000'000;

/// Polygon masks: a region's piece smaller than this fraction of its cell face's area is dropped.
/// Unit: 1 (relative to the face's area, m²). Reason: where two occluders' shadows meet (a wall
/// and the floor at their common edge), their projected edges agree only to rounding (~1e-16
/// relative), leaving slivers ~1e-15·face of "open" area that would keep every copy alive; an
/// opening of 1e-9 of a 4 × 3 m face is 0.1 mm square, far below any patch.
inline constexpr double kPolygonMaskSliverRel = 1e-9;

/// Polygon masks: a ray crossing its entry face this close (× diag) to the open region counts as
/// inside it. Unit: 1 (relative to diag, m). Reason: on a grid, a receiver mirrored about a cell
/// plane sends its ray exactly through a door jamb's edge; the region's edge is a projected
/// coordinate (a few roundings, ~1e-15·diag off) and the crossing point another, so the tie must
/// be decided with a margin; the standard solver's ray passes there (the reveal halves of the two
/// cells meet on that edge). 1e-9·diag is 10⁶ times the rounding, 1e-4 of the ray offset.
inline constexpr double kPolygonMaskEdgeRel = 1e-9;

/// Polygon masks: a shadow's or a region piece's vertex closer than this (× diag) to its
/// predecessor is dropped (detail::drop_short_edges), and a piece left with fewer than 3 vertices,
/// narrower than this across, is empty: a shadow that thin is not subtracted (more open, by at
/// most this times its length), a region piece that thin is not kept (more closed, likewise).
/// Unit: 1 (relative to diag, m). Reason: clipping leaves near-duplicate vertices; the line
/// through two points 1e-15·diag apart has a random direction and would cut through the piece
/// (passing over such edges instead left a sliver's two long lines, which cut a whole strip). At 1e-6·diag a rounding of 1e-15·diag turns the line by 1e-9 rad, which
/// moves it at most 1e-9·diag (kPolygonMaskEdgeRel) across a piece of size diag.
inline constexpr double kPolygonMaskShortEdgeRel = 1e-6;

/// Polygon masks: an occluder's part is projected only where its depth w (the fraction of the way
/// from the shooter point to the face's plane) is at least this. Unit: 1. Reason: w = 0 is the
/// shooter's own plane parallel to the face, where the central projection is undefined; the
/// pyramid's side planes already confine the projected part to the face, so the bound only has
/// to keep the division finite.
inline constexpr double kPolygonMaskMinDepth = 1e-12;

/// Polygon masks: the most vertices a face region may have before its cell stops subtracting its
/// own occluders from it (the region then stays larger than exact: light may pass that the
/// standard solver would block; counted in SolveStats::mask_regions_capped). Unit: vertices.
/// Reason: each occluder is cut against every piece it overlaps, so a region's cost grows with its
/// size; 2^14 vertices is far above the largest region measured on the data scenes (see
/// docs/paper-reproduction.md).
inline constexpr std::size_t kPolygonMaskMaxVertices = 16384;

}  // namespace cellrad::tol
