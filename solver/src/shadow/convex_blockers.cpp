// Convex blockers (exact shadows, round 6): the back facets of a closed convex solid add nothing
// to its shadow, so the clip leaves them out.
#include "shadow_tolerances.h"

#include <cellrad/solver/shaft.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

namespace cellrad::solver {

namespace st = shadow_tol;

namespace {

using Key = std::array<double, 6>;  // a directed edge: its start corner, then its end corner
struct Edge {
  Key k;
  std::uint32_t poly;
};
bool key_less(const Edge& a, const Edge& b) { return a.k < b.k; }

double max_abs(const Vec3& p) { return std::max({std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)}); }

/// The unit normal of a planar polygon as Σ (v_k − v_0) × (v_{k+1} − v_0), normalised. For a
/// polygon in a plane of one constant coordinate the other two components are exactly 0 (every
/// difference has that coordinate 0) and the kept one is exactly ±1 (sqrt(a²) = |a|).
Vec3 unit_normal(std::span<const Vec3> c) {
  Vec3 N;
  for (std::size_t k = 1; k + 1 < c.size(); ++k) N += cross(c[k] - c[0], c[k + 1] - c[0]);
  const double l = length(N);
  return l > 0 ? N / l : Vec3{};
}

bool is_axis(const Vec3& n) { return (n.x == 0) + (n.y == 0) + (n.z == 0) == 2; }

/// The rounding bound of dot(n, y) − d for unit n and points of coordinates up to `size`:
/// 0 for an axis normal (±y_a − d is one subtraction: its sign and its zero are exact).
double side_tau(bool axis, double size, double d) {
  return axis ? 0.0 : st::kDotRoundingRel * (3 * size + std::fabs(d));
}

void corners_of(const PolygonView& q, std::vector<Vec3>& out) {
  out.clear();
  for (std::size_t c = 0; c < q.count; ++c) out.push_back({q.x[c], q.y[c], q.z[c]});
}

/// A face polygon's corners without its T-junctions: the partition puts a patch corner that lies
/// on the face's edge into the face's outline (rounded to doubles), and the face across the edge
/// has other such points or none, so the edges would not match. A corner within
/// kBlockerJunctionRel of the polygon's size from the segment between its neighbours, strictly
/// between them, is not a corner of the solid: the edges are matched, the rims chained and K's
/// edges taken on what is left. The polygon itself (the clip's) keeps every point; it differs
/// from the facet with these corners by slivers of that width, which is what the facets' own
/// side decisions resolve (side_tau), and every point of it still goes through the convexity
/// check (add_facet).
void solid_corners_of(const PolygonView& q, std::vector<Vec3>& out) {
  corners_of(q, out);
  double size = 0;
  for (const Vec3& p : out) size = std::max(size, max_abs(p));
  const double tol = st::kBlockerJunctionRel * size;
  for (bool again = true; again && out.size() > 3;) {
    again = false;
    for (std::size_t k = 0; k < out.size() && out.size() > 3; ++k) {
      const Vec3 a = out[k == 0 ? out.size() - 1 : k - 1], v = out[k], b = out[k + 1 == out.size() ? 0 : k + 1];
      const Vec3 u = b - a, w = v - a;
      const double uu = dot(u, u), t = dot(w, u);
      if (t > 0 && t < uu && length(cross(u, w)) <= tol * std::sqrt(uu)) {
        out.erase(out.begin() + static_cast<std::ptrdiff_t>(k));
        again = true;
      }
    }
  }
}

/// The polygons linked by matched edges: every directed edge of the solid corners (sorted),
/// each polygon's group root, the groups (empty for a group with a doubled edge) and each
/// group's rim edges (CSR by root, in edge order).
struct EdgeGroups {
  std::vector<Edge> edges;
  std::vector<std::uint32_t> root;                  // per polygon
  std::vector<std::vector<std::uint32_t>> groups;   // by root
  std::vector<std::uint32_t> rim_begin, rim_edges;  // root r: edges[rim_edges[rim_begin[r] .. rim_begin[r + 1])]
};

template <class PolygonOf>
EdgeGroups match_edges(std::uint32_t P, PolygonOf&& polygon) {
  EdgeGroups eg;
  auto& edges = eg.edges;
  std::vector<Vec3> c;
  for (std::uint32_t o = 0; o < P; ++o) {
    solid_corners_of(polygon(o), c);
    for (std::size_t k = 0; k < c.size(); ++k) {
      const Vec3 a = c[k], b = c[k + 1 == c.size() ? 0 : k + 1];
      edges.push_back({{a.x, a.y, a.z, b.x, b.y, b.z}, o});
    }
  }
  std::sort(edges.begin(), edges.end(), key_less);
  std::vector<std::uint32_t> parent(P);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](std::uint32_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  std::vector<std::uint8_t> bad(P, 0), rim(edges.size(), 0);
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const Key& k = edges[e].k;
    const auto same = std::equal_range(edges.begin(), edges.end(), edges[e], key_less);
    const Edge rev{{k[3], k[4], k[5], k[0], k[1], k[2]}, 0};
    const auto back = std::equal_range(edges.begin(), edges.end(), rev, key_less);
    if (same.second - same.first != 1 || back.second - back.first > 1 ||
        (back.first != back.second && back.first->poly == edges[e].poly)) {
      bad[edges[e].poly] = 1;  // a doubled edge (coincident faces, inconsistent orientation)
    } else if (back.first == back.second) {
      rim[e] = 1;
    } else {
      parent[find(edges[e].poly)] = find(back.first->poly);
    }
  }
  eg.root.resize(P);
  for (std::uint32_t o = 0; o < P; ++o) eg.root[o] = find(o);
  eg.groups.resize(P);
  for (std::uint32_t o = 0; o < P; ++o) eg.groups[eg.root[o]].push_back(o);
  for (std::uint32_t o = 0; o < P; ++o)
    if (bad[o]) eg.groups[eg.root[o]].clear();
  // Gathered in one pass: scanning all edges once per group would be O(groups × edges) (32 000
  // separate boxes: 24 s).
  eg.rim_begin.assign(std::size_t{P} + 1, 0);
  for (std::size_t e = 0; e < edges.size(); ++e)
    if (rim[e]) ++eg.rim_begin[eg.root[edges[e].poly] + 1];
  for (std::uint32_t o = 0; o < P; ++o) eg.rim_begin[o + 1] += eg.rim_begin[o];
  eg.rim_edges.resize(eg.rim_begin[P]);
  std::vector<std::uint32_t> at(eg.rim_begin.begin(), eg.rim_begin.end() - 1);
  for (std::size_t e = 0; e < edges.size(); ++e)
    if (rim[e]) eg.rim_edges[at[eg.root[edges[e].poly]]++] = static_cast<std::uint32_t>(e);
  return eg;
}

