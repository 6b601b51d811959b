#pragma once
// Candidate occluders of a pair by shaft culling (Haines & Wallace 1991): a flat BVH over the
// frozen patches' bounding boxes, and shafts — the convex hull of a receiver (a point or a
// polygon) and a shooter polygon, cut by the two tangent planes — that reject a box only when it
// lies wholly outside one of the shaft's planes. Conservative: every patch that can change the
// occluded form factor is a candidate; some candidates change nothing (the exact clip decides).
#include <cellrad/core/expected.h>
#include <cellrad/core/vec3.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/form_factor.h>
#include <cellrad/solver/occluded_form_factor.h>

#include <array>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

namespace cellrad::solver {

/// A convex region as a box and half-spaces dot(normal[k], y) >= offset[k] (unit normals, m),
/// with the slack (m) by which a box must lie outside to be rejected.
struct Shaft {
  Vec3 lo, hi;
  std::vector<Vec3> normal;
  std::vector<double> offset;
  /// Per plane: 1 when a blocker must reach strictly inside (by more than the slack): x's (or
  /// R's) tangent plane and P's plane. A box that only touches such a plane (the patches of the
  /// receiver's or the shooter's own wall) cannot block and is culled with its whole subtree.
  std::vector<char> strict;
  double slack_m = 0;
  /// The slack of the strict planes (m): a box must reach this far inside them. A shaft that
  /// stands for many point shafts (points_shaft, polygon_shaft) takes one no larger than theirs,
  /// so that it never rejects a box one of them keeps.
  double strict_slack_m = 0;
};

/// The shaft from the point `x` (unit normal `n`) to the polygon `P`: the pyramid over P (the
/// planes through x and each edge of P, and P's plane) and x's tangent plane.
[[nodiscard]] Shaft point_shaft(const Vec3& x, const Vec3& n, const PolygonView& P);
/// The same into `out`, reusing its storage (no allocation once it has grown: the per-point path).
void point_shaft(const Vec3& x, const Vec3& n, const PolygonView& P, Shaft& out);

/// The shaft from the receiver polygon `R` (front normal from its corner order) to `P`: the
/// supporting planes of the convex hull of R ∪ P, and R's and P's front half-spaces.
[[nodiscard]] Shaft polygon_shaft(const PolygonView& R, const PolygonView& P);

/// One shaft for the point shafts point_shaft(x[k], n[k], P) of several receiver points (a block
/// of receivers of one shooter): the box of P and the points, the planes through an edge of P
/// and a corner of the points' box that support both (moved out to every corner: truly
/// supporting), P's plane and, when every n[k] is the same (bit for bit), the common tangent plane
/// through the point lowest along it. Its region contains each point's pyramid; its box slack is
/// the largest and its strict slack the smallest of the point shafts', and its strict planes are
/// theirs moved towards the points. So a box it rejects is rejected by every point shaft or lies
/// more than its slack outside every pyramid (where the exact clip finds nothing): its candidates
/// filtered by a point shaft (ShaftBvh::filter) give that point's factor bit for bit.
/// `x` and `n` have the same length, at least 1.
void points_shaft(std::span<const Vec3> x, std::span<const Vec3> n, const PolygonView& P, Shaft& out);

/// False when the box [lo, hi] lies wholly outside the shaft (its box or one of its planes).
[[nodiscard]] bool box_may_meet_shaft(const Shaft& shaft, const Vec3& lo, const Vec3& hi);

/// Patch ids i != exclude_a, exclude_b of `scene` whose bounding box may meet the shaft, in
/// ascending order, by testing every patch (the reference for ShaftBvh).
void shaft_candidates_brute(const partition::FrozenScene& scene, const Shaft& shaft, std::uint32_t exclude_a,
                            std::uint32_t exclude_b, std::vector<std::uint32_t>& out);

/// The patches that can block anything: those with some scene point (of scene.px/py/pz) more
/// than `eps_m` behind their plane (through the centroid). A segment between two points on or in
/// front of a patch's plane cannot cross the patch, so the others (a convex room's walls) never
/// occlude. Ascending ids. Parallel (TBB).
[[nodiscard]] std::vector<std::uint32_t> possible_occluders(const partition::FrozenScene& scene, double eps_m);

/// A flat BVH over the patches' bounding boxes, built once; queries are const and thread-safe.
class ShaftBvh {
 public:
  /// Errors: an empty scene, inconsistent corner offsets, non-finite corners.
  [[nodiscard]] static Expected<ShaftBvh> build(const partition::FrozenScene& scene);
  /// Over the patches `subset` only (e.g. possible_occluders): queries return ids of it alone.
  /// An empty subset gives a BVH that finds nothing. Errors as build.
  [[nodiscard]] static Expected<ShaftBvh> build(const partition::FrozenScene& scene,
                                                std::span<const std::uint32_t> subset);

