#pragma once
// The exact occluded point-to-polygon form factor (issue 12): occluders between a point and a
// convex polygon are removed as polygons, not sampled. What stays visible goes through the
// analytic kernel (form_factor.h) as convex pieces. Doubles only; why that suffices is in
// solver/src/shadow/shadow_tolerances.h.
#include <cellrad/core/expected.h>
#include <cellrad/core/vec3.h>
#include <cellrad/solver/form_factor.h>

#include <cstdint>
#include <span>
#include <vector>

namespace cellrad::solver {

/// What one occluded point factor found.
enum class ShadowOutcome : std::uint8_t {
  Unoccluded,  // no occluder reaches the shaft (or the polygon is not seen at all): F is
               // point_to_polygon's value, bit for bit, and no clipping was done
  Covered,     // the shadows cover the visible polygon: F = 0 exactly, nothing was summed
  Partial,     // some pieces stay visible: F is the sum of their analytic factors
};

/// Counters over many calls (one per thread; add them up). `last` is the latest call's outcome.
struct ShadowStats {
  std::uint64_t unoccluded = 0, covered = 0, partial = 0;
  std::uint64_t occluders_tested = 0;   // occluders handed in
  std::uint64_t occluders_in_shaft = 0; // of those, the ones left after clipping to the shaft
  std::uint64_t pieces_summed = 0;      // convex pieces evaluated by the kernel (visible ones, or
                                        // the shadowed ones when fewer: F = F_un − their sum)
  ShadowOutcome last = ShadowOutcome::Unoccluded;
  ShadowStats& operator+=(const ShadowStats& o);
};

/// Working memory of occluded_point_to_polygon, reused across calls so the hot path does not
/// allocate once the buffers have grown to the largest case seen (one per thread).
struct ShadowScratch {
  /// A convex polygon relative to x: corners, the plane through x carrying each edge (edge k runs
  /// from corner k to k + 1; new corners are computed from two such planes, not by interpolating
  /// along an edge, so they keep their precision relative to their distance from x), and each
  /// corner's distance from x.
  struct Ring {
    std::vector<Vec3> v, m;
    std::vector<double> r;
    void clear() { v.clear(); m.clear(); r.clear(); }
    [[nodiscard]] std::size_t size() const { return v.size(); }
  };
  Ring clip_a, clip_b;                             // the occluder being clipped
  Ring work_in, work_out, work_rest;               // one piece while it is split
  Ring pieces, pieces_next;                        // visible convex pieces, concatenated
  std::vector<std::uint32_t> offs, offs_next;      // piece k is [offs[k], offs[k+1])
  Ring shadowed;                                   // the pieces found in shadow, concatenated
  std::vector<std::uint32_t> offs_shadowed;
  std::vector<Vec3> planes;                        // pyramid sides, then one shadow cone's sides
  std::vector<double> plane_len;                   // their lengths
  std::vector<double> side;                        // snapped plane values of a polygon's corners
  std::vector<double> sx, sy, sz;                  // one visible piece as the kernel reads it
  ShadowScratch();
};

/// F from the differential area at `x` (unit normal `n`) to the convex polygon `P` (corners
/// counter-clockwise about its front normal), with the parts of P hidden by `occluders` removed
/// exactly. Each occluder is a convex planar polygon of any orientation (both sides block); only
/// its part strictly in front of x's tangent plane and between x and P's plane, inside the shaft
/// (the pyramid from x over P), casts a shadow. The shadows — convex cones from x — are
/// subtracted one after the other from the current set of convex visible pieces by splitting
/// along their side planes, so overlapping shadows count once. F is the kernel summed over the
/// visible pieces, or F_un minus its sum over the shadowed pieces when those are fewer and the
/// difference keeps >= 1e-3 of F_un (kComplementMinFraction: relative error <= 1e-12). The part of P behind x's tangent
/// plane is clipped by the kernel as point_to_polygon does. Result in [0, point_to_polygon(x, n,
/// P)]. Occluders with fewer than 3 corners, and an x that lies in an occluder's plane (edge-on:
/// a neighbour on x's own wall), block nothing. Thread-safe with one scratch per thread.
[[nodiscard]] double occluded_point_to_polygon(const Vec3& x, const Vec3& n, const PolygonView& P,
                                               std::span<const PolygonView> occluders,
                                               ShadowScratch& scratch, ShadowStats* stats = nullptr);

/// Whether the convex occluder Q alone hides all of the convex shooter P from every point of the
/// convex receiver R, with a margin (kHideMarginRel in solver/src/shadow/shadow_tolerances.h): P
/// strictly in front of R's plane and R of P's (normals from the corner order), and each segment
/// from a corner of R to a corner of P crossing Q well inside (and well in front of both planes).
/// Conservative: false whenever in
/// doubt. When true, occluded_point_to_polygon(x, n_R, P, occluders ∋ Q) is exactly 0 for every x
/// in R (Covered), so a caller may take the pair's shadowed integral as 0 without evaluating it.
[[nodiscard]] bool occluder_hides_pair(const PolygonView& R, const PolygonView& P, const PolygonView& Q);

/// The same for the one receiver point x (unit normal n), with a margin of at least
/// `min_margin_m` (m; the caller's own band, e.g. its candidate filter's): true means
/// occluded_point_to_polygon(x, n, P, occluders) is exactly 0 (Covered) whenever the occluders
/// include Q, or the patches that tile Q within the shaft (every segment from x to P meets Q more
/// than the margin inside Q and inside both x's tangent plane and P's plane).
[[nodiscard]] bool occluder_hides_point(const Vec3& x, const Vec3& n, const PolygonView& P, const PolygonView& Q,
                                        double min_margin_m = 0);

/// occluder_hides_point for every point of the convex hull of the points `x` (all with the
/// unit normal n, e.g. a box's corners around receivers of one plane orientation): the segments
/// from the corners are tested, and for any point of the hull the crossing with Q's plane of its
/// segment to a corner p of P lies in the convex hull of the corners' crossings (central
/// projection from p onto Q's plane keeps convex combinations on one side of it), so inside Q.
[[nodiscard]] bool occluder_hides_points(std::span<const Vec3> x, const Vec3& n, const PolygonView& P,
                                         const PolygonView& Q, double min_margin_m = 0);

/// A necessary condition of occluder_hides_point(x, n, P, Q, ·), with what depends on Q alone
/// computed once: the segment from x to one corner p of P crosses Q's plane strictly inside Q
/// (the same arithmetic as occluder_hides_point's test of that segment, without its margin, so
/// every (x, P) it rejects occluder_hides_point rejects too). A few dot products: the pre-test
/// of a receiver against each input face of its group's candidates.
class HidePretest {
 public:
  explicit HidePretest(const PolygonView& Q);
  [[nodiscard]] bool may_hide(const Vec3& x, const Vec3& p) const;
  /// Whether every corner of P lies strictly on one side of Q's plane (the same arithmetic):
  /// if not, occluder_hides_point(·, ·, P, Q, ·) is false for every point.
  [[nodiscard]] bool may_hide_from(const PolygonView& P) const;

