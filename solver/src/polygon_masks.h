#pragma once
// Internal: polygon visibility masks (exact up to solver/tolerances.h's kPolygonMask* and their
// vertex cap; see docs/paper-reproduction.md for what those drop). A copy entering a cell carries, for each face it
// enters through, the set of points on that face that the shooter point sees: the face's
// rectangle less the central projection, from the shooter point, of every occluder met on the
// way, kept as disjoint convex polygons in the face's plane (doubles). A receiver is lit if its
// ray crosses its entry face inside that region and the receiving cell's own ray test passes.
#include <cellrad/solver/shaft.h>

#include <utility>

#include "cell_visibility.h"

namespace cellrad::solver::detail {

struct P2 {
  double x = 0, y = 0;
};
using ConvexPiece = std::vector<P2>;  // counter-clockwise, no repeated closing vertex

/// The signed area of a piece (positive counter-clockwise), m².
[[nodiscard]] double area(const ConvexPiece& p);
/// Drops each vertex closer than `short_edge` to the last one kept (and trailing ones close to
/// the first): the piece, still convex, loses at most thin triangles along its short edges, and
/// every edge left has a direction that is not rounding noise. Fewer than 3 vertices left: the
/// piece is narrower than `short_edge` across (a sliver or a speck) and counts as empty.
void drop_short_edges(ConvexPiece& p, double short_edge);
/// Appends to `out` the parts of the convex piece a outside the convex shadow sh (both
/// counter-clockwise, sh through drop_short_edges), pieces of area above `min_area` only.
void subtract(const ConvexPiece& a, const ConvexPiece& sh, double min_area, std::vector<ConvexPiece>& out);
/// Whether q lies in the piece (through drop_short_edges) or within `e` of its boundary.
[[nodiscard]] bool contains(const ConvexPiece& p, const P2& q, double e);

/// The open part of one face of the receiving cell (axis, side: -1 lo, +1 hi face, as the
/// receiving cell sees it), in the face's plane coordinates (u, v) = ((axis+1)%3, (axis+2)%3):
/// disjoint convex pieces and their bounding box.
struct FaceRegion {
  int axis = 0, side = -1;
  std::vector<ConvexPiece> pieces;
  P2 lo, hi;
  [[nodiscard]] std::size_t vertices() const {
    std::size_t n = 0;
    for (const auto& p : pieces) n += p.size();
    return n;
  }
};

class PolygonMasks : public FaceWaveSteps<FaceRegion> {
 public:

  /// `max_vertices`: the most vertices a region may reach before its cell stops subtracting
  /// occluders from it (counted in SolveStats::mask_regions_capped). Each cell's occluders are
  /// its patches merged by OccluderSet on a scene of the cell's patches (an input face's part in
  /// this cell whose patches tile their hull becomes one polygon). Errors: as OccluderSet::build.
  [[nodiscard]] static Expected<PolygonMasks> make(const CellContext& ctx, std::size_t max_vertices);

  [[nodiscard]] Exits origin_exits(std::uint32_t l, const ShooterGeometry& g, SolveStats& stats) const {
    return exits(l, g, nullptr, stats);
  }
  [[nodiscard]] const RayCaster& caster(std::uint32_t l) const { return ctx_.cell_rays[l]; }
  /// A receiver's ray is traced from where it enters the cell if it crosses the face it enters
  /// through inside the region that face received (to within kPolygonMaskEdgeRel·diag); this
  /// cell's own patches decide the rest.
  [[nodiscard]] auto plan(std::uint32_t l, const Wave& wave) const {
    return [this, &box = ctx_.s.cells[l], in = &Waves::incoming(wave, l)](
               const Vec3& from, const Vec3& to, bool, Vec3& org, Vec3& dir, double& tn, double& tf) {
      const Vec3 d = from - to;  // shooter -> receiver
      const SlabHit h = slab(to, d, box.lo, box.hi);
      if (!open(*in, h.in_axis, h.in_dir, to + d * h.tin)) return false;
      // The whole segment, not only its part in the box: a patch is a cell's by its centroid, so
      // one straddling the cell plane (a door's reveal, its threshold) reaches out of the box, and
      // the ray may meet its outer part before it enters the box.
      org = to;
      dir = d;
      tn = 0;
      tf = 1;
      return true;
    };
  }
  [[nodiscard]] Exits copy_exits(std::uint32_t l, const ShooterGeometry& g, const Wave& wave, SolveStats& stats) const {
    return exits(l, g, &Waves::incoming(wave, l), stats);
  }

 private:
  [[nodiscard]] bool open(const std::vector<FaceRegion>& in, int axis, int side, const Vec3& p) const;
  [[nodiscard]] Exits exits(std::uint32_t l, const ShooterGeometry& g, const std::vector<FaceRegion>* in,
                            SolveStats& stats) const;

  PolygonMasks(const CellContext& ctx, std::size_t max_vertices);

  CellContext ctx_;
  double edge_eps_;    // m: kPolygonMaskEdgeRel · diag
  double short_edge_;  // m: kPolygonMaskShortEdgeRel · diag
  std::size_t max_vertices_;
  std::vector<OccluderSet> occ_;                   // per cell: its patches, merged into input faces
  std::vector<std::vector<std::uint32_t>> order_;  // per cell: occ_'s polygons, largest first
};

static_assert(CellVisibilityStrategy<PolygonMasks>);

}  // namespace cellrad::solver::detail
