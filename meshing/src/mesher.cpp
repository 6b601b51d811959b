// CGAL meshing of input polygons into convex patches. CGAL types stay in this file.
#include <cellrad/meshing/mesher.h>
#include <cellrad/core/tolerances.h>
#include <cellrad/meshing/tolerances.h>

#include "triage_passes.h"

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Delaunay_mesh_face_base_2.h>
#include <CGAL/Delaunay_mesh_size_criteria_2.h>
#include <CGAL/Delaunay_mesh_vertex_base_2.h>
#include <CGAL/Delaunay_mesher_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_2_algorithms.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <tuple>
#include <deque>
#include <map>
#include <set>
#include <unordered_map>

namespace cellrad::meshing {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point2 = K::Point_2;
using Vb = CGAL::Delaunay_mesh_vertex_base_2<K>;
using Fb = CGAL::Delaunay_mesh_face_base_2<K>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using CDT = CGAL::Constrained_Delaunay_triangulation_2<K, Tds>;
using Criteria = CGAL::Delaunay_mesh_size_criteria_2<CDT>;
// Constraints that cross each other (a self-intersecting ring) are split at the crossing.
using CDTx = CGAL::Constrained_Delaunay_triangulation_2<K, CGAL::Default, CGAL::Exact_predicates_tag>;

int winding(const std::vector<Point2>& poly, const Point2& p);

// Shape bound of CGAL's Delaunay mesher: 0.125 bounds the smallest angle to about 20.7 degrees,
// CGAL's documented default, which keeps patches well shaped without over-refining.
constexpr double kMesherShapeBound = 0.125;

/// The plane a face is projected to: drop axis k (the dominant normal component) and order the
/// two remaining axes so that the face is counter-clockwise in (u, v). Projected coordinates are
/// exact copies of the input doubles, so CGAL's exact predicates decide on the true input.
struct Projection {
  int k = 2, u = 0, v = 1;
  Vec3 normal;     // unit Newell normal
  double offset;   // plane: dot(normal, x) == offset
  Vec3 lift(double a, double b) const {
    double c[3];
    c[u] = a;
    c[v] = b;
    c[k] = (offset - normal[u] * a - normal[v] * b) / normal[k];
    return {c[0], c[1], c[2]};
  }
};

/// Fills the projection for unit normal n: drop the dominant axis, order the other two so the
/// polygon is counter-clockwise in (u, v), plane offset through the vertex average.
void set_axes(const std::vector<Vec3>& pts, const Vec3& n, Projection& pr) {
  pr.normal = n;
  const double ax = std::fabs(n.x), ay = std::fabs(n.y), az = std::fabs(n.z);
  pr.k = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2);
  pr.u = (pr.k + 1) % 3;
  pr.v = (pr.k + 2) % 3;
  if (n[pr.k] < 0) std::swap(pr.u, pr.v);
  Vec3 c;
  for (const auto& p : pts) c += p;
  pr.offset = dot(n, c / double(pts.size()));
}

/// Newell normal (about the first vertex) and the projection that keeps the polygon
/// counter-clockwise in (u, v). Returns false for a zero normal.
bool make_projection(const std::vector<Vec3>& pts, Projection& pr, double& area) {
  Vec3 N;
  for (std::size_t k = 0; k < pts.size(); ++k)
    N += cross(pts[k] - pts[0], pts[(k + 1) % pts.size()] - pts[0]);
  area = 0.5 * length(N);
  if (!(length(N) > 0) || !is_finite(N)) return false;
  set_axes(pts, N / length(N), pr);
  return true;
}

/// Shared output: a polygon soup being built, with edge points computed once per edge.
class SoupBuilder {
 public:
  static constexpr std::uint32_t kNone = ~0u;
  PolygonSoup soup;