/// The rim's loops, in the order of their first edge: from each unused edge, follow the edge
/// leaving its end (exactly one may) back to the start. False when two leave one corner, none
/// does, or a loop has fewer than 3 corners.
bool rim_loops(const std::vector<std::pair<Vec3, Vec3>>& rims, std::vector<std::vector<Vec3>>& loops) {
  loops.clear();
  std::vector<std::uint8_t> used(rims.size(), 0);
  for (std::size_t r0 = 0; r0 < rims.size(); ++r0) {
    if (used[r0]) continue;
    std::vector<Vec3> loop;
    std::size_t r = r0;
    while (!used[r]) {
      used[r] = 1;
      loop.push_back(rims[r].first);
      std::size_t next = rims.size();
      for (std::size_t q = 0; q < rims.size(); ++q) {
        const Vec3& a = rims[q].first;
        const Vec3& b = rims[r].second;
        if (a.x == b.x && a.y == b.y && a.z == b.z) {
          if (next != rims.size()) return false;  // two rim edges leave one corner
          next = q;
        }
      }
      if (next == rims.size()) return false;
      r = next;
    }
    if (r != r0 || loop.size() < 3) return false;
    loops.push_back(std::move(loop));
  }
  return true;
}

/// Appends to fs the facet through `fc` (outward orientation) and, for a missing one, its in-plane
/// edge planes to es; false when it is not planar, some corner of the group (pts, coordinates up
/// to sz) lies in front of it, or a missing facet's loop is not convex.
template <class Facet, class Plane>
bool add_facet(std::span<const Vec3> fc, bool present, std::span<const Vec3> pts, double sz, std::vector<Facet>& fs,
               std::vector<Plane>& es) {
  const Vec3 n = unit_normal(fc);
  if (!(length(n) > 0)) return false;
  Facet f;
  f.n = n;
  f.d = dot(n, fc[0]);
  f.present = present;
  const double tau = side_tau(is_axis(n), sz, f.d);
  for (const Vec3& p : pts)
    if (dot(n, p) - f.d > tau) return false;
  for (const Vec3& p : fc)
    if (dot(n, p) - f.d < -tau) return false;
  if (!present) {  // its in-plane edge planes, pointing out of it; the loop must be convex
    f.edge_begin = static_cast<std::uint32_t>(es.size());
    for (std::size_t k = 0; k < fc.size(); ++k) {
      const Vec3 a = fc[k], b = fc[k + 1 == fc.size() ? 0 : k + 1];
      const Vec3 m0 = cross(b - a, n);
      const double l = length(m0);
      if (!(l > 0)) return false;
      Plane ep{m0 / l, 0, 0};
      ep.d = dot(ep.m, a);
      ep.tau = side_tau(is_axis(ep.m), sz, ep.d);
      for (const Vec3& p : fc)
        if (dot(ep.m, p) - ep.d > ep.tau) return false;
      es.push_back(ep);
    }
    f.edge_end = static_cast<std::uint32_t>(es.size());
  }
  fs.push_back(f);
  return true;
}

}  // namespace

