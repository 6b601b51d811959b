#pragma once
// The pipeline's own tolerances: each named with its unit and the reason for its value.

namespace cellrad::pipeline::tol {

/// Children of a split patch: their stored areas sum to the parent's within this fraction of it.
/// Unit: 1 (relative to the parent's area, m²). Reason: each child's area is its Newell area in
/// doubles, rescaled so the children sum to the parent's stored area, the last child taking the
/// remainder; what is left is the rounding of one subtraction per child (a few ulp), 1e-14 leaves
/// room for ten children.
inline constexpr double kSplitAreaRel = 1e-14;

/// A child's stored area stays within this fraction of its own Newell area (the rescale above).
/// Unit: 1. Reason: the split is in doubles from the frozen (already rounded) corners, so the
/// children's Newell areas sum to the parent's to ~1e-15 relative; 1e-12 flags a wrong split (a
/// child inside out, a lost corner), not rounding.
inline constexpr double kSplitChildAreaRel = 1e-12;

/// Where the refinement samples a patch's corners: this fraction of the way from each corner
/// to the centroid. Unit: 1. Reason: a corner of a patch at a room's corner lies in the
/// neighbouring wall's plane, where a ray from it grazes that wall; 1 % inside keeps every
/// sample strictly inside the patch and still reports the variation across it.
inline constexpr double kCornerInset = 1e-2;

/// The refinement never splits a patch whose area is below (diagonal / kMinDivision)². Unit: 1.
/// Reason: diag/640 is 16x finer than the default diag/40 mesh; a shadow boundary is resolved to
/// a few mm in a 5 m room, and the level bound alone would let a bad marking multiply patches 4^L.
inline constexpr double kMinDivision = 640;

/// The share of |mean of a patch's corner irradiances − its own| (corners averaged over the
/// patches of the same face that share them) taken as the centroid rule's error. Unit: 1.
/// Reason: for H = x² on unit cells the centroid errs by 1/12 and the corner mean of the cell
/// averages exceeds the cell's own by 1/2: a sixth.
inline constexpr double kNeighbourCurvatureShare = 1.0 / 6.0;

/// A corner lies on another input face's plane (concave_edge_patches) within this fraction of the
/// scene's diagonal. Unit: 1. Reason: faces that meet share their edge's coordinates to the
/// input's precision (~1e-9 m in a metre-sized scene after recentring); 1e-7 of the diagonal (0.1 µm
/// in a 1 m box) is far below any patch and far above that rounding.
inline constexpr double kOnPlaneRel = 1e-7;

/// Two faces whose normals' cosine exceeds 1 − kCoplanarCos are parallel: no concave edge between
/// them. Unit: 1 (cosine). Reason: a face's patches share its normal to rounding; 1e-6 (0.08°)
/// skips parallel faces and keeps every real fold (the Cornell box's blocks are tilted by 16°).
inline constexpr double kCoplanarCos = 1e-6;

/// The error estimate's convergence bound takes a face's factor from a point farther than this many
/// of the face's radii (about its vertex centre, d) as A / (π (d − R)²) rather than evaluating it.
/// Unit: 1. Reason: that bound is never below the exact factor (every point of the face lies at
/// least d − R away and both cosines are at most 1), at 4 radii it exceeds the factor of a face
/// seen head-on by at most (4/3)² = 1.8x, and it skips the polygon factor for the many small
/// distant faces (the largeroom's 2947 faces against each of 7100 patches).
inline constexpr double kFarFaceRadii = 4;

}  // namespace cellrad::pipeline::tol
