// Shaft culling over a flat BVH of the frozen patches' boxes.
#include "shadow_tolerances.h"

#include <cellrad/solver/shaft.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <numeric>
#include <span>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace cellrad::solver {
namespace {

namespace st = shadow_tol;

std::vector<Vec3> corners_of(const PolygonView& p) {  // shaft construction per pair, not per point
  std::vector<Vec3> v(p.count);
  for (std::size_t k = 0; k < p.count; ++k) v[k] = {p.x[k], p.y[k], p.z[k]};
  return v;
}

Vec3 newell(std::span<const Vec3> v) {
  Vec3 N;
  for (std::size_t k = 1; k + 1 < v.size(); ++k) N += cross(v[k] - v[0], v[k + 1] - v[0]);
  return N;
}

/// Keeps the plane u·x = c + t of a shaft when every point's t = u·x − c lies in [lo, hi] on one
/// side of it (within the slack), moved out to the farthest point, so that every point is inside
/// and a box rejected by more than the slack is that far from the hull.
void add_supporting_plane(Shaft& s, const Vec3& u, double c, double lo, double hi) {
  if (lo >= -s.slack_m) {
    s.normal.push_back(u);
    s.offset.push_back(c + lo);
    s.strict.push_back(0);
  } else if (hi <= s.slack_m) {
    s.normal.push_back(u * -1.0);
    s.offset.push_back(-c - hi);
    s.strict.push_back(0);
  }
}

/// The box of `a` ∪ `b` and its slack; then the supporting planes of conv(a ∪ b) among the
/// planes through an edge of one set and a corner of the other, and through each polygon itself
/// (these are all the hull's face planes for two convex polygons, or a point and a polygon).
Shaft hull_shaft(std::span<const Vec3> a, bool a_is_polygon, std::span<const Vec3> b) {
  Shaft s;
  s.lo = s.hi = b[0];
  auto grow = [&](const Vec3& p) {
    s.lo = {std::min(s.lo.x, p.x), std::min(s.lo.y, p.y), std::min(s.lo.z, p.z)};
    s.hi = {std::max(s.hi.x, p.x), std::max(s.hi.y, p.y), std::max(s.hi.z, p.z)};
  };
  for (const Vec3& p : a) grow(p);
  for (const Vec3& p : b) grow(p);
  s.slack_m = st::kShaftSlackRel * (length(s.hi - s.lo) + std::max(length(s.lo), length(s.hi)));
  s.strict_slack_m = s.slack_m;

  auto consider = [&](const Vec3& p0, const Vec3& p1, const Vec3& p2) {
    const Vec3 e1 = p1 - p0, e2 = p2 - p0;
    const Vec3 m = cross(e1, e2);
    const double l = length(m);
    if (!(l > st::kEdgeSine * length(e1) * length(e2))) return;
    const Vec3 u = m / l;
    const double c = dot(u, p0);
    double lo = 0, hi = 0;
    for (auto set : {a, b})
      for (const Vec3& p : set) {
        const double v = dot(u, p) - c;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    add_supporting_plane(s, u, c, lo, hi);
  };
  auto edges_with = [&](std::span<const Vec3> poly, std::span<const Vec3> pts) {
    for (std::size_t k = 0; k < poly.size(); ++k)
      for (const Vec3& p : pts) consider(poly[k], poly[k + 1 == poly.size() ? 0 : k + 1], p);
  };
  edges_with(b, a);
  if (a_is_polygon) {
    edges_with(a, b);
    consider(a[0], a[1], a[2]);
  }
  consider(b[0], b[1], b[2]);
  return s;
}

void add_front(Shaft& s, const Vec3& n, const Vec3& p) {
  s.normal.push_back(n);
  s.offset.push_back(dot(n, p));
  s.strict.push_back(1);
}

bool patch_box(const partition::FrozenScene& sc, std::size_t i, Vec3& lo, Vec3& hi) {
  const std::uint32_t b = sc.corner_offset[i], e = sc.corner_offset[i + 1];
  if (e <= b) return false;
  lo = hi = sc.corner(b);
  for (std::uint32_t c = b + 1; c < e; ++c) {
    const Vec3 p = sc.corner(c);
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  return is_finite(lo) && is_finite(hi);
}

}  // namespace

void point_shaft(const Vec3& x, const Vec3& n, const PolygonView& P, Shaft& s) {
  s.normal.clear();
  s.offset.clear();
  s.strict.clear();
  s.lo = s.hi = x;
  Vec3 c, N;
  for (std::size_t k = 0; k < P.count; ++k) {
    const Vec3 p{P.x[k], P.y[k], P.z[k]};
    s.lo = {std::min(s.lo.x, p.x), std::min(s.lo.y, p.y), std::min(s.lo.z, p.z)};
    s.hi = {std::max(s.hi.x, p.x), std::max(s.hi.y, p.y), std::max(s.hi.z, p.z)};
    c += p / static_cast<double>(P.count);
  }
  s.slack_m = st::kShaftSlackRel * (length(s.hi - s.lo) + std::max(length(s.lo), length(s.hi)));
  s.strict_slack_m = s.slack_m;
  if (P.count < 3) return;
  auto corner = [&](std::size_t k) { return Vec3{P.x[k], P.y[k], P.z[k]}; };
  for (std::size_t k = 1; k + 1 < P.count; ++k) N += cross(corner(k) - corner(0), corner(k + 1) - corner(0));
  // A plane is kept only if every corner of P (and x) is inside it within the slack: a face of
  // the pyramid conv({x} ∪ P). When x lies in P's plane none is, and only the box culls.
  auto keep = [&](Vec3 u, double off, const Vec3& inner, char strict) {
    if (dot(u, inner) - off < 0) {
      u = u * -1.0;
      off = -off;
    }
    if (dot(u, x) - off < -s.slack_m) return;
    for (std::size_t k = 0; k < P.count; ++k)
      if (dot(u, corner(k)) - off < -s.slack_m) return;
    s.normal.push_back(u);
    s.offset.push_back(off);
    s.strict.push_back(strict);
  };
  for (std::size_t k = 0; k < P.count; ++k) {
    const Vec3 a = corner(k) - x, e = corner(k + 1 == P.count ? 0 : k + 1) - corner(k);
    const Vec3 m = cross(a, e);
    const double l = length(m);
    if (!(l > st::kEdgeSine * length(a) * length(e))) continue;
    keep(m / l, dot(m / l, x), c, 0);
  }
  const double Nl = length(N);
  if (Nl > 0) keep(N / Nl, dot(N / Nl, corner(0)), x, 1);
  add_front(s, n, x);
}

Shaft point_shaft(const Vec3& x, const Vec3& n, const PolygonView& P) {
  Shaft s;
  point_shaft(x, n, P, s);
  return s;
}

double occluded_point_to_patch(const partition::FrozenScene& scene, const ShaftBvh& bvh, const Vec3& x,
                               const Vec3& n, std::uint32_t receiver, std::uint32_t shooter,
                               PatchShadowScratch& S, ShadowStats* stats) {
  auto view = [&](std::uint32_t i) {
    const std::uint32_t b = scene.corner_offset[i];
    return PolygonView{scene.vx.data() + b, scene.vy.data() + b, scene.vz.data() + b,
                       scene.corner_offset[i + 1] - b};
  };
  const PolygonView P = view(shooter);
  point_shaft(x, n, P, S.shaft);
  bvh.candidates(S.shaft, receiver, shooter, S.candidates);
  S.occluders.clear();
  for (const std::uint32_t i : S.candidates) S.occluders.push_back(view(i));
  return occluded_point_to_polygon(x, n, P, S.occluders, S.shadow, stats);
}

Shaft polygon_shaft(const PolygonView& R, const PolygonView& P) {
  const std::vector<Vec3> a = corners_of(R), b = corners_of(P);
  Shaft s = hull_shaft(a, true, b);
  // The strict planes stand for the tangent planes of R's points: a point's shaft slack is at
  // least kShaftSlackRel times P's box diagonal (its box holds P's), less the rounding of its
  // plane offset n·x against R's n·(corner 0) (16 ε of the coordinates' size).
  Vec3 plo = b[0], phi = b[0], big;
  for (const Vec3& p : b) {
    plo = {std::min(plo.x, p.x), std::min(plo.y, p.y), std::min(plo.z, p.z)};
    phi = {std::max(phi.x, p.x), std::max(phi.y, p.y), std::max(phi.z, p.z)};
  }
  for (const Vec3& p : a) big = {std::max(big.x, std::fabs(p.x)), std::max(big.y, std::fabs(p.y)), std::max(big.z, std::fabs(p.z))};
  s.strict_slack_m = std::max(0.0, st::kShaftSlackRel * length(phi - plo) - st::kDotRoundingRel * length(big));
  // Occluders must be in front of the receiver (every receiver point's tangent plane is R's
  // plane) and in front of the shooter.
  for (const auto* v : {&a, &b}) {
    const Vec3 N = newell(*v);
    const double l = length(N);
    if (l > 0) add_front(s, N / l, (*v)[0]);
  }
  return s;
}

void points_shaft(std::span<const Vec3> x, std::span<const Vec3> n, const PolygonView& P, Shaft& s) {
  s.normal.clear();
  s.offset.clear();
  s.strict.clear();
  auto corner = [&](std::size_t k) { return Vec3{P.x[k], P.y[k], P.z[k]}; };
  auto lower = [](const Vec3& a, const Vec3& b) { return Vec3{std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)}; };
  auto upper = [](const Vec3& a, const Vec3& b) { return Vec3{std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)}; };
  Vec3 plo = corner(0), phi = corner(0);
  for (std::size_t k = 1; k < P.count; ++k) {
    plo = lower(plo, corner(k));
    phi = upper(phi, corner(k));
  }
  // Each point shaft's slack as point_shaft computes it (min/max are exact, so the order of
  // growing the box does not matter): the box slack is their largest, the strict one their least.
  Vec3 xlo = x[0], xhi = x[0];
  double most = 0, least = INFINITY;
  for (const Vec3& p : x) {
    xlo = lower(xlo, p);
    xhi = upper(xhi, p);
    const Vec3 lo = lower(plo, p), hi = upper(phi, p);
    const double e = st::kShaftSlackRel * (length(hi - lo) + std::max(length(lo), length(hi)));
    most = std::max(most, e);
    least = std::min(least, e);
  }
  s.lo = lower(plo, xlo);
  s.hi = upper(phi, xhi);
  s.slack_m = std::max(most, st::kShaftSlackRel * (length(s.hi - s.lo) + std::max(length(s.lo), length(s.hi))));
  s.strict_slack_m = least;
  if (P.count < 3) return;
  // The planes through an edge of P and a corner of the points' box that have P and the box on
  // one side, moved out to the farthest of those corners.
  // Along an axis where the box is flat (the points of one axis-aligned wall) its corners and
  // edges come in identical pairs, which would give identical planes: only one of each is used
  // (the same region, the same candidates; a third of the planes or fewer to test).
  Vec3 box[8];
  int corners = 0, flat = 0;
  for (int a = 0; a < 3; ++a)
    if (xlo[a] == xhi[a]) flat |= 1 << a;
  int corner_id[8];
  for (int c = 0; c < 8; ++c) {
    if (c & flat) continue;
    corner_id[c] = corners;
    box[corners++] = {c & 1 ? xhi.x : xlo.x, c & 2 ? xhi.y : xlo.y, c & 4 ? xhi.z : xlo.z};
  }
  const std::span<const Vec3> used(box, static_cast<std::size_t>(corners));
  auto consider = [&](const Vec3& p0, const Vec3& e, const Vec3& q) {
      const Vec3 m = cross(e, q - p0);
      const double l = length(m);
      if (!(l > st::kEdgeSine * length(e) * length(q - p0))) return;
      const Vec3 u = m / l;
      const double c = dot(u, p0);
      double lo = 0, hi = 0;
      for (std::size_t j = 0; j < P.count; ++j) {
        const double v = dot(u, corner(j)) - c;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
      for (const Vec3& b : used) {
        const double v = dot(u, b) - c;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
      add_supporting_plane(s, u, c, lo, hi);
  };
  for (std::size_t k = 0; k < P.count; ++k) {
    const Vec3 p0 = corner(k), e = corner(k + 1 == P.count ? 0 : k + 1) - p0;
    for (const Vec3& q : used) consider(p0, e, q);
  }
  // And through an edge of the box and a corner of P (the box's 12 edges: corners c and c + 2^a;
  // none along a flat axis, where they have no length).
  for (int c = 0; c < 8; ++c)
    for (int a = 0; a < 3; ++a)
      if (!(c & (1 << a)) && !(c & flat) && !(flat & (1 << a)))
        for (std::size_t k = 0; k < P.count; ++k)
          consider(box[corner_id[c]], box[corner_id[c | (1 << a)]] - box[corner_id[c]], corner(k));
  // P's plane exactly as point_shaft makes it, when every point is in front of it (then each
  // point shaft has this plane, with the same orientation and offset).
  Vec3 N;
  for (std::size_t k = 1; k + 1 < P.count; ++k) N += cross(corner(k) - corner(0), corner(k + 1) - corner(0));
  const double Nl = length(N);
  if (Nl > 0) {
    Vec3 u = N / Nl;
    double off = dot(u, corner(0));
    if (dot(u, x[0]) - off < 0) {
      u = u * -1.0;
      off = -off;
    }
    bool all_front = true;
    for (const Vec3& p : x) all_front = all_front && dot(u, p) - off > 0;
    if (all_front) {
      s.normal.push_back(u);
      s.offset.push_back(off);
      s.strict.push_back(1);
    }
  }
  // The common tangent plane through the lowest point: a box reaching less than the strict slack
  // inside it reaches less than that inside every point's (the same normal, higher offsets).
  bool same = true;
  for (const Vec3& m : n) same = same && m.x == n[0].x && m.y == n[0].y && m.z == n[0].z;
  if (same) {
    double off = INFINITY;
    for (const Vec3& p : x) off = std::min(off, dot(n[0], p));
    s.normal.push_back(n[0]);
    s.offset.push_back(off);
    s.strict.push_back(1);
  }
}

bool box_may_meet_shaft(const Shaft& s, const Vec3& lo, const Vec3& hi) {
  const double e = s.slack_m;
  if (lo.x > s.hi.x + e || lo.y > s.hi.y + e || lo.z > s.hi.z + e) return false;
  if (hi.x < s.lo.x - e || hi.y < s.lo.y - e || hi.z < s.lo.z - e) return false;
  for (std::size_t k = 0; k < s.normal.size(); ++k) {
    const Vec3& m = s.normal[k];
    // The box corner farthest along m.
    const double far = (m.x > 0 ? m.x * hi.x : m.x * lo.x) + (m.y > 0 ? m.y * hi.y : m.y * lo.y) +
                       (m.z > 0 ? m.z * hi.z : m.z * lo.z);
    if (far - s.offset[k] < (s.strict[k] ? s.strict_slack_m : -e)) return false;
  }
  return true;
}

void shaft_candidates_brute(const partition::FrozenScene& scene, const Shaft& shaft, std::uint32_t exclude_a,
                            std::uint32_t exclude_b, std::vector<std::uint32_t>& out) {
  out.clear();
  for (std::size_t i = 0; i < scene.size(); ++i) {
    if (i == exclude_a || i == exclude_b) continue;
    Vec3 lo, hi;
    if (patch_box(scene, i, lo, hi) && box_may_meet_shaft(shaft, lo, hi)) out.push_back(static_cast<std::uint32_t>(i));
  }
}

std::vector<std::uint32_t> possible_occluders(const partition::FrozenScene& scene, double eps_m) {
  const std::size_t N = scene.size();
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  for (std::size_t k = 0; k < scene.px.size(); ++k) {
    const Vec3 p{scene.px[k], scene.py[k], scene.pz[k]};
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  std::vector<std::uint8_t> behind(N, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, N, 64), [&](const auto& rg) {
    for (std::size_t p = rg.begin(); p != rg.end(); ++p) {
      const Vec3 n = scene.normal(p);
      const double d = dot(n, scene.centroid(p));
      // The box's lowest corner along n bounds every point from below.
      const Vec3 low{n.x >= 0 ? lo.x : hi.x, n.y >= 0 ? lo.y : hi.y, n.z >= 0 ? lo.z : hi.z};
      if (dot(n, low) - d >= -eps_m) continue;
      for (std::size_t k = 0; k < scene.px.size(); ++k)
        if (n.x * scene.px[k] + n.y * scene.py[k] + n.z * scene.pz[k] - d < -eps_m) { behind[p] = 1; break; }
    }
  });
  std::vector<std::uint32_t> out;
  for (std::size_t p = 0; p < N; ++p)
    if (behind[p]) out.push_back(static_cast<std::uint32_t>(p));
  return out;
}

Expected<ShaftBvh> ShaftBvh::build(const partition::FrozenScene& scene) {
  std::vector<std::uint32_t> all(scene.size());
  std::iota(all.begin(), all.end(), 0u);
  if (all.empty()) return bad_input("", 0, "shaft BVH: the scene has no patches");
  return build(scene, all);
}

Expected<ShaftBvh> ShaftBvh::build(const partition::FrozenScene& scene, std::span<const std::uint32_t> subset) {
  const std::size_t N = scene.size();
  if (N == 0) return bad_input("", 0, "shaft BVH: the scene has no patches");
  if (scene.corner_offset.size() != N + 1 || scene.corner_offset.back() > scene.vx.size() ||
      scene.vy.size() != scene.vx.size() || scene.vz.size() != scene.vx.size())
    return bad_input("", 0, "shaft BVH: corner offsets do not match the corner arrays");
  ShaftBvh t;
  for (int a = 0; a < 3; ++a) {
    t.lo_[a].resize(N);
    t.hi_[a].resize(N);
  }
  for (std::size_t i = 0; i < N; ++i) {
    if (scene.corner_offset[i + 1] < scene.corner_offset[i])
      return bad_input("", 0, "shaft BVH: corner offsets decrease at patch " + std::to_string(i));
    Vec3 lo, hi;
    if (!patch_box(scene, i, lo, hi))
      return bad_input("", 0, "shaft BVH: patch " + std::to_string(i) + " has no corners or non-finite ones");
    for (int a = 0; a < 3; ++a) {
      t.lo_[a][i] = lo[a];
      t.hi_[a][i] = hi[a];
    }
  }
  for (const std::uint32_t i : subset)
    if (i >= N) return bad_input("", 0, "shaft BVH: patch " + std::to_string(i) + " of the subset is not in the scene");
  t.items_.assign(subset.begin(), subset.end());
  t.build_faces(scene);
  if (t.items_.empty()) return t;  // no nodes: every query finds nothing
  t.nodes_.reserve(2 * (t.items_.size() / 4 + 1));
  t.build_node(0, static_cast<std::uint32_t>(t.items_.size()), 0);
  return t;
}

void ShaftBvh::build_faces(const partition::FrozenScene& scene) {
  const std::size_t N = scene.size();
  face_of_.assign(N, -1);
  face_offset_.assign(1, 0);
  if (scene.source_face.size() != N) return;
  // Patches by input face; a face is usable only when all its patches are in the BVH.
  std::vector<std::uint8_t> in(N, 0);
  for (const std::uint32_t i : items_) in[i] = 1;
  std::vector<std::uint32_t> order(N);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::uint32_t a, std::uint32_t b) { return scene.source_face[a] < scene.source_face[b]; });
  std::vector<std::pair<double, double>> uv;
  std::vector<Vec3> pts, hull;
  std::vector<std::size_t> idx;
  for (std::size_t b = 0; b < N;) {
    std::size_t e = b + 1;
    while (e < N && scene.source_face[order[e]] == scene.source_face[order[b]]) ++e;
    bool all_in = true;
    double area = 0;
    pts.clear();
    for (std::size_t k = b; k < e; ++k) {
      const std::uint32_t i = order[k];
      all_in = all_in && in[i];
      area += scene.area[i];
      for (auto c = scene.corner_offset[i]; c < scene.corner_offset[i + 1]; ++c) pts.push_back(scene.corner(c));
    }
    const std::size_t fb = b;
    b = e;
    if (!all_in || pts.size() < 3) continue;
    // The hull in the face's plane (Andrew's monotone chain on coordinates along two axes of it).
    const Vec3 n = scene.normal(order[fb]);
    const Vec3 u0 = std::fabs(n.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
    const Vec3 u = cross(n, u0) / length(cross(n, u0)), v = cross(n, u);
    idx.resize(pts.size());
    std::iota(idx.begin(), idx.end(), std::size_t{0});
    uv.resize(pts.size());
    for (std::size_t k = 0; k < pts.size(); ++k) uv[k] = {dot(u, pts[k]), dot(v, pts[k])};
    std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t c) { return uv[a] < uv[c]; });
    auto turn = [&](std::size_t o, std::size_t a, std::size_t c) {
      return (uv[a].first - uv[o].first) * (uv[c].second - uv[o].second) -
             (uv[a].second - uv[o].second) * (uv[c].first - uv[o].first);
    };
    std::vector<std::size_t> h(2 * idx.size());
    std::size_t k = 0;
    for (std::size_t q = 0; q < idx.size(); ++q) {
      while (k >= 2 && turn(h[k - 2], h[k - 1], idx[q]) <= 0) --k;
      h[k++] = idx[q];
    }
    for (std::size_t q = idx.size() - 1, t = k + 1; q-- > 0;) {
      while (k >= t && turn(h[k - 2], h[k - 1], idx[q]) <= 0) --k;
      h[k++] = idx[q];
    }
    if (k < 4) continue;  // fewer than 3 hull corners
    hull.clear();
    for (std::size_t q = 0; q + 1 < k; ++q) hull.push_back(pts[h[q]]);
    // Counter-clockwise about n (u × v = n): the patches' own orientation.
    Vec3 N;
    for (std::size_t q = 1; q + 1 < hull.size(); ++q) N += cross(hull[q] - hull[0], hull[q + 1] - hull[0]);
    const double hull_area = 0.5 * length(N);
    if (!(dot(N, n) > 0) || !(std::fabs(hull_area - area) <= st::kFaceTileRel * hull_area)) continue;
    const auto f = static_cast<std::int32_t>(face_offset_.size() - 1);
    for (const Vec3& p : hull) {
      face_x_.push_back(p.x);
      face_y_.push_back(p.y);
      face_z_.push_back(p.z);
    }
    face_offset_.push_back(static_cast<std::uint32_t>(face_x_.size()));
    for (std::size_t q = fb; q < e; ++q) face_of_[order[q]] = f;
  }
}