  /// Soup vertex ids for the vertices of a 2D triangulation of a face projected by `pr`: a
  /// vertex at one of the face's corners (`original`, by projected coordinates) keeps its id, a
  /// new one (a Steiner point, a crossing) is lifted into the face's plane and added once.
  template <class Handle>
  auto vertex_ids(const std::map<std::pair<double, double>, std::uint32_t>& original, const Projection& pr) {
    return [this, &original, &pr, ids = std::map<Handle, std::uint32_t>{}](Handle h) mutable {
      auto it = ids.find(h);
      if (it != ids.end()) return it->second;
      const auto& p = h->point();
      auto o = original.find({p.x(), p.y()});
      const std::uint32_t id = o != original.end() ? o->second : add_vertex(pr.lift(p.x(), p.y()));
      ids.emplace(h, id);
      return id;
    };
  }

  std::uint32_t add_vertex(const Vec3& p) {
    soup.vertices.push_back(p);
    return static_cast<std::uint32_t>(soup.vertices.size() - 1);
  }
  std::uint32_t piece = 0;  // input piece stamped on every polygon emitted (mesh_pieces)

  void emit(std::uint32_t face, std::initializer_list<std::uint32_t> ids) {
    soup.indices.insert(soup.indices.end(), ids.begin(), ids.end());
    close(face);
  }
  void emit(std::uint32_t face, const std::vector<std::uint32_t>& ids) {
    soup.indices.insert(soup.indices.end(), ids.begin(), ids.end());
    close(face);
  }

  /// Soup ids of the n+1 points splitting the segment between vertices a and b, ordered from a
  /// to b. Computed once from the lower id, so both polygons sharing the edge get the same
  /// doubles and the same ids.
  std::vector<std::uint32_t> edge_points(std::uint32_t a, std::uint32_t b, int n) {
    const bool flip = a > b;
    const std::uint32_t lo = flip ? b : a, hi = flip ? a : b;
    auto key = std::make_tuple(lo, hi, n);
    auto it = edge_cache_.find(key);
    if (it == edge_cache_.end()) {
      std::vector<std::uint32_t> ids(n + 1);
      const Vec3 pa = soup.vertices[lo], pb = soup.vertices[hi];
      ids[0] = lo;
      ids[n] = hi;
      for (int i = 1; i < n; ++i) ids[i] = add_vertex(pa + (pb - pa) * (double(i) / n));
      it = edge_cache_.emplace(key, std::move(ids)).first;
    }
    std::vector<std::uint32_t> out = it->second;
    if (flip) std::reverse(out.begin(), out.end());
    return out;
  }

  /// Constrained Delaunay triangulation of a simple polygon (soup ids, counter-clockwise in the
  /// projection), refined by CGAL's Delaunay mesher when `refine_size` > 0. Returns the inside
  /// triangles as soup ids; Steiner points are lifted to the polygon's plane.
  std::vector<std::array<std::uint32_t, 3>> triangulate(const std::vector<std::uint32_t>& ring,
                                                         const Projection& pr, double refine_size) {
    CDT cdt;
    std::map<std::pair<double, double>, std::uint32_t> original;
    std::vector<CDT::Vertex_handle> vh;
    for (auto id : ring) {
      const Vec3 p = soup.vertices[id];
      vh.push_back(cdt.insert(Point2(p[pr.u], p[pr.v])));
      original.emplace(std::make_pair(p[pr.u], p[pr.v]), id);
    }
    for (std::size_t k = 0; k < vh.size(); ++k) cdt.insert_constraint(vh[k], vh[(k + 1) % vh.size()]);

    auto mark_outside = [&cdt]() {
      // Flood fill from the infinite face without crossing constraints: that is the outside.
      std::unordered_map<CDT::Face_handle, bool> outside;
      std::deque<CDT::Face_handle> todo{cdt.infinite_face()};
      outside[cdt.infinite_face()] = true;
      while (!todo.empty()) {
        auto fh = todo.front();
        todo.pop_front();
        for (int i = 0; i < 3; ++i) {
          if (cdt.is_constrained(CDT::Edge(fh, i))) continue;
          auto nb = fh->neighbor(i);
          if (outside.emplace(nb, true).second) todo.push_back(nb);
        }
      }
      return outside;
    };

    if (refine_size > 0) {
      std::vector<Point2> seeds;  // one point in each outside face: the mesher leaves those alone
      auto outside = mark_outside();
      for (auto fh : cdt.finite_face_handles())
        if (outside.count(fh)) seeds.push_back(CGAL::centroid(cdt.triangle(fh)));
      CGAL::refine_Delaunay_mesh_2(cdt, seeds.begin(), seeds.end(),
                                   Criteria(kMesherShapeBound, refine_size), false);
    }
    auto outside = mark_outside();
    std::vector<std::array<std::uint32_t, 3>> tris;
    auto id_of = vertex_ids<CDT::Vertex_handle>(original, pr);
    for (auto fh : cdt.finite_face_handles()) {
      if (outside.count(fh)) continue;
      // CDT faces are counter-clockwise in (u, v), which is the front orientation by construction.
      tris.push_back({id_of(fh->vertex(0)), id_of(fh->vertex(1)), id_of(fh->vertex(2))});
    }
    return tris;
  }