// Which groups of polygons bound a convex solid. A group is a connected set of polygons in which
// each directed edge occurs once and is matched by its reverse in another polygon of the group,
// or by none (a rim edge); the rim edges must chain into loops (one rim edge leaving each rim
// corner), each a planar convex polygon: a missing facet, traversed in reverse. Then, with the
// missing facets, the group is a closed oriented polyhedral surface; it is kept when every corner
// of the group lies behind or on each facet's plane (to within the plane evaluation's rounding),
// so the surface is locally convex everywhere and bounds the convex solid K = the intersection of
// its facets' inner half-spaces, each polygon one of K's facets.
void OccluderSet::find_blockers() {
  const auto P = static_cast<std::uint32_t>(size());
  blocker_of_.assign(P, -1);
  facet_of_.assign(P, 0);
  blocker_begin_.assign(1, 0);
  facets_.clear();
  edge_planes_.clear();
  facet_normals_.clear();
  corner_begin_.assign(1, 0);
  edge_begin_.assign(1, 0);
  blocker_corners_.clear();
  blocker_edges_.clear();
  const EdgeGroups eg = match_edges(P, [&](std::uint32_t o) { return polygon(o); });
  std::vector<Vec3> c, pts;
  std::vector<std::vector<Vec3>> loops;
  std::vector<BlockerFacet> fs;
  std::vector<EdgePlane> es;
  std::vector<std::pair<Vec3, Vec3>> rims;  // (start, end) of the group's rim edges
  for (const auto& g : eg.groups) {
    // A single polygon bounds no solid; large groups (a whole connected mesh) cost more per point
    // than they save.
    constexpr std::size_t kMaxFacets = 32;
    if (g.size() < 2 || g.size() > kMaxFacets) continue;
    pts.clear();
    for (const std::uint32_t o : g) {
      corners_of(polygon(o), c);
      pts.insert(pts.end(), c.begin(), c.end());
    }
    double sz = 0;
    for (const Vec3& p : pts) sz = std::max(sz, max_abs(p));
    const std::uint32_t root = eg.root[g[0]];
    rims.clear();
    for (std::uint32_t r = eg.rim_begin[root]; r < eg.rim_begin[root + 1]; ++r) {
      const Key& k = eg.edges[eg.rim_edges[r]].k;
      rims.push_back({{k[0], k[1], k[2]}, {k[3], k[4], k[5]}});
    }
    fs.clear();
    es.clear();
    bool ok = true;
    for (const std::uint32_t o : g) {
      corners_of(polygon(o), c);
      ok = ok && add_facet(std::span<const Vec3>(c), true, pts, sz, fs, es);
    }
    ok = ok && rim_loops(rims, loops);
    for (auto& loop : loops) {
      std::reverse(loop.begin(), loop.end());
      ok = ok && add_facet(std::span<const Vec3>(loop), false, pts, sz, fs, es);
    }
    if (ok) add_blocker(g, fs, es, pts, rims);
  }
  if (blockers() == 0) blocker_of_.clear();
}

