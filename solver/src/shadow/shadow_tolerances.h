#pragma once
// Every tolerance of the exact-shadow code (occluded_form_factor.h, shaft.h), each with its unit
// and its reason.
//
// Why doubles suffice here (the solver has no CGAL by design). Every combinatorial decision of
// the occluded point factor is one sign: on which side of a plane through the point x lies a
// vertex (x's tangent plane, the plane through x and an edge of the shooter or of an occluder),
// or on which side of the shooter's plane. Each is evaluated on coordinates taken relative to x,
// so translation does not enter, and compared with a band that is a fixed *angle* (a fraction of
// the vertex's distance from x), so scaling does not enter either: the whole problem is
// projective from x and the form factor depends only on directions. Each decision is made once
// per vertex and reused by both edges that meet there (Sutherland–Hodgman), so the output is
// always a consistent set of polygons whatever a near-degenerate sign comes out as. A wrong sign
// can only occur for a vertex within the band (or within rounding, ~10 ε / sin of the edge's
// angle with the ray, of the plane); it moves a piece boundary by at most that angle, i.e. adds
// or removes a sliver of angular width w along a boundary of angular length <= 2π, whose
// cosine-weighted solid angle / π is <= 2w. So F changes continuously, by O(band) = O(1e-12),
// never by a jump: the clipping needs no exact arithmetic. What exactness would buy is only
// bit-stable topology of slivers, which no consumer of F can observe.
//
// Constructions keep the same scale: every polygon edge carries the plane through x it lies on
// (a shooter pyramid side, a shadow cone side, x's tangent plane), a new corner is the
// intersection of two such planes (a cross product, accurate to ~ε / sin of their angle), and a
// shadow cone's sides are those labels, never planes refitted through rounded corners. So a
// corner 1e-9 from x is as accurate, relative to its distance, as one 1 away; interpolating along
// a long edge instead (absolute error ε·length) cost 7.6e-10 in F at a gap of 1e-9 (tested).
//
// Limits admitted: an occluder whose plane passes within kOnPlaneSine of x (relative to its
// distance) is treated as seen edge-on (it blocks nothing): a point lying on an occluder's
// surface is not shadowed by it. Occluder parts within kTangentSine of grazing from x's tangent
// plane are dropped (their shadow falls where the cosine weight is below 1e-10). Gaps between x
// and P below ~kGrazingSine of P's size fall back to interpolated corners (error ~ε·size/gap).