  /// A self-intersecting ring, split at its crossings (CDT with intersecting constraints) into
  /// triangles with non-zero winding number; a triangle of negative winding is reversed, so each
  /// lobe faces the side its own boundary turns about. Crossing points are lifted to the plane.
  std::vector<std::array<std::uint32_t, 3>> triangulate_by_winding(const std::vector<std::uint32_t>& ring,
                                                                    const Projection& pr) {
    CDTx cdt;
    std::map<std::pair<double, double>, std::uint32_t> original;
    std::vector<Point2> poly;
    std::vector<CDTx::Vertex_handle> vh;
    for (auto id : ring) {
      const Vec3 p = soup.vertices[id];
      poly.emplace_back(p[pr.u], p[pr.v]);
      vh.push_back(cdt.insert(poly.back()));
      original.emplace(std::make_pair(p[pr.u], p[pr.v]), id);
    }
    for (std::size_t k = 0; k < vh.size(); ++k)
      if (vh[k] != vh[(k + 1) % vh.size()]) cdt.insert_constraint(vh[k], vh[(k + 1) % vh.size()]);
    auto id_of = vertex_ids<CDTx::Vertex_handle>(original, pr);
    std::vector<std::array<std::uint32_t, 3>> tris;
    for (auto fh : cdt.finite_face_handles()) {
      const int wn = winding(poly, CGAL::centroid(cdt.triangle(fh)));
      if (wn == 0) continue;
      std::array<std::uint32_t, 3> t{id_of(fh->vertex(0)), id_of(fh->vertex(1)), id_of(fh->vertex(2))};
      if (wn < 0) std::swap(t[1], t[2]);
      tris.push_back(t);
    }
    return tris;
  }

 private:
  void close(std::uint32_t face) {
    soup.offsets.push_back(static_cast<std::uint32_t>(soup.indices.size()));
    soup.source_face.push_back(face);
    soup.piece.push_back(piece);
  }
  std::map<std::tuple<std::uint32_t, std::uint32_t, int>, std::vector<std::uint32_t>> edge_cache_;
};

/// The largest corner normal, for faces whose Newell normal vanishes because lobes of opposite
/// orientation cancel (a symmetric bow-tie). Returns false when every corner is collinear.
bool corner_projection(const std::vector<Vec3>& pts, Projection& pr) {
  Vec3 best;
  double best_len = 0;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    const Vec3 c = cross(pts[(k + 1) % pts.size()] - pts[k], pts[(k + 2) % pts.size()] - pts[(k + 1) % pts.size()]);
    if (length(c) > best_len) { best_len = length(c); best = c; }
  }
  if (!(best_len > 0) || !is_finite(best)) return false;
  set_axes(pts, best / best_len, pr);
  return true;
}

