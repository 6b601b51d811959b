#include "polygon_masks.h"

#include <cellrad/solver/tolerances.h>

#include <algorithm>
#include <numeric>

namespace cellrad::solver::detail {
namespace {

/// f(x, y) = k0 + kx·x + ky·y on a face's plane coordinates.
struct Lin2 {
  double k0 = 0, kx = 0, ky = 0;
  [[nodiscard]] double at(const P2& p) const { return k0 + kx * p.x + ky * p.y; }
  Lin2 operator-() const { return {-k0, -kx, -ky}; }
};
/// f(P) = k0 + k·P on points in space.
struct Lin3 {
  double k0 = 0;
  Vec3 k;
  [[nodiscard]] double at(const Vec3& p) const { return k0 + dot(k, p); }
  Lin3 operator-(const Lin3& o) const { return {k0 - o.k0, k - o.k}; }
  Lin3 operator*(double s) const { return {k0 * s, k * s}; }
};

/// Sutherland-Hodgman: the convex polygon `in` clipped to f >= 0 (P: P2 with Lin2, Vec3 with Lin3).
template <class P, class F>
std::vector<P> clip(const std::vector<P>& in, const F& f) {
  std::vector<P> out;
  const std::size_t n = in.size();
  out.reserve(n + 1);
  for (std::size_t i = 0; i < n; ++i) {
    const P& a = in[i];
    const P& b = in[(i + 1) % n];
    const double fa = f.at(a), fb = f.at(b);
    if (fa >= 0) out.push_back(a);
    if ((fa >= 0) != (fb >= 0)) {
      const double t = fa / (fa - fb);
      if constexpr (std::is_same_v<P, P2>)
        out.push_back({a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)});
      else
        out.push_back(a + (b - a) * t);
    }
  }
  return out;
}

Vec3 unit_axis(int a) { return {a == 0 ? 1.0 : 0.0, a == 1 ? 1.0 : 0.0, a == 2 ? 1.0 : 0.0}; }

/// A face of a cell box: axis a, plane x_a = c, rectangle [ulo, uhi] × [vlo, vhi] in (u, v).
struct Target {
  int a = 0, u = 1, v = 2;
  double c = 0, ulo = 0, uhi = 0, vlo = 0, vhi = 0;
};
Target face_of(const partition::Cell& box, int a, int side) {
  Target t;
  t.a = a;
  t.u = (a + 1) % 3;
  t.v = (a + 2) % 3;
  t.c = side > 0 ? box.hi[a] : box.lo[a];
  t.ulo = box.lo[t.u];
  t.uhi = box.hi[t.u];
  t.vlo = box.lo[t.v];
  t.vhi = box.hi[t.v];
  return t;
}

/// The central projection from s onto face t of the convex polygon `poly`, restricted to the
/// pyramid from s to the face (counter-clockwise; empty if nothing of it is in there). Only
/// points in front of s count (depth w = (P_a − s_a)/(c − s_a) >= kPolygonMaskMinDepth): there
/// the projection is a projective map, so a convex polygon clipped by the pyramid's planes
/// (linear in P) stays convex and maps vertex by vertex.
ConvexPiece project(std::vector<Vec3> poly, const Vec3& s, const Target& t) {
  const double D = t.c - s[t.a];
  if (!(std::abs(D) > 0)) return {};  // s in the face's plane: no direction from s crosses it
  const Lin3 w{-s[t.a] / D, unit_axis(t.a) * (1 / D)};
  const Lin3 U{-s[t.u], unit_axis(t.u)}, V{-s[t.v], unit_axis(t.v)};
  for (const Lin3& f : {w - Lin3{tol::kPolygonMaskMinDepth, {0, 0, 0}}, U - w * (t.ulo - s[t.u]),
                        w * (t.uhi - s[t.u]) - U, V - w * (t.vlo - s[t.v]), w * (t.vhi - s[t.v]) - V}) {
    poly = clip(poly, f);
    if (poly.size() < 3) return {};
  }
  ConvexPiece out;
  out.reserve(poly.size());
  for (const Vec3& p : poly) {
    const double ww = w.at(p);
    out.push_back({s[t.u] + U.at(p) / ww, s[t.v] + V.at(p) / ww});
  }
  if (area(out) < 0) std::reverse(out.begin(), out.end());  // the map may mirror the plane
  return out;
}

struct Bounds {
  P2 lo{INFINITY, INFINITY}, hi{-INFINITY, -INFINITY};
  void add(const P2& p) {
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y)};
  }
  [[nodiscard]] bool disjoint(const Bounds& o) const {
    return hi.x < o.lo.x || o.hi.x < lo.x || hi.y < o.lo.y || o.hi.y < lo.y;
  }
};
Bounds bounds(const ConvexPiece& p) {
  Bounds b;
  for (const auto& q : p) b.add(q);
  return b;
}