namespace cellrad::solver::shadow_tol {

/// A vertex whose elevation seen from x above x's tangent plane is below this is taken to lie
/// in that plane. Unit: 1 (sine of the elevation angle, |n·(v−x)| / |v−x|). Reason: an occluder
/// coplanar with x's patch (a neighbour on the same wall) has vertices at ±ε·diag from the
/// plane after freezing; with patches larger than 1e-6·diag that is below 1e-10 of their distance
/// from x, so they clip away completely and do not block. A real occluder rising by less than
/// this angle shadows only directions with cosine weight < 1e-10 (cosine-weighted measure
/// < 1e-20).
inline constexpr double kTangentSine = 1e-10;

/// x is taken to lie in an occluder's plane (the occluder is seen edge-on and blocks nothing)
/// when its distance to that plane is below this fraction of the occluder's largest vertex
/// distance from x. Unit: 1 (relative to |v−x|, m/m). Reason: as kTangentSine — the frozen
/// coplanarity noise ~ε·diag — and it decides the orientation sign of the occluder's shadow cone,
/// which must not be taken from rounding noise.
inline constexpr double kOnPlaneSine = 1e-10;

/// A vertex closer to the shooter's plane than this fraction of x's distance D to that plane
/// (plus kDotRoundingRel of its distance from x) lies in it. Unit: 1 (m/m). Reason: what a height
/// δ above P changes is the shadow's scale about the foot of x, D / (D − δ), so the band is
/// relative to D: snapping moves a shadow by <= 1e-10 of its size. Occluders lying against the
/// shooter (sharing its edge, standing on it) have corners in its plane up to rounding; they are
/// kept (closed half-space), while an occluder with every corner in the plane (a coplanar
/// neighbour, a coincident back face: δ ~ ε·diag after freezing, inside the band whenever
/// D >= 2e-6·diag) is dropped: it cannot stand between x and the shooter.
inline constexpr double kShooterPlaneRel = 1e-10;

/// The rounding of a plane test dot(m, v) + c on coordinates relative to x, as a fraction of
/// |m||v|. Unit: 1. Reason: 16 ε — a dot product of 3 terms and a sum carry <= 4 ε|m||v|; the rest
/// is margin, so that no band is below the noise of the value it classifies.
/// Also the convex blockers' side decisions (convex_blockers.cpp, side_tau: a point in front of,
/// behind, or on a facet's plane, and the convexity and planarity checks), except on planes of
/// one constant coordinate, where the sign of ±y_a − d is exact and the bound is 0.
inline constexpr double kDotRoundingRel = 16 * 2.220446049250313e-16;

/// Convex blockers (convex_blockers.cpp, find_blockers): a corner of a face polygon closer than
/// this fraction of the polygon's largest coordinate to the segment between its neighbours (and
/// strictly between them) is a T-junction, not a corner of the solid. Unit: 1 (m per m of
/// coordinate size). Reason: the partition writes a patch corner lying on a face's edge into the
/// face's outline rounded to doubles, ~0.1 ε of the size off the edge (the shipped Cornell box's
/// blocks: 1.5-1.9e-17 m at coordinates up to 0.27 m); the face across that edge has other such
/// points or none, so its edges match only without them. The same bound as the blockers' side
/// decisions (kDotRoundingRel): a bend below it is rounding, resolved as the facets' planes are.
inline constexpr double kBlockerJunctionRel = kDotRoundingRel;

/// A vertex within this angle of a plane through x and an edge (of the shooter's pyramid or of a
/// shadow cone) lies on that plane. Unit: 1 (sine of the angle, |m·v| / (|m||v|)). Reason: an
/// occluder edge that coincides with a shooter edge (occluder touching P) or with another
/// occluder's edge gives planes equal up to ~100 ε; snapping keeps such shadows from cutting
/// slivers of width 1e-16, and a wrong side within the band changes F by <= 2e-12 (header note).
inline constexpr double kConeSideSine = 1e-12;

/// An edge whose two ends are seen from x within this angle of each other (the edge points at
/// x, or is a near-duplicate vertex pair) defines no plane and is skipped. Unit: 1 (sine of the
/// angle the edge subtends at x, |a×b| / (|a||b|)). Reason: the plane through x and such an edge
/// is determined to ~ε / 1e-9 = 2e-7 rad only; the cone side it would bound has angular length
/// < 1e-9, and the other sides of the convex cone bound it to within that length.
inline constexpr double kEdgeSine = 1e-9;

/// F is taken as F_un − (the kernel summed over the shadowed pieces) when there are fewer
/// shadowed than visible pieces, unless that difference is below this fraction of F_un; then the
/// visible pieces are summed instead. Unit: 1 (F / F_un). Reason: the difference carries an
/// absolute rounding error of ~10 ε·F_un, so it keeps a relative error <= 1e-12 only while
/// F >= 1e-3·F_un; below that the direct sum (relative error ~10 ε) is needed.
inline constexpr double kComplementMinFraction = 1e-3;

/// A new corner is computed from its two planes through x (direction d = m_edge × m_cut, then
/// scaled onto the polygon's plane by D / (n·d)) unless the direction grazes that plane: |n·d|
/// below this fraction of |d|. Unit: 1 (sine of the elevation of d above the plane). Reason: the
/// form factor depends only on the corner's direction, which the cross product gives to ~ε / sin
/// of the planes' angle; the scale D / (n·d) only needs the right sign, which needs |n·d| ≫ ε|d|.
/// 1e-13 (~500 ε) leaves plane-based corners for every gap down to ~1e-12 of the polygon's size
/// (corners of a polygon at gap D and size L have elevation >= D / L); below it, interpolation
/// (absolute error ε·edge length).
inline constexpr double kGrazingSine = 1e-13;

/// Shaft culling keeps a box unless it lies outside one of the shaft's planes by more than this
/// fraction of the scale (shaft box diagonal + largest coordinate magnitude). Unit: 1 (m/m).
/// Reason: culling must be conservative — a rejected box can never be reconsidered, an extra
/// candidate only costs one clip. 1e-9 is far above the rounding of a plane evaluation (~1e-15)
/// and far below any gap between patches the frozen scene keeps.
inline constexpr double kShaftSlackRel = 1e-9;

/// occluder_hides_pair / _point: every segment from a receiver corner to a shooter corner must
/// meet the occluder's plane at least this fraction of the scale (the polygons' box diagonal plus
/// its largest coordinate, the scale of the shaft slacks: 10x kShaftSlackRel) away from both ends,
/// inside the occluder at least that far from each of its edges, and that far in front of the
/// receiver's and the shooter's planes (so the patches there pass the shafts' strict planes).
/// Unit: 1 (m/m).
/// Reason: then every segment between the two polygons passes that far inside (convexity), so
/// seen from any receiver point the shooter lies inside the occluder's shadow cone by an angle of
/// at least 1e-8 — 10⁴ times the cone-side snapping band (kConeSideSine) — and the exact point
/// factor is certainly 0 (Covered) there: the pair-level answer is the per-point one.
inline constexpr double kHideMarginRel = 1e-8;

/// ShaftBvh::face_polygon: a face's patches tile the hull of their corners when their areas add up
/// to its area within this fraction. Unit: 1 (m²/m²). Reason: the partition cuts a face into
/// patches exactly and rounds each corner once, so a tiling sums to the hull's area within ~1e-14;
/// a dropped degenerate patch or a non-convex face leaves a deficit far above 1e-12 only if it
/// is a real hole, and then the hull is not used (the patches are clipped one by one as before).
inline constexpr double kFaceTileRel = 1e-12;

/// Penumbra bounds (penumbra_planes): an occluder is irrelevant for a point x lying more than
/// this fraction of the scene diagonal on the shooter's side of one of its separating planes.
/// Unit: 1 (m / m of the diagonal). Reason: the planes are checked on every corner of both
/// polygons to within their rounding (kDotRoundingRel of the coordinates' size, ~4e-15 of the
/// diagonal in the recentred frame), and x's own evaluation carries the same; 1e-8 is 10^6 times
/// that, so the only places a segment from such an x to the shooter can come within rounding
/// of the occluder are within ~1e-6 of the segment's length from the shooter, in the shooter's
/// part within rounding of the plane (a contact line, of zero area: the clip's bands give it
/// nothing; or, if the shooter lies in the plane, an occluder within 2× rounding of the shooter,
/// ignored: see penumbra.cpp). A larger slack only sends more points to the clip, which then
/// finds no shadow. The same slack serves the blockers' planes (blocker_penumbra_planes, the node
/// test above a convex blocker's polygons): each is checked on S's corners and on all of the
/// blocker's corners to within that evaluation's rounding bound (over K's and S's coordinates,
/// as small as a member's), and the argument needs only that bound far below the slack
/// (penumbra.cpp).
inline constexpr double kPenumbraSlackRel = 1e-8;

/// Gauss–Legendre node computation (Newton on P_n) stops when a step is below this. Unit: 1
/// (a node on [-1, 1]). Reason: 4 ulps of 1; Newton converges quadratically, so the step after
/// that is at rounding level.
inline constexpr double kGaussNodeStep = 1e-15;

}  // namespace cellrad::solver::shadow_tol