/// Winding number of a closed polygon about p, from exact orientation predicates.
int winding(const std::vector<Point2>& poly, const Point2& p) {
  int wn = 0;
  for (std::size_t k = 0; k < poly.size(); ++k) {
    const Point2 &a = poly[k], &b = poly[(k + 1) % poly.size()];
    if (a.y() <= p.y()) {
      if (b.y() > p.y() && CGAL::orientation(a, b, p) == CGAL::LEFT_TURN) ++wn;
    } else if (b.y() <= p.y() && CGAL::orientation(a, b, p) == CGAL::RIGHT_TURN) {
      --wn;
    }
  }
  return wn;
}

/// Step 1 with the triage: input faces -> findings and convex planar pieces.
class PieceMaker {
 public:
  PieceMaker(const InputScene& scene, double diag, const TriageOptions& options)
      : scene_(scene), diag_(diag), log_(options) {
    scene_to_soup_.assign(scene.vertices.size(), SoupBuilder::kNone);
  }

  MeshResult run() {
    const double tol = tol::kMergeRel * diag_;
    rings_ = detail::make_rings(scene_);
    detail::merge_duplicates(scene_, tol, rings_, log_);
    detail::drop_repeats(scene_, rings_, log_);
    const std::size_t F = scene_.face_count();
    verdicts_.resize(F);
    for (std::size_t f = 0; f < F; ++f)
      if (rings_.alive[f]) verdicts_[f] = classify(f, true);
    detail::find_t_junctions(tol, rings_, log_);
    detail::orient_shells(rings_, log_);
    for (std::size_t f = 0; f < F; ++f)
      if (rings_.alive[f] && rings_.changed[f]) verdicts_[f] = classify(f, false);
    for (std::size_t f = 0; f < F; ++f)
      if (rings_.alive[f]) emit(f);

    MeshResult r;
    r.patches = std::move(out_.soup);
    r.patches.piece.clear();  // these are the pieces: no parent piece to name
    const auto drop = detail::find_overlaps(r.patches, F, log_);
    if (std::find(drop.begin(), drop.end(), 1) != drop.end()) r.patches = without_faces(r.patches, drop);
    r.stats.convex_pieces = r.patches.size();
    for (const auto& fd : log_.findings) {
      const bool skipped = fd.action == Policy::Skip, repaired = fd.action == Policy::Repair;
      switch (fd.kind) {
        case FindingKind::ZeroArea: case FindingKind::Needle: r.stats.dropped_degenerate += skipped; break;
        case FindingKind::SelfIntersecting: r.stats.dropped_self_intersecting += skipped; break;
        case FindingKind::NonPlanar: r.stats.non_planar_triangulated += repaired; break;
        case FindingKind::NonConvex: r.stats.non_convex_split += repaired; break;
        default: break;
      }
    }
    r.findings = std::move(log_.findings);
    std::stable_sort(r.findings.begin(), r.findings.end(), [](const Finding& a, const Finding& b) {
      return std::tie(a.face, a.kind) < std::tie(b.face, b.kind);
    });
    return r;
  }

 private:
  enum class How { Whole, Triangles, Winding };
  struct Verdict {
    How how = How::Whole;
    Projection pr;
  };

  std::uint32_t soup_of_scene_vertex(std::uint32_t vi) {
    if (scene_to_soup_[vi] == SoupBuilder::kNone) scene_to_soup_[vi] = out_.add_vertex(scene_.vertices[vi]);
    return scene_to_soup_[vi];
  }

  /// Records a finding (only on the first look at a face: a second look after a scene-level
  /// repair reports what became of the repaired ring under the same kind) and applies it:
  /// returns false when the face is dropped.
  bool act(std::size_t f, FindingKind k, std::string detail, bool first) {
    const auto key = std::make_pair(static_cast<std::uint32_t>(f), k);
    Policy p = Policy::Warn;
    if (first || !recorded_.count(key)) {
      if (!first) detail += " (after the T-junction or orientation repair)";
      p = log_.record(k, static_cast<std::uint32_t>(f), std::move(detail));
      recorded_.insert(key);
    } else {  // already reported on the first look: act on it again, do not report it twice
      for (const auto& fd : log_.findings)
        if (fd.face == key.first && fd.kind == k) p = fd.action;
    }
    if (p == Policy::Skip || p == Policy::Error) { rings_.alive[f] = 0; return false; }
    return true;
  }