void OccluderSet::add_blocker(std::span<const std::uint32_t> g, std::span<const BlockerFacet> fs,
                              std::span<const EdgePlane> es, std::span<const Vec3> pts,
                              std::span<const std::pair<Vec3, Vec3>> rims) {
  const auto b = static_cast<std::int32_t>(blocker_begin_.size() - 1);
  const auto f0 = static_cast<std::uint32_t>(facets_.size());
  const auto e0 = static_cast<std::uint32_t>(edge_planes_.size());
  for (std::size_t k = 0; k < g.size(); ++k) {
    blocker_of_[g[k]] = b;
    facet_of_[g[k]] = f0 + static_cast<std::uint32_t>(k);
  }
  for (BlockerFacet f : fs) {
    f.edge_begin += e0;
    f.edge_end += e0;
    facets_.push_back(f);
  }
  edge_planes_.insert(edge_planes_.end(), es.begin(), es.end());
  blocker_begin_.push_back(static_cast<std::uint32_t>(facets_.size()));
  for (const BlockerFacet& f : fs) facet_normals_.push_back(f.n);
  // Its corners once each, and its edges once each (a shared edge has one direction a < b).
  const auto cb = blocker_corners_.size();
  auto index_of = [&](const Vec3& p) {
    for (std::size_t q = cb; q < blocker_corners_.size(); ++q)
      if (blocker_corners_[q].x == p.x && blocker_corners_[q].y == p.y && blocker_corners_[q].z == p.z)
        return static_cast<std::uint32_t>(q - cb);
    blocker_corners_.push_back(p);
    return static_cast<std::uint32_t>(blocker_corners_.size() - 1 - cb);
  };
  std::vector<Vec3> c;
  for (const std::uint32_t o : g) {
    solid_corners_of(polygon(o), c);
    for (std::size_t k = 0; k < c.size(); ++k) {
      const Vec3 a = c[k], e = c[k + 1 == c.size() ? 0 : k + 1];
      const std::array<double, 3> ka{a.x, a.y, a.z}, ke{e.x, e.y, e.z};
      const bool on_rim = std::any_of(rims.begin(), rims.end(), [&](const auto& r) {
        return r.first.x == a.x && r.first.y == a.y && r.first.z == a.z && r.second.x == e.x && r.second.y == e.y &&
               r.second.z == e.z;
      });
      if (on_rim || ka < ke) blocker_edges_.push_back({index_of(a), index_of(e)});
    }
  }
  // The T-junctions too: the blocker's planes are checked on every point of its polygons.
  for (const Vec3& p : pts) index_of(p);
  corner_begin_.push_back(static_cast<std::uint32_t>(blocker_corners_.size()));
  edge_begin_.push_back(static_cast<std::uint32_t>(blocker_edges_.size()));
}

// Why a back facet G of the blocker K (x strictly behind G's plane) may be left out of x's clip.
// Let s be a point of the shooter S whose segment [x, s] meets G; G ⊂ K. Let x lie outside K
// (strictly in front of one facet's plane) and p0 be the first point of K on [x, s]; p0 ≠ x. The
// facets' plane functions h_F(y) = dot(n_F, y) − d_F are affine along the segment; those with
// h_F(x) <= 0 stay <= 0 up to p0 (they are <= 0 at p0 too, as p0 ∈ K), so before p0 some facet
// with h_F(x) > 0 is violated, and by continuity one such F has h_F(p0) = 0: p0 lies on F (K's
// section by F's plane is F). If F is present, [x, s] meets F: s is in F's shadow. If F is
// missing and S lies nowhere behind F's plane (h_F(s) >= 0), then h_F, positive at x, zero at
// p0, >= 0 at s, is affine: p0 = s, so [x, s] meets K at s alone; but [x, s] meets G, and just
// before a point of G's relative interior the segment is strictly behind G's plane, inside K — so
// s is a point whose segment meets G only on G's boundary, a set of s of zero area. Otherwise F
// is missing with x strictly in front of it: then the facet is not dropped. So, up to a set of
// zero area, G's shadow lies in the union of the present facets' shadows with x in front, and the
// facets that reach the clip include every present facet that can hide part of S from x (the
// candidate filters are conservative: a facet they drop has a shadow of zero area). Every
// decision is taken beyond its rounding bound (side_tau: h_F(x) > tau for "in front", < −tau for
// "behind", h_F(s) >= tau for S's corners, hence for S, by convexity), so it holds for the stored
// planes; the polygons lie on them and behind each other's to within that rounding, which is
// also all that the clip's own snapping bands resolve.
bool OccluderSet::blocker_usable(std::int32_t b, const Vec3& x, const PolygonView& S) const {
  bool outside = false;
  double ss = max_abs(x);
  for (std::size_t k = 0; k < S.count; ++k) ss = std::max(ss, max_abs({S.x[k], S.y[k], S.z[k]}));
  const auto bu = static_cast<std::size_t>(b);
  for (std::uint32_t i = blocker_begin_[bu]; i < blocker_begin_[bu + 1]; ++i) {
    const BlockerFacet& f = facets_[i];
    const double tau = side_tau(is_axis(f.n), ss, f.d);
    const double h = dot(f.n, x) - f.d;
    if (h > tau) outside = true;
    if (f.present || h <= -tau) continue;  // x not strictly in front (on the plane: axis planes, exactly)
    // A missing facet x may be in front of: only harmless if S lies nowhere behind its plane.
    for (std::size_t k = 0; k < S.count; ++k)
      if (dot(f.n, Vec3{S.x[k], S.y[k], S.z[k]}) - f.d < tau) return false;
  }
  return outside;
}