/// The patches of cell r of s as a scene (ids from 0): positions, normals, areas, input faces
/// and corners, what an OccluderSet reads.
partition::FrozenScene cell_scene(const partition::FrozenScene& s, const partition::Cell& r) {
  partition::FrozenScene c;
  c.source = s.source;
  c.origin = s.origin;
  c.diagonal = s.diagonal;
  c.bands = s.bands;
  auto part = [&](const std::vector<double>& v) { return std::vector<double>(v.begin() + r.begin, v.begin() + r.end); };
  c.cx = part(s.cx);
  c.cy = part(s.cy);
  c.cz = part(s.cz);
  c.nx = part(s.nx);
  c.ny = part(s.ny);
  c.nz = part(s.nz);
  c.area = part(s.area);
  // source_face is optional in a FrozenScene (freeze fills it; ShaftBvh::build_faces falls back to
  // patches without it): copy it only when it is there.
  if (s.source_face.size() == s.size()) c.source_face.assign(s.source_face.begin() + r.begin, s.source_face.begin() + r.end);
  const auto c0 = s.corner_offset[r.begin], c1 = s.corner_offset[r.end];
  for (auto i = r.begin; i <= r.end; ++i) c.corner_offset.push_back(s.corner_offset[i] - c0);
  c.vx.assign(s.vx.begin() + c0, s.vx.begin() + c1);
  c.vy.assign(s.vy.begin() + c0, s.vy.begin() + c1);
  c.vz.assign(s.vz.begin() + c0, s.vz.begin() + c1);
  c.cells.push_back({0, r.size(), r.lo, r.hi});
  return c;
}

}  // namespace

double area(const ConvexPiece& p) {
  double a = 0;
  for (std::size_t i = 0, n = p.size(); i < n; ++i) {
    const P2 &u = p[i], &v = p[(i + 1) % n];
    a += u.x * v.y - v.x * u.y;
  }
  return 0.5 * a;
}

void drop_short_edges(ConvexPiece& p, double short_edge) {
  const double s2 = short_edge * short_edge;
  auto close = [s2](const P2& a, const P2& b) { return (a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) < s2; };
  std::size_t k = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (k == 0 || !close(p[i], p[k - 1])) p[k++] = p[i];
  while (k >= 2 && close(p[k - 1], p[0])) --k;
  p.resize(k < 3 ? 0 : k);
}

/// a is cut by each of sh's edge lines in turn, the outer side kept (sh has no short edges, so
/// every line is a true edge's: a shadow narrower than short_edge never reaches here).
void subtract(const ConvexPiece& a, const ConvexPiece& sh, double min_area, std::vector<ConvexPiece>& out) {
  // Fast paths, without clipping: an edge line of sh with all of a on its outer side (a misses
  // the shadow: kept whole), or all of a inside every edge line (a is in the shadow: dropped).
  bool covered = true;
  for (std::size_t i = 0, m = sh.size(); i < m; ++i) {
    const P2 &p = sh[i], &q = sh[(i + 1) % m];
    const double dx = q.x - p.x, dy = q.y - p.y;
    bool all_out = true;
    for (const P2& v : a) {
      const double f = dx * (v.y - p.y) - dy * (v.x - p.x);
      all_out = all_out && f <= 0;
      covered = covered && f >= 0;
    }
    if (all_out) {
      out.push_back(a);
      return;
    }
  }
  if (covered || sh.size() < 3) return;
  ConvexPiece rest = a;
  for (std::size_t i = 0, m = sh.size(); i < m; ++i) {
    const P2 &p = sh[i], &q = sh[(i + 1) % m];
    const Lin2 inside{(q.y - p.y) * p.x - (q.x - p.x) * p.y, -(q.y - p.y), q.x - p.x};  // left of p -> q
    ConvexPiece outside = clip(rest, -inside);
    if (area(outside) > min_area) out.push_back(std::move(outside));
    rest = clip(rest, inside);
    if (rest.size() < 3) return;
  }
}