  static std::string num(double x) {
    char b[32];
    std::snprintf(b, sizeof b, "%.3g", x);
    return b;
  }

  /// A self-intersecting face: split by winding number when its policy keeps it, unless it has
  /// more vertices than a repair may take (tol::kMaxWindingRepairVertices): then it is skipped,
  /// and its finding says why and records the skip.
  void self_intersecting(std::size_t f, std::string detail, bool first, Verdict& out) {
    const std::size_t n = rings_.ring[f].size();
    if (n <= tol::kMaxWindingRepairVertices) {
      if (act(f, FindingKind::SelfIntersecting, std::move(detail), first)) out.how = How::Winding;
      return;
    }
    detail += "; with " + std::to_string(n) + " vertices (over " + std::to_string(tol::kMaxWindingRepairVertices) +
              ") it is not split: the split grows with the square of its crossings";
    if (!act(f, FindingKind::SelfIntersecting, std::move(detail), first)) return;  // skipped or refused anyway
    rings_.alive[f] = 0;
    for (auto& fd : log_.findings)
      if (fd.face == f && fd.kind == FindingKind::SelfIntersecting) fd.action = Policy::Skip;
  }

  /// The per-face checks, in order: zero area, self-intersection, needle, planarity, convexity.
  /// The ring is left counter-clockwise in the verdict's projection.
  Verdict classify(std::size_t f, bool first) {
    Verdict out;
    auto& ids = rings_.ring[f];
    std::vector<Vec3> pts;
    for (auto v : ids) pts.push_back(rings_.at(v));
    if (pts.size() < 3) {
      act(f, FindingKind::ZeroArea, "fewer than 3 distinct vertices", first);
      rings_.alive[f] = 0;
      return out;
    }
    Projection& pr = out.pr;
    double area = 0;
    const double min_area = tol::kDegenerateAreaRel * diag_ * diag_;
    auto project = [&](const Projection& q) {
      std::vector<Point2> poly;
      for (const auto& p : pts) poly.emplace_back(p[q.u], p[q.v]);
      return poly;
    };
    if (!make_projection(pts, pr, area) || !(area > min_area)) {
      // Lobes of opposite orientation cancel in the Newell normal: a bow-tie, not a zero area.
      if (corner_projection(pts, pr)) {
        const auto poly = project(pr);
        if (!CGAL::is_simple_2(poly.begin(), poly.end(), K())) {
          self_intersecting(f, "the boundary crosses itself; its lobes' areas cancel", first, out);
          return out;
        }
      }
      act(f, FindingKind::ZeroArea, "area " + num(area) + " m² <= " + num(min_area) + " m² (1e-14 diag²)", first);
      rings_.alive[f] = 0;
      return out;
    }
    std::vector<Point2> poly = project(pr);
    if (!CGAL::is_simple_2(poly.begin(), poly.end(), K())) {
      self_intersecting(f, "the boundary crosses or touches itself", first, out);
      return out;
    }
    Vec3 lo = pts[0], hi = pts[0];
    for (const auto& p : pts) {
      lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
      hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
    }
    const double size = length(hi - lo);
    if (area < tol::kNeedleAspect * size * size &&
        !act(f, FindingKind::Needle, "area / size² = " + num(area / (size * size)) + " < 1e-6 (size " + num(size) + " m)", first))
      return out;

    double diameter = 0, off_plane = 0;
    Vec3 c;
    for (const auto& p : pts) c += p;
    c = c / double(pts.size());
    for (const auto& p : pts) {
      diameter = std::max(diameter, length(p - pts[0]));
      off_plane = std::max(off_plane, std::fabs(dot(pr.normal, p - c)));
    }
    const bool planar = off_plane <= tol::kPlanarityRel * diameter;
    if (CGAL::orientation_2(poly.begin(), poly.end(), K()) != CGAL::COUNTERCLOCKWISE) {
      // Only a non-planar face can project clockwise against its own Newell normal.
      std::reverse(poly.begin(), poly.end());
      std::reverse(ids.begin(), ids.end());
    }
    bool convex = true;
    for (std::size_t k = 0; k < poly.size() && convex; ++k)
      convex = CGAL::orientation(poly[k], poly[(k + 1) % poly.size()], poly[(k + 2) % poly.size()]) != CGAL::RIGHT_TURN;
    if (!planar) {
      if (act(f, FindingKind::NonPlanar, "a vertex is " + num(off_plane) + " m off the face's plane (" +
                                             num(off_plane / diameter) + " of its size, limit 1e-6)", first))
        out.how = How::Triangles;
      return out;
    }
    if (!convex && act(f, FindingKind::NonConvex, "a reflex corner; split into convex pieces", first)) out.how = How::Triangles;
    return out;
  }