// Why blocker_hides may settle x as covered. The set U of the points s whose segment [x, s] meets
// the interior of K is convex: s1 = x + t1 (k1 − x), s2 = x + t2 (k2 − x) with k1, k2 in int K and
// t1, t2 >= 1 give λ s1 + (1 − λ) s2 = x + T (k − x), T = λ t1 + (1 − λ) t2 >= 1, k a convex
// combination of k1 and k2 (in int K). The test finds, for each corner of S, a point of its
// segment more than the margin (far above the rounding of the evaluation) inside every facet's
// plane, so the corners lie in U, and S, their convex hull, too. For s in S, the first point p0
// of K on [x, s] lies on a facet F with x strictly in front (blocker_usable's proof) and p0 comes
// before a point of int K, so p0 ≠ s; F missing would need S nowhere behind F, and then p0 = s
// (ibid.): F is present, and [x, s] meets it. So no point of S is visible from x.
bool OccluderSet::blocker_hides(std::int32_t b, const Vec3& x, const PolygonView& S, double margin_m) const {
  if (!blocker_usable(b, x, S)) return false;
  const auto bu = static_cast<std::size_t>(b);
  const std::uint32_t f0 = blocker_begin_[bu], f1 = blocker_begin_[bu + 1];
  for (std::size_t k = 0; k < S.count; ++k) {
    const Vec3 s{S.x[k], S.y[k], S.z[k]};
    double t_in = 0, t_out = 1;
    for (std::uint32_t i = f0; i < f1; ++i) {
      const BlockerFacet& f = facets_[i];
      const double h0 = dot(f.n, x) - f.d, h1 = dot(f.n, s) - f.d;
      if (h0 > 0 && h1 >= 0) return false;  // the segment stays in front of this facet
      if (h0 > 0) t_in = std::max(t_in, h0 / (h0 - h1));
      else if (h1 > 0) t_out = std::min(t_out, h0 / (h0 - h1));
    }
    if (!(t_in < t_out)) return false;
    const double t = 0.5 * (t_in + t_out);
    const Vec3 p = x + (s - x) * t;
    for (std::uint32_t i = f0; i < f1; ++i)
      if (!(dot(facets_[i].n, p) - facets_[i].d < -margin_m)) return false;
  }
  return true;
}

void OccluderSet::drop_back_facets(const Vec3& x, const PolygonView& S, std::vector<std::uint32_t>& ids,
                                   std::vector<PolygonView>& polys) const {
  if (blocker_of_.empty()) return;
  // Each blocker's decision once per call (a point meets few blockers).
  constexpr std::size_t kCache = 8;
  std::int32_t seen[kCache];
  bool usable[kCache];
  std::size_t nseen = 0;
  std::size_t w = 0;
  for (std::size_t k = 0; k < ids.size(); ++k) {
    const std::uint32_t o = ids[k];
    const std::int32_t b = blocker_of_[o];
    bool drop = false;
    if (b >= 0) {
      const BlockerFacet& f = facets_[facet_of_[o]];
      const double h = dot(f.n, x) - f.d;
      const double tau = side_tau(is_axis(f.n), max_abs(x), f.d);
      if (h < -tau) {
        std::size_t q = 0;
        while (q < nseen && seen[q] != b) ++q;
        if (q < nseen) {
          drop = usable[q];
        } else {
          drop = blocker_usable(b, x, S);
          if (nseen < kCache) {
            seen[nseen] = b;
            usable[nseen++] = drop;
          }
        }
      }
    }
    if (!drop) {
      ids[w] = ids[k];
      polys[w] = polys[k];
      ++w;
    }
  }
  ids.resize(w);
  polys.resize(w);
}

}  // namespace cellrad::solver