  /// The same set as shaft_candidates_brute (ascending ids), in O(log N + candidates) for a thin
  /// shaft. `out` is cleared first; reuse it across queries to avoid allocation.
  void candidates(const Shaft& shaft, std::uint32_t exclude_a, std::uint32_t exclude_b,
                  std::vector<std::uint32_t>& out) const;

  /// The ids of `in` (kept in their order) other than exclude_a, exclude_b whose boxes may meet
  /// `shaft`: a point shaft's test of a group's candidates (points_shaft), no tree walk (the
  /// reference the tests check points_shaft's guarantee with).
  void filter(const Shaft& shaft, std::span<const std::uint32_t> in, std::uint32_t exclude_a, std::uint32_t exclude_b,
              std::vector<std::uint32_t>& out) const;

  [[nodiscard]] std::size_t node_count() const { return nodes_.size(); }

  /// The input face patch `i` comes from as one convex polygon (the hull of its patches' corners),
  /// when every patch of that face is in the BVH and their areas add up to the hull's
  /// (kFaceTileRel): then the face's patches tile it, and whatever the hull hides the patches
  /// hide together. An empty view otherwise. Face id: face_of(i) (or -1).
  [[nodiscard]] std::int32_t face_of(std::uint32_t i) const { return i < face_of_.size() ? face_of_[i] : -1; }
  [[nodiscard]] PolygonView face_polygon(std::int32_t f) const {
    const auto b = face_offset_[static_cast<std::size_t>(f)], e = face_offset_[static_cast<std::size_t>(f) + 1];
    return {face_x_.data() + b, face_y_.data() + b, face_z_.data() + b, e - b};
  }

 private:
  // Depth-first layout: an inner node's first child is the next node, its second `index`; a leaf
  // holds items_[index, index + count).
  struct Node {
    double lo[3], hi[3];
    std::uint32_t index = 0, count = 0;
  };
  std::vector<Node> nodes_;
  std::vector<std::uint32_t> items_;
  std::vector<double> lo_[3], hi_[3];  // per patch box
  std::uint32_t build_node(std::uint32_t begin, std::uint32_t end, int depth);
  void build_faces(const partition::FrozenScene& scene);
  std::vector<std::int32_t> face_of_;                   // per patch: its face polygon, or -1
  std::vector<std::uint32_t> face_offset_;              // face polygon f: corners [offset[f], offset[f+1])
  std::vector<double> face_x_, face_y_, face_z_;
};

/// The solver's occluders as convex polygons (exact shadows, round 4): each input face whose
/// patches tile its convex hull (ShaftBvh::face_polygon) as that one polygon, every other patch
/// of the BVH as itself. Whatever a face's patches hide from a point the hull hides too (they
/// tile it), so one clip replaces one per patch; the factors change only by rounding.
class OccluderSet {
 public:
  /// Over `bvh`'s patches (e.g. possible_occluders). Errors: as ShaftBvh::build.
  [[nodiscard]] static Expected<OccluderSet> build(const partition::FrozenScene& scene, const ShaftBvh& bvh,
                                                   std::span<const std::uint32_t> subset);
  [[nodiscard]] std::size_t size() const { return polys_.size(); }
  /// How many of the polygons are whole input faces (the rest are single patches).
  [[nodiscard]] std::size_t faces() const { return faces_; }
  [[nodiscard]] PolygonView polygon(std::uint32_t o) const {
    const auto b = polys_.corner_offset[o];
    return {polys_.vx.data() + b, polys_.vy.data() + b, polys_.vz.data() + b, polys_.corners(o)};
  }
  /// The polygons whose box may meet the shaft (ascending polygon ids, not patch ids): from a BVH
  /// over units, each blocker's box (the box of its corners, holding each member's) as one unit
  /// and every other polygon as its own, a unit's polygons returned together. A superset of the
  /// polygons whose own box meets the shaft, never missing one. `units` is working memory.
  void candidates(const Shaft& shaft, std::vector<std::uint32_t>& out, std::vector<std::uint32_t>& units) const;
  [[nodiscard]] const HidePretest& pretest(std::uint32_t o) const { return pretest_[o]; }
  /// Distinct for every set built in the process (per-thread caches key on it, not on the address).
  [[nodiscard]] std::uint64_t id() const { return id_; }