  void emit(std::size_t f) {
    const auto fid = static_cast<std::uint32_t>(f);
    const Verdict& vd = verdicts_[f];
    std::vector<std::uint32_t> ring;
    for (auto vi : rings_.ring[f]) ring.push_back(soup_of_scene_vertex(vi));
    switch (vd.how) {
      case How::Whole: out_.emit(fid, ring); return;
      case How::Triangles:
        for (const auto& t : out_.triangulate(ring, vd.pr, 0)) out_.emit(fid, {t[0], t[1], t[2]});
        return;
      case How::Winding:
        for (const auto& t : out_.triangulate_by_winding(ring, vd.pr)) out_.emit(fid, {t[0], t[1], t[2]});
        return;
    }
  }

  static PolygonSoup without_faces(const PolygonSoup& in, const std::vector<char>& drop) {
    PolygonSoup out;
    out.vertices = in.vertices;
    for (std::size_t i = 0; i < in.size(); ++i) {
      if (drop[in.source_face[i]]) continue;
      out.indices.insert(out.indices.end(), in.indices.begin() + in.offsets[i], in.indices.begin() + in.offsets[i + 1]);
      out.offsets.push_back(static_cast<std::uint32_t>(out.indices.size()));
      out.source_face.push_back(in.source_face[i]);
    }
    return out;
  }

  const InputScene& scene_;
  double diag_;
  std::set<std::pair<std::uint32_t, FindingKind>> recorded_;  // (face, kind) found on the first look
  detail::FindingLog log_;
  detail::Rings rings_;
  std::vector<Verdict> verdicts_;
  SoupBuilder out_;
  std::vector<std::uint32_t> scene_to_soup_;
};

/// Step 2: convex pieces -> patches with longest edge <= L.
class PatchMaker {
 public:
  PatchMaker(const PolygonSoup& pieces, double L) : in_(pieces), L_(L) {
    out_.soup.vertices = pieces.vertices;  // piece vertices keep their ids
  }

  PolygonSoup run() {
    for (std::size_t i = 0; i < in_.size(); ++i) piece(i);
    return std::move(out_.soup);
  }

 private:
  int divisions(double len) const { return std::max(1, static_cast<int>(std::ceil(len / L_))); }
  const Vec3& V(std::uint32_t id) const { return out_.soup.vertices[id]; }

  void piece(std::size_t i) {
    const auto face = in_.source_face[i];
    out_.piece = static_cast<std::uint32_t>(i);
    std::vector<std::uint32_t> ring(in_.indices.begin() + in_.offsets[i], in_.indices.begin() + in_.offsets[i + 1]);
    if (L_ <= 0) { out_.emit(face, ring); return; }
    if (ring.size() == 3) { triangle(face, ring[0], ring[1], ring[2]); return; }
    if (ring.size() == 4) { quad(face, ring.data()); return; }
    double lmax = 0;
    for (std::size_t k = 0; k < ring.size(); ++k) lmax = std::max(lmax, length(V(ring[(k + 1) % ring.size()]) - V(ring[k])));
    std::vector<Vec3> pts;
    for (auto id : ring) pts.push_back(V(id));
    Projection pr;
    double area;
    if (lmax <= L_ || !make_projection(pts, pr, area)) { out_.emit(face, ring); return; }
    // Projected lengths shrink by at most |n_k|, so this 2D bound keeps 3D edges <= L.
    for (const auto& t : out_.triangulate(ring, pr, L_ * std::fabs(pr.normal[pr.k])))
      out_.emit(face, {t[0], t[1], t[2]});
  }