bool contains(const ConvexPiece& p, const P2& q, double e) {
  for (std::size_t i = 0, m = p.size(); i < m; ++i) {
    const P2 &a = p[i], &b = p[(i + 1) % m];
    const double dx = b.x - a.x, dy = b.y - a.y;
    const double c = dx * (q.y - a.y) - dy * (q.x - a.x);  // |c| / len: distance to the edge's line
    if (c < 0 && c * c > e * e * (dx * dx + dy * dy)) return false;
  }
  return p.size() >= 3;
}

PolygonMasks::PolygonMasks(const CellContext& ctx, std::size_t max_vertices)
    : ctx_(ctx), edge_eps_(tol::kPolygonMaskEdgeRel * ctx.s.diagonal),
      short_edge_(tol::kPolygonMaskShortEdgeRel * ctx.s.diagonal), max_vertices_(max_vertices) {}

Expected<PolygonMasks> PolygonMasks::make(const CellContext& ctx, std::size_t max_vertices) {
  PolygonMasks m(ctx, max_vertices);
  const auto& s = ctx.s;
  m.order_.resize(s.cells.size());
  m.occ_.reserve(s.cells.size());
  std::vector<std::uint32_t> subset;
  std::vector<double> area;
  for (std::size_t l = 0; l < s.cells.size(); ++l) {
    const auto& r = s.cells[l];
    if (r.size() == 0) {
      m.occ_.emplace_back();
      continue;
    }
    // The cell's own patches only, as a scene of their own (the set's face search walks the
    // whole scene it is given): a face's part in this cell, clipped at the cell planes, becomes
    // one polygon when its patches tile their hull (the set's area check), as a whole face does.
    const partition::FrozenScene cell = cell_scene(s, r);
    subset.resize(r.size());
    std::iota(subset.begin(), subset.end(), 0u);
    auto bvh = ShaftBvh::build(cell, subset);
    if (!bvh) return bvh.error();
    auto occ = OccluderSet::build(cell, bvh.value(), subset);
    if (!occ) return occ.error();
    const OccluderSet& o = m.occ_.emplace_back(std::move(occ.value()));
    area.resize(o.size());
    for (std::uint32_t k = 0; k < o.size(); ++k) {
      const PolygonView q = o.polygon(k);
      Vec3 n;  // Newell: twice the vector area
      for (std::size_t c = 0; c < q.count; ++c) {
        const std::size_t d = c + 1 == q.count ? 0 : c + 1;
        n += cross(Vec3{q.x[c], q.y[c], q.z[c]}, Vec3{q.x[d], q.y[d], q.z[d]});
      }
      area[k] = length(n);
    }
    auto& ord = m.order_[l];
    ord.resize(o.size());
    std::iota(ord.begin(), ord.end(), 0u);
    // Largest first: a wall empties a region soonest, and the rest are then skipped.
    std::stable_sort(ord.begin(), ord.end(), [&](std::uint32_t i, std::uint32_t j) { return area[i] > area[j]; });
  }
  return m;
}

bool PolygonMasks::open(const std::vector<FaceRegion>& in, int axis, int side, const Vec3& p) const {
  const double e = edge_eps_;
  for (const auto& f : in) {
    if (f.axis != axis || f.side != side) continue;
    const P2 q{p[(axis + 1) % 3], p[(axis + 2) % 3]};
    if (q.x < f.lo.x - e || q.x > f.hi.x + e || q.y < f.lo.y - e || q.y > f.hi.y + e) return false;
    // Tie rule: a ray through the region's boundary, to within e, is open. In a building on a
    // grid, a receiver mirrored about a door's plane sends its ray exactly through the jamb's
    // edge, where the standard solver's ray passes (the reveal halves of the two cells meet there).
    for (const auto& piece : f.pieces)
      if (contains(piece, q, e)) return true;
    return false;
  }
  return false;  // no light came in through that face
}