std::uint32_t ShaftBvh::build_node(std::uint32_t begin, std::uint32_t end, int depth) {
  constexpr std::uint32_t kLeafSize = 4;  // patches per leaf: 4 box tests beat one more node visit
  const auto id = static_cast<std::uint32_t>(nodes_.size());
  nodes_.emplace_back();
  Node nd;
  double clo[3], chi[3];
  for (int a = 0; a < 3; ++a) {
    nd.lo[a] = clo[a] = INFINITY;
    nd.hi[a] = chi[a] = -INFINITY;
  }
  for (std::uint32_t k = begin; k < end; ++k)
    for (int a = 0; a < 3; ++a) {
      const std::uint32_t i = items_[k];
      nd.lo[a] = std::min(nd.lo[a], lo_[a][i]);
      nd.hi[a] = std::max(nd.hi[a], hi_[a][i]);
      const double c = 0.5 * (lo_[a][i] + hi_[a][i]);
      clo[a] = std::min(clo[a], c);
      chi[a] = std::max(chi[a], c);
    }
  int axis = 0;
  for (int a = 1; a < 3; ++a)
    if (chi[a] - clo[a] > chi[axis] - clo[axis]) axis = a;
  // Median splits keep the depth <= log2(N) + 1, far below the query stack's 64 levels.
  if (end - begin <= kLeafSize || !(chi[axis] > clo[axis]) || depth >= 60) {
    nd.index = begin;
    nd.count = end - begin;
    nodes_[id] = nd;
    return id;
  }
  const std::uint32_t mid = begin + (end - begin) / 2;
  std::nth_element(items_.begin() + begin, items_.begin() + mid, items_.begin() + end,
                   [&](std::uint32_t p, std::uint32_t q) {
                     const double cp = lo_[axis][p] + hi_[axis][p], cq = lo_[axis][q] + hi_[axis][q];
                     return cp < cq || (cp == cq && p < q);
                   });
  build_node(begin, mid, depth + 1);
  nd.index = build_node(mid, end, depth + 1);
  nd.count = 0;
  nodes_[id] = nd;
  return id;
}