  void triangle(std::uint32_t face, std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    const double lmax = std::max({length(V(b) - V(a)), length(V(c) - V(b)), length(V(a) - V(c))});
    const int n = divisions(lmax);
    if (n == 1) { out_.emit(face, {a, b, c}); return; }
    // Grid id(i, j), i along a->b, j along a->c, i + j <= n.
    std::vector<std::uint32_t> id((n + 1) * (n + 1), SoupBuilder::kNone);
    auto at = [&](int i, int j) -> std::uint32_t& { return id[i * (n + 1) + j]; };
    auto ab = out_.edge_points(a, b, n), ac = out_.edge_points(a, c, n), bc = out_.edge_points(b, c, n);
    for (int i = 0; i <= n; ++i) { at(i, 0) = ab[i]; at(0, i) = ac[i]; at(n - i, i) = bc[i]; }
    const Vec3 pa = V(a), eb = V(b) - V(a), ec = V(c) - V(a);
    for (int i = 1; i < n; ++i)
      for (int j = 1; i + j < n; ++j) at(i, j) = out_.add_vertex(pa + eb * (double(i) / n) + ec * (double(j) / n));
    for (int i = 0; i < n; ++i)
      for (int j = 0; i + j < n; ++j) {
        out_.emit(face, {at(i, j), at(i + 1, j), at(i, j + 1)});
        if (i + j + 1 < n) out_.emit(face, {at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)});
      }
  }

  /// Convex planar quad (counter-clockwise): bilinear grid. Every cell of the grid is convex
  /// because the bilinear map of a convex planar quad has a positive Jacobian.
  void quad(std::uint32_t face, const std::uint32_t q[4]) {
    const int nu = divisions(std::max(length(V(q[1]) - V(q[0])), length(V(q[2]) - V(q[3]))));
    const int nv = divisions(std::max(length(V(q[3]) - V(q[0])), length(V(q[2]) - V(q[1]))));
    std::vector<std::uint32_t> id((nu + 1) * (nv + 1), SoupBuilder::kNone);
    auto at = [&](int i, int j) -> std::uint32_t& { return id[j * (nu + 1) + i]; };
    auto e01 = out_.edge_points(q[0], q[1], nu), e32 = out_.edge_points(q[3], q[2], nu);
    auto e03 = out_.edge_points(q[0], q[3], nv), e12 = out_.edge_points(q[1], q[2], nv);
    for (int i = 0; i <= nu; ++i) { at(i, 0) = e01[i]; at(i, nv) = e32[i]; }
    for (int j = 0; j <= nv; ++j) { at(0, j) = e03[j]; at(nu, j) = e12[j]; }
    const Vec3 p0 = V(q[0]), p1 = V(q[1]), p2 = V(q[2]), p3 = V(q[3]);
    for (int j = 1; j < nv; ++j)
      for (int i = 1; i < nu; ++i) {
        const double s = double(i) / nu, t = double(j) / nv;
        // Offsets from p0, added to p0 once: one rounding at the coordinates' magnitude, so a
        // translated scene keeps axis-aligned quads exactly planar.
        at(i, j) = out_.add_vertex(p0 + ((p1 - p0) * (s * (1 - t)) + (p2 - p0) * (s * t) +
                                         (p3 - p0) * ((1 - s) * t)));
      }
    for (int j = 0; j < nv; ++j)
      for (int i = 0; i < nu; ++i)
        out_.emit(face, {at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)});
  }

  const PolygonSoup& in_;
  double L_;
  SoupBuilder out_;
};

}  // namespace

double default_patch_size(const InputScene& scene) { return face_bounds(scene).diagonal() / 40.0; }