PolygonMasks::Exits PolygonMasks::exits(std::uint32_t l, const ShooterGeometry& g, const std::vector<FaceRegion>* in,
                                        SolveStats& stats) const {
  const auto& sc = ctx_.s;
  const auto& box = sc.cells[l];
  const Vec3 s = g.origin;
  Exits out;
  std::vector<Vec3> poly;
  out.left_scene = !for_each_exit_face(sc, l, g.home, [&](int a, int side, std::uint32_t next) {
      const Target t = face_of(box, a, side);
      const double min_area = tol::kPolygonMaskSliverRel * (t.uhi - t.ulo) * (t.vhi - t.vlo);
      std::vector<ConvexPiece> reg;
      if (!in) {  // the shooter's cell: the face, in front of the shooter
        const Vec3 n = g.normal;
        auto k = clip(ConvexPiece{{t.ulo, t.vlo}, {t.uhi, t.vlo}, {t.uhi, t.vhi}, {t.ulo, t.vhi}},
                      Lin2{n[t.a] * (t.c - s[t.a]) - n[t.u] * s[t.u] - n[t.v] * s[t.v], n[t.u], n[t.v]});
        if (area(k) > min_area) reg.push_back(std::move(k));
      } else {  // what came in, carried on to this face
        for (const auto& f : *in) {
          const double c = f.side > 0 ? box.hi[f.axis] : box.lo[f.axis];
          const int fu = (f.axis + 1) % 3, fv = (f.axis + 2) % 3;
          for (const auto& piece : f.pieces) {
            poly.clear();
            for (const P2& q : piece) poly.push_back(unit_axis(f.axis) * c + unit_axis(fu) * q.x + unit_axis(fv) * q.y);
            auto pr = project(poly, s, t);
            if (area(pr) > min_area) reg.push_back(std::move(pr));
          }
        }
      }
      // Less the shadows of the cell's own occluders, largest first (each piece's bounds kept
      // beside it: most shadows miss most pieces).
      std::vector<Bounds> pb;
      Bounds rb;
      std::size_t vertices = 0;
      for (const auto& p : reg) {
        pb.push_back(bounds(p));
        rb.add(pb.back().lo);
        rb.add(pb.back().hi);
        vertices += p.size();
      }
      std::vector<ConvexPiece> rest, cut;
      std::vector<Bounds> rest_b;
      const OccluderSet& occ = occ_[l];
      for (const std::uint32_t i : order_[l]) {
        if (reg.empty()) break;
        if (vertices > max_vertices_) {
          ++stats.mask_regions_capped;
          break;
        }
        poly.clear();
        bool some_front = false, all_front = true;
        Bounds cb;  // of the corners' projections, when all are in front: the shadow lies in it
        const PolygonView q = occ.polygon(i);
        for (std::size_t c = 0; c < q.count; ++c) {
          const Vec3 p{q.x[c], q.y[c], q.z[c]};
          poly.push_back(p);
          const double w = (p[t.a] - s[t.a]) / (t.c - s[t.a]);
          some_front = some_front || w > 0;
          all_front = all_front && w > 0;
          if (w > 0) cb.add({s[t.u] + (p[t.u] - s[t.u]) / w, s[t.v] + (p[t.v] - s[t.v]) / w});
        }
        if (!some_front) continue;                   // wholly behind the shooter point
        if (all_front && cb.disjoint(rb)) continue;  // its shadow misses the region
        ConvexPiece sh = project(poly, s, t);
        drop_short_edges(sh, short_edge_);
        if (!(area(sh) > min_area)) continue;  // none, or narrower than short_edge_ across
        const Bounds sb = bounds(sh);
        if (sb.disjoint(rb)) continue;
        rest.clear();
        rest_b.clear();
        for (std::size_t k = 0; k < reg.size(); ++k) {
          if (pb[k].disjoint(sb)) {
            rest.push_back(std::move(reg[k]));
            rest_b.push_back(pb[k]);
            continue;
          }
          cut.clear();
          subtract(reg[k], sh, min_area, cut);
          for (auto& c : cut) {
            rest_b.push_back(bounds(c));
            rest.push_back(std::move(c));
          }
        }
        std::swap(reg, rest);
        std::swap(pb, rest_b);
        rb = Bounds{};
        vertices = 0;
        for (std::size_t k = 0; k < reg.size(); ++k) {
          rb.add(pb[k].lo);
          rb.add(pb[k].hi);
          vertices += reg[k].size();
        }
      }
      // Near-duplicate vertices of the cuts merged: every edge a true one for open's tests.
      std::erase_if(reg, [&](ConvexPiece& p) {
        drop_short_edges(p, short_edge_);
        return p.empty();
      });
      if (reg.empty()) return;
      FaceRegion fr{a, -side, std::move(reg), rb.lo, rb.hi};
      const auto n = static_cast<std::uint64_t>(fr.vertices());
      ++stats.mask_regions;
      stats.mask_region_vertices += n;
      stats.mask_region_vertices_max = std::max(stats.mask_region_vertices_max, n);
      out.forward.emplace_back(next, std::move(fr));
    });
  return out;
}

}  // namespace cellrad::solver::detail