void ShaftBvh::filter(const Shaft& shaft, std::span<const std::uint32_t> in, std::uint32_t exclude_a,
                      std::uint32_t exclude_b, std::vector<std::uint32_t>& out) const {
  out.clear();
  for (const std::uint32_t i : in) {
    if (i == exclude_a || i == exclude_b) continue;
    if (box_may_meet_shaft(shaft, {lo_[0][i], lo_[1][i], lo_[2][i]}, {hi_[0][i], hi_[1][i], hi_[2][i]})) out.push_back(i);
  }
}

namespace {

// Plane masking (frustum culling's classic): box_may_meet_shaft for a box inside its parent's,
// testing only the planes whose mask bit is set and clearing the bit of every plane the whole box
// passes (its corner nearest along the normal passes it). A box inside one that passes plane k
// passes it too, in floating point as well: its farthest corner's products and sums are monotone
// in the coordinates, which are >= the parent's nearest corner's. So the answer is
// box_may_meet_shaft's, bit for bit, for every node and item below. Planes past the mask's 128
// bits are always tested.
constexpr std::size_t kMaskPlanes = 128;
struct PlaneMask {
  std::uint64_t w[2] = {0, 0};
};

PlaneMask full_mask(std::size_t planes) {
  PlaneMask m;
  for (std::size_t k = 0; k < std::min(planes, kMaskPlanes); ++k) m.w[k >> 6] |= std::uint64_t{1} << (k & 63);
  return m;
}

bool box_meets_masked(const Shaft& s, const double* lo, const double* hi, PlaneMask& mask) {
  const double e = s.slack_m;
  if (lo[0] > s.hi.x + e || lo[1] > s.hi.y + e || lo[2] > s.hi.z + e) return false;
  if (hi[0] < s.lo.x - e || hi[1] < s.lo.y - e || hi[2] < s.lo.z - e) return false;
  auto test = [&](std::size_t k) {  // -1: rejected, 1: wholly inside plane k, 0: straddles
    const Vec3& m = s.normal[k];
    const double t = s.strict[k] ? s.strict_slack_m : -e;
    const double far = (m.x > 0 ? m.x * hi[0] : m.x * lo[0]) + (m.y > 0 ? m.y * hi[1] : m.y * lo[1]) +
                       (m.z > 0 ? m.z * hi[2] : m.z * lo[2]);
    if (far - s.offset[k] < t) return -1;
    const double near = (m.x > 0 ? m.x * lo[0] : m.x * hi[0]) + (m.y > 0 ? m.y * lo[1] : m.y * hi[1]) +
                        (m.z > 0 ? m.z * lo[2] : m.z * hi[2]);
    return near - s.offset[k] >= t ? 1 : 0;
  };
  for (int w = 0; w < 2; ++w)
    for (std::uint64_t bits = mask.w[w]; bits != 0; bits &= bits - 1) {
      const std::size_t k = static_cast<std::size_t>(w) * 64 + static_cast<std::size_t>(std::countr_zero(bits));
      const int r = test(k);
      if (r < 0) return false;
      if (r > 0) mask.w[w] &= ~(std::uint64_t{1} << (k & 63));
    }
  for (std::size_t k = kMaskPlanes; k < s.normal.size(); ++k)
    if (test(k) < 0) return false;
  return true;
}

}  // namespace