TriageResult triage(const InputScene& scene, const TriageOptions& options) {
  TriageResult out;
  const double diag = face_bounds(scene).diagonal();
  if (!(diag > 0) || !std::isfinite(diag)) {
    out.error = bad_input(scene.source, 0, "scene has zero extent (all vertices coincide)");
    return out;
  }
  out.mesh = PieceMaker(scene, diag, options).run();
  for (const auto& f : out.mesh.findings)
    if (f.action == Policy::Error) {
      // Name the face's own file and line (or, for binary formats, its element index).
      const std::size_t fi = scene.face_file.empty() ? 0 : scene.face_file[f.face];
      const bool known = fi < scene.files.size();
      const bool binary = known && scene.files[fi].binary;
      const int line = f.face < scene.face_line.size() ? static_cast<int>(scene.face_line[f.face]) : 0;
      std::string msg = "face " + std::to_string(f.face) + ": " + std::string(name(f.kind)) + ": " + f.detail +
                        " (policy 'error' for " + std::string(name(f.kind)) + ")";
      if (binary) msg = "face #" + std::to_string(line) + " of the file, " + msg;
      out.error = bad_input(known ? scene.files[fi].path : scene.source, binary ? 0 : line, msg);
      return out;
    }
  if (out.mesh.patches.size() == 0)
    out.error = bad_input(scene.source, 0, "no face survived meshing (all degenerate or invalid)");
  return out;
}

Expected<MeshResult> convex_pieces(const InputScene& scene, const TriageOptions& options) {
  auto t = triage(scene, options);
  if (t.error) return *t.error;
  return std::move(t.mesh);
}

double estimate_patch_count(const PolygonSoup& pieces, double L) {
  if (!(L > 0)) return double(pieces.size());
  auto div = [&](double len) { return std::max(1.0, std::ceil(len / L)); };  // as PatchMaker, in doubles
  double total = 0;
  for (std::size_t i = 0; i < pieces.size(); ++i) {
    const std::uint32_t* r = pieces.indices.data() + pieces.offsets[i];
    const std::size_t n = pieces.polygon_size(i);
    auto len = [&](std::size_t a, std::size_t b) { return length(pieces.vertices[r[b]] - pieces.vertices[r[a]]); };
    if (n == 3) {
      const double d = div(std::max({len(0, 1), len(1, 2), len(2, 0)}));
      total += d * d;
    } else if (n == 4) {
      total += div(std::max(len(0, 1), len(3, 2))) * div(std::max(len(0, 3), len(1, 2)));
    } else {
      // The refined triangulation: about two triangles per L x L square of area, plus the
      // boundary's subdivisions.
      Vec3 nw{0, 0, 0};
      double perimeter = 0;
      for (std::size_t k = 0; k < n; ++k) {
        nw = nw + cross(pieces.vertices[r[k]], pieces.vertices[r[(k + 1) % n]]);
        perimeter += len(k, (k + 1) % n);
      }
      total += std::max(1.0, 2.0 * 0.5 * length(nw) / (L * L) + perimeter / L);
    }
  }
  return total;
}

MeshResult mesh_pieces(const PolygonSoup& pieces, double patch_size_m, MeshStats stats) {
  MeshResult r;
  r.patches = PatchMaker(pieces, patch_size_m).run();
  r.stats = stats;
  r.stats.patch_size_m = patch_size_m;
  return r;
}

Expected<MeshResult> mesh_scene(const InputScene& scene, const MeshOptions& options, const TriageOptions& triage) {
  if (!std::isfinite(options.patch_size))
    return bad_input("", 0, "--patch-size must be a finite number");
  auto pieces = convex_pieces(scene, triage);
  if (!pieces) return pieces.error();
  const double L = options.patch_size < 0 ? default_patch_size(scene) : options.patch_size;
  auto r = mesh_pieces(pieces->patches, L, pieces->stats);
  r.findings = std::move(pieces->findings);
  return r;
}

}  // namespace cellrad::meshing