  /// Convex blockers (round 6): groups of polygons that share their edges (exact corners, each
  /// edge once in each direction) and bound a convex solid K with every polygon an outward facet;
  /// the rim left by missing facets (a box standing on the floor) must close into planar convex
  /// loops, K's missing facets. How many were found, and polygon o's blocker (or -1).
  [[nodiscard]] std::size_t blockers() const { return blocker_begin_.empty() ? 0 : blocker_begin_.size() - 1; }
  [[nodiscard]] std::int32_t blocker_of(std::uint32_t o) const { return blocker_of_.empty() ? -1 : blocker_of_[o]; }
  /// Drops from `ids` (occluder ids) and `polys` (their polygons, same order) the back facets of
  /// convex blockers for the point x and shooter S: a facet with x strictly behind its plane,
  /// of a blocker x lies outside of and whose facets x may be in front of are all present (or,
  /// if missing, S lies nowhere behind them). Its shadow from x lies inside the shadow of K's
  /// facets x is in front of, so the union of the shadows does not change (proof:
  /// convex_blockers.cpp). Stable: the kept entries keep their order.
  void drop_back_facets(const Vec3& x, const PolygonView& S, std::vector<std::uint32_t>& ids,
                        std::vector<PolygonView>& polys) const;
  /// Whether blocker b hides all of S from x: x outside b's solid K, every missing facet x may be
  /// in front of with S nowhere behind it (as drop_back_facets), and each segment from x to a
  /// corner of S passing through K at a point more than `margin_m` inside every facet's plane.
  /// Then every segment from x to S meets K's interior and enters it through a present facet
  /// (proof: convex_blockers.cpp): the point factor is exactly 0.
  [[nodiscard]] bool blocker_hides(std::int32_t b, const Vec3& x, const PolygonView& S, double margin_m) const;
  /// Blocker b's corners (each once), its edges (pairs of indices into them, each once) and its
  /// facets' unit outward normals, missing facets included: the node of the occluder hierarchy
  /// above its polygons (blocker_penumbra_planes).
  [[nodiscard]] std::span<const Vec3> blocker_corners(std::int32_t b) const {
    const auto u = static_cast<std::size_t>(b);
    return {blocker_corners_.data() + corner_begin_[u], corner_begin_[u + 1] - corner_begin_[u]};
  }
  [[nodiscard]] std::span<const std::array<std::uint32_t, 2>> blocker_edges(std::int32_t b) const {
    const auto u = static_cast<std::size_t>(b);
    return {blocker_edges_.data() + edge_begin_[u], edge_begin_[u + 1] - edge_begin_[u]};
  }
  [[nodiscard]] std::span<const Vec3> blocker_normals(std::int32_t b) const {
    const auto u = static_cast<std::size_t>(b);
    return {facet_normals_.data() + blocker_begin_[u], blocker_begin_[u + 1] - blocker_begin_[u]};
  }