 private:
  bool ok_ = false;
  Vec3 nQ_, q0_;
  std::vector<Vec3> e0_, inward_;  // per edge: its start and unit inward normal in Q's plane
};

/// occluder_hides_point(x, n, P, Q, min_margin_m) for many points x with P and Q fixed (one
/// shooter and one occluder: the solver's umbra test), with what depends on P and Q alone — their
/// unit normals, Q's inward edge normals, each corner of P's height over Q's plane, the box of
/// P ∪ Q — computed once: the same tests in the same arithmetic. Polygons with more corners than
/// its inline storage fall back to occluder_hides_point itself.
class HideTest {
 public:
  HideTest() = default;
  HideTest(const PolygonView& P, const PolygonView& Q);
  [[nodiscard]] bool hides(const Vec3& x, const Vec3& n, double min_margin_m) const;

 private:
  static constexpr std::size_t kMaxP = 8, kMaxQ = 8;
  PolygonView P_{}, Q_{};
  bool ok_ = false, fallback_ = false;
  std::uint8_t np_ = 0, nq_ = 0;
  Vec3 lo_, hi_, nP_, nQ_, p0_, q0_;
  Vec3 p_[kMaxP];
  double hp_[kMaxP] = {};
  Vec3 e0_[kMaxQ], inward_[kMaxQ];
};

/// Gauss–Legendre rule on [-1, 1] with `order` points (1..64), nodes ascending.
struct GaussRule {
  std::vector<double> node, weight;
};
[[nodiscard]] Expected<GaussRule> gauss_legendre(int order);

struct OccludedAreaOptions {
  int order = 8;  // Gauss points per direction of the tensor rule (1..64)
};

struct OccludedAreaResult {
  double F = 0;                    // receiver-averaged occluded form factor (1/A_r) ∫ F(x) dA
  double receiver_area_m2 = 0;
  std::uint64_t evaluations = 0;   // point factors evaluated
  ShadowStats stats;               // outcomes of those evaluations
};

/// The area-to-polygon factor of a convex receiver polygon (its front normal from its corner
/// order) to `shooter`, integrating occluded_point_to_polygon with a tensor Gauss rule of
/// `options.order` points per direction: over the bilinear map of a quadrilateral, or over the
/// collapsed-square (Duffy) map of each fan triangle otherwise. A fixed rule: the integrand has
/// kinks where a shadow edge crosses a shooter edge, so it converges only algebraically unless
/// the receiver is split along those kink lines by the caller (adaptive splitting comes later).
/// Errors: fewer than 3 receiver corners, zero receiver area, order outside 1..64.
[[nodiscard]] Expected<OccludedAreaResult> occluded_area_to_polygon(const PolygonView& receiver,
                                                                    const PolygonView& shooter,
                                                                    std::span<const PolygonView> occluders,
                                                                    const OccludedAreaOptions& options,
                                                                    ShadowScratch& scratch);

}  // namespace cellrad::solver