void ShaftBvh::candidates(const Shaft& shaft, std::uint32_t exclude_a, std::uint32_t exclude_b,
                          std::vector<std::uint32_t>& out) const {
  out.clear();
  if (nodes_.empty()) return;
  struct Entry {
    std::uint32_t node;
    PlaneMask mask;
  };
  Entry stack[64];
  int top = 0;
  stack[top++] = {0, full_mask(shaft.normal.size())};
  while (top > 0) {
    Entry en = stack[--top];
    const Node& nd = nodes_[en.node];
    if (!box_meets_masked(shaft, nd.lo, nd.hi, en.mask)) continue;
    if (nd.count > 0) {
      for (std::uint32_t k = nd.index; k < nd.index + nd.count; ++k) {
        const std::uint32_t i = items_[k];
        if (i == exclude_a || i == exclude_b) continue;
        const double lo[3] = {lo_[0][i], lo_[1][i], lo_[2][i]}, hi[3] = {hi_[0][i], hi_[1][i], hi_[2][i]};
        PlaneMask m = en.mask;
        if (box_meets_masked(shaft, lo, hi, m)) out.push_back(i);
      }
      continue;
    }
    stack[top++] = {en.node + 1, en.mask};
    stack[top++] = {nd.index, en.mask};
  }
  std::sort(out.begin(), out.end());
}

}  // namespace cellrad::solver