 private:
  struct BlockerFacet {
    Vec3 n;          // unit outward normal
    double d = 0;    // plane dot(n, y) = d
    double tau = 0;  // rounding bound of dot(n, y) - d for the scene's points (0: n is an axis)
    std::uint32_t edge_begin = 0, edge_end = 0;  // a missing facet's in-plane outward edge planes
    bool present = true;
  };
  struct EdgePlane {
    Vec3 m;
    double d = 0, tau = 0;
  };
  void find_blockers();
  /// Records the group g (a convex blocker: its facets fs, the missing ones' edge planes es, all
  /// its polygons' points pts and its rim edges) as the next blocker.
  void add_blocker(std::span<const std::uint32_t> g, std::span<const BlockerFacet> fs, std::span<const EdgePlane> es,
                   std::span<const Vec3> pts, std::span<const std::pair<Vec3, Vec3>> rims);
  [[nodiscard]] bool blocker_usable(std::int32_t b, const Vec3& x, const PolygonView& S) const;
  std::vector<std::int32_t> blocker_of_;      // per polygon
  std::vector<std::uint32_t> facet_of_;       // per polygon in a blocker: its facet
  std::vector<std::uint32_t> blocker_begin_;  // blocker b: facets [begin[b], begin[b+1])
  std::vector<BlockerFacet> facets_;
  std::vector<EdgePlane> edge_planes_;
  std::vector<Vec3> facet_normals_;                   // parallel to facets_
  std::vector<std::uint32_t> corner_begin_, edge_begin_;  // per blocker, as blocker_begin_
  std::vector<Vec3> blocker_corners_;
  std::vector<std::array<std::uint32_t, 2>> blocker_edges_;
  std::vector<std::uint32_t> unit_begin_, unit_members_;  // BVH unit u: polygons [begin[u], begin[u+1])
  std::uint64_t id_ = 0;
  partition::FrozenScene polys_;  // the polygons' corners only (area: 0 per polygon, for size())
  ShaftBvh bvh_;
  std::vector<HidePretest> pretest_;
  std::size_t faces_ = 0;
};

/// A plane dot(m, y) = d (unit m, m) with the shooter on its positive side.
struct SidePlane {
  Vec3 m;
  double d = 0;
};

/// The penumbra bound of the convex occluder O for the convex shooter S (unit normal nS, a point
/// cS of its plane): appends to `out` the planes that separate S from O — O's own plane when S
/// lies on one side of it (every corner at or beyond −rounding, one beyond +rounding), and the planes through an edge of O and a corner of S with S
/// on the positive and O on the other side (checked on every corner, to within the rounding of
/// the check; the planes through an edge of S and a corner of O are left out, penumbra.cpp). False, and nothing appended, when O has no corner more
/// than `eps_m` in front of S's plane: then O cannot stand between S and any point in front of it.
/// A point more than the slack (shadow_tol::kPenumbraSlackRel) on S's side of one of the planes
/// has no segment to S that meets O (penumbra.cpp: the proof), so O is irrelevant for it.
bool penumbra_planes(const PolygonView& S, const Vec3& nS, const Vec3& cS, const PolygonView& O, double eps_m,
                     std::vector<SidePlane>& out);

/// penumbra_planes for a convex blocker of an OccluderSet (its corners, edges and facet normals):
/// its facet planes and the planes through its edges and S's corners that separate S from all of
/// it. A point more than the slack (kPenumbraSlackRel) on S's side of one has no segment to S
/// that meets any of the blocker's polygons (penumbra.cpp). False when no corner lies more than
/// `eps_m` in front of S's plane.
bool blocker_penumbra_planes(const PolygonView& S, const Vec3& nS, const Vec3& cS, std::span<const Vec3> corners,
                             std::span<const std::array<std::uint32_t, 2>> edges, std::span<const Vec3> facet_normals,
                             double eps_m, std::vector<SidePlane>& out);

/// Whether the point x lies more than `slack_m` on the positive side of one of `planes`.
[[nodiscard]] inline bool outside_penumbra(std::span<const SidePlane> planes, const Vec3& x, double slack_m) {
  for (const SidePlane& p : planes)
    if (dot(p.m, x) - p.d > slack_m) return true;
  return false;
}

/// Whether the whole box [lo, hi] lies more than `slack_m` on the positive side of one of `planes`.
[[nodiscard]] inline bool box_outside_penumbra(std::span<const SidePlane> planes, const Vec3& lo, const Vec3& hi,
                                               double slack_m) {
  for (const SidePlane& p : planes) {
    const double v = p.m.x * (p.m.x > 0 ? lo.x : hi.x) + p.m.y * (p.m.y > 0 ? lo.y : hi.y) +
                     p.m.z * (p.m.z > 0 ? lo.z : hi.z);
    if (v - p.d > slack_m) return true;
  }
  return false;
}

/// Working memory of occluded_point_to_patch (one per thread).
struct PatchShadowScratch {
  Shaft shaft;
  std::vector<std::uint32_t> candidates;
  std::vector<PolygonView> occluders;
  std::vector<std::uint32_t> occluder_ids;  // the occluders' ids where the caller keeps them
  ShadowScratch shadow;
};

/// The exact occluded factor from the point `x` (unit normal `n`) on patch `receiver` to patch
/// `shooter` of `scene`, every other patch in the point shaft an occluder (candidates from
/// `bvh`, ascending ids, so the result does not depend on the BVH's layout). Equal, bit for
/// bit, to occluded_point_to_polygon over all patches but the two (tested). A pair seen from
/// behind still pays one shaft query (the kernel decides F = 0 afterwards).
[[nodiscard]] double occluded_point_to_patch(const partition::FrozenScene& scene, const ShaftBvh& bvh, const Vec3& x,
                                             const Vec3& n, std::uint32_t receiver, std::uint32_t shooter,
                                             PatchShadowScratch& scratch, ShadowStats* stats = nullptr);

}  // namespace cellrad::solver
