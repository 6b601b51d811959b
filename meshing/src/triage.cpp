// The scene-level triage passes. Geometric decisions are CGAL exact predicates on the input
// doubles (Epick filters them: interval arithmetic first, exact only when that cannot decide).
#include "triage_passes.h"

#include <cellrad/meshing/tolerances.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Polygon_2_algorithms.h>
#include <CGAL/box_intersection_d.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <map>
#include <unordered_map>

namespace cellrad::meshing {

namespace {

struct KindInfo {
  std::string_view name;
  Policy fallback;
  bool repair, skip, warn;
  std::string_view repair_does;
};

constexpr KindInfo kInfo[kFindingKinds] = {
    {"duplicate_vertex", Policy::Repair, true, false, true, "merge into the lower-numbered vertex"},
    {"repeated_vertex", Policy::Repair, true, true, false, "remove the repeats"},
    {"zero_area", Policy::Skip, false, true, false, "(none: a zero-area face has no geometry to keep)"},
    {"needle", Policy::Warn, false, true, true, "(none: skip drops it, warn keeps it)"},
    {"self_intersecting", Policy::Skip, true, true, false, "split into triangles by winding number, each lobe facing its own way"},
    {"non_planar", Policy::Repair, true, true, false, "split into triangles"},
    {"non_convex", Policy::Repair, true, true, false, "split into convex pieces (constrained Delaunay)"},
    {"t_junction", Policy::Warn, true, true, true, "insert the vertex into the edge"},
    {"coplanar_overlap", Policy::Warn, false, true, true, "(none: skip drops the later face)"},
    {"flipped_normal", Policy::Warn, true, true, true, "reverse the face (also --fix-orientation)"},
};

constexpr std::string_view kPolicyNames[] = {"repair", "skip", "warn", "error"};
constexpr std::string_view kActionNames[] = {"repaired", "skipped", "warned", "error"};

}  // namespace

std::string_view name(FindingKind k) { return kInfo[static_cast<int>(k)].name; }
std::string_view name(Policy p) { return kPolicyNames[static_cast<int>(p)]; }
std::string_view action_name(Policy p) { return kActionNames[static_cast<int>(p)]; }
std::string_view repair_meaning(FindingKind k) { return kInfo[static_cast<int>(k)].repair_does; }
Policy default_policy(FindingKind k) { return kInfo[static_cast<int>(k)].fallback; }

std::optional<FindingKind> finding_kind(std::string_view n) {
  for (int k = 0; k < kFindingKinds; ++k)
    if (kInfo[k].name == n) return static_cast<FindingKind>(k);
  return std::nullopt;
}

std::optional<Policy> policy(std::string_view n) {
  for (int p = 0; p < 4; ++p)
    if (kPolicyNames[p] == n) return static_cast<Policy>(p);
  return std::nullopt;
}

bool allowed(FindingKind k, Policy p) {
  const auto& i = kInfo[static_cast<int>(k)];
  switch (p) {
    case Policy::Repair: return i.repair;
    case Policy::Skip: return i.skip;
    case Policy::Warn: return i.warn;
    case Policy::Error: return true;
  }
  return false;
}

Status TriageOptions::set(std::string_view spec) {
  const auto eq = spec.find('=');
  if (eq == std::string_view::npos)
    return bad_input("", 0, "--policy expects kind=policy, got '" + std::string(spec) + "'");
  const auto k = finding_kind(spec.substr(0, eq));
  const auto p = meshing::policy(spec.substr(eq + 1));
  if (!k) {
    std::string kinds;
    for (const auto& i : kInfo) kinds += (kinds.empty() ? "" : ", ") + std::string(i.name);
    return bad_input("", 0, "unknown finding kind '" + std::string(spec.substr(0, eq)) + "' (kinds: " + kinds + ")");
  }
  if (!p) return bad_input("", 0, "unknown policy '" + std::string(spec.substr(eq + 1)) + "' (repair, skip, warn or error)");
  if (!allowed(*k, *p))
    return bad_input("", 0, "policy '" + std::string(name(*p)) + "' does not apply to " + std::string(name(*k)) +
                                " (repair: " + std::string(repair_meaning(*k)) + ")");
  policy[static_cast<int>(*k)] = *p;
  return {};
}

namespace detail {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using P3 = K::Point_3;
using P2 = K::Point_2;
constexpr std::uint32_t kNone = ~0u;

P3 p3(const Vec3& v) { return {v.x, v.y, v.z}; }

std::string fmt(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", x);
  return b;
}

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (std::uint64_t(a) << 32) | b;
}

double ring_area(const Rings& r, const std::vector<std::uint32_t>& ring) {
  Vec3 N;
  for (std::size_t k = 0; k < ring.size(); ++k) N += cross(r.at(ring[k]) - r.at(ring[0]), r.at(ring[(k + 1) % ring.size()]) - r.at(ring[0]));
  return 0.5 * length(N);
}

struct CellKey {
  long long x, y, z;
  bool operator==(const CellKey&) const = default;
};
struct CellHash {
  std::size_t operator()(const CellKey& c) const {
    std::uint64_t h = 1469598103934665603ull;
    for (long long v : {c.x, c.y, c.z}) { h ^= static_cast<std::uint64_t>(v); h *= 1099511628211ull; }
    return static_cast<std::size_t>(h);
  }
};

}  // namespace

Rings make_rings(const InputScene& scene) {
  Rings r;
  r.vertices = &scene.vertices;
  const std::size_t F = scene.face_count();
  r.ring.resize(F);
  r.alive.assign(F, 1);
  r.changed.assign(F, 0);
  for (std::size_t f = 0; f < F; ++f)
    r.ring[f].assign(scene.face_indices.begin() + scene.face_offsets[f], scene.face_indices.begin() + scene.face_offsets[f + 1]);
  return r;
}

void merge_duplicates(const InputScene& scene, double tol, Rings& rings, FindingLog& log) {
  const std::size_t n = scene.vertices.size();
  std::vector<std::uint32_t> first_face(n, kNone);
  for (std::size_t f = 0; f < rings.ring.size(); ++f)
    for (auto v : rings.ring[f])
      if (first_face[v] == kNone) first_face[v] = static_cast<std::uint32_t>(f);
  if (!(tol > 0)) return;
  const Vec3 lo = face_bounds(scene).lo;
  const double tol2 = tol * tol;
  std::unordered_map<CellKey, std::vector<std::uint32_t>, CellHash> grid;
  std::vector<std::uint32_t> rep(n);
  bool any = false;
  for (std::uint32_t v = 0; v < n; ++v) {
    rep[v] = v;
    if (first_face[v] == kNone) continue;
    const Vec3& p = scene.vertices[v];
    const CellKey c{static_cast<long long>(std::floor((p.x - lo.x) / tol)), static_cast<long long>(std::floor((p.y - lo.y) / tol)),
                    static_cast<long long>(std::floor((p.z - lo.z) / tol))};
    std::uint32_t best = kNone;
    for (long long dx = -1; dx <= 1; ++dx)
      for (long long dy = -1; dy <= 1; ++dy)
        for (long long dz = -1; dz <= 1; ++dz) {
          auto it = grid.find({c.x + dx, c.y + dy, c.z + dz});
          if (it == grid.end()) continue;
          for (auto r : it->second)
            if (r < best && CGAL::compare_squared_distance(p3(p), p3(scene.vertices[r]), tol2) != CGAL::LARGER) best = r;
        }
    if (best != kNone) {
      const double d = length(p - scene.vertices[best]);
      const Policy pol = log.record(FindingKind::DuplicateVertex, first_face[v],
                                    "vertex " + std::to_string(v) + (d == 0 ? " duplicates vertex " + std::to_string(best) + " exactly"
                                                                            : " is " + fmt(d) + " m from vertex " + std::to_string(best)));
      if (pol == Policy::Repair) { rep[v] = best; any = true; continue; }
    }
    grid[c].push_back(v);
  }
  if (!any) return;
  for (auto& ring : rings.ring)
    for (auto& v : ring) v = rep[v];
}

void drop_repeats(const InputScene&, Rings& rings, FindingLog& log) {
  for (std::size_t f = 0; f < rings.ring.size(); ++f) {
    if (!rings.alive[f]) continue;
    auto& ring = rings.ring[f];
    std::vector<std::uint32_t> out;
    out.reserve(ring.size());
    auto same = [&](std::uint32_t a, std::uint32_t b) { return a == b || rings.at(a) == rings.at(b); };
    std::uint32_t repeated = kNone;
    for (auto v : ring) {
      if (!out.empty() && same(v, out.back())) { repeated = v; continue; }
      out.push_back(v);
    }
    while (out.size() > 1 && same(out.front(), out.back())) { repeated = out.back(); out.pop_back(); }
    if (out.size() == ring.size()) continue;
    const Policy p = log.record(FindingKind::RepeatedVertex, static_cast<std::uint32_t>(f),
                                "vertex " + std::to_string(repeated) + " repeated (" + std::to_string(ring.size()) + " corners, " +
                                    std::to_string(out.size()) + " distinct in a row)");
    if (p == Policy::Repair) ring = std::move(out);
    else rings.alive[f] = 0;
  }
}

void find_t_junctions(double tol, Rings& rings, FindingLog& log) {
  using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, std::uint32_t>;
  struct Edge { std::uint32_t a, b; std::vector<std::uint32_t> owners; };
  std::vector<Edge> edges;
  std::unordered_map<std::uint64_t, std::uint32_t> index;
  std::vector<char> used(rings.vertices->size(), 0);
  for (std::size_t f = 0; f < rings.ring.size(); ++f) {
    if (!rings.alive[f]) continue;
    const auto& r = rings.ring[f];
    for (std::size_t k = 0; k < r.size(); ++k) {
      const auto a = r[k], b = r[(k + 1) % r.size()];
      used[a] = 1;
      if (a == b) continue;
      auto [it, inserted] = index.emplace(edge_key(a, b), static_cast<std::uint32_t>(edges.size()));
      if (inserted) edges.push_back({std::min(a, b), std::max(a, b), {}});
      auto& owners = edges[it->second].owners;
      if (owners.empty() || owners.back() != f) owners.push_back(static_cast<std::uint32_t>(f));
    }
  }
  std::vector<Box> eboxes, vboxes;
  eboxes.reserve(edges.size());
  for (std::uint32_t e = 0; e < edges.size(); ++e) {
    const Vec3 &a = rings.at(edges[e].a), &b = rings.at(edges[e].b);
    double lo[3] = {std::min(a.x, b.x) - tol, std::min(a.y, b.y) - tol, std::min(a.z, b.z) - tol};
    double hi[3] = {std::max(a.x, b.x) + tol, std::max(a.y, b.y) + tol, std::max(a.z, b.z) + tol};
    eboxes.emplace_back(lo, hi, e);
  }
  for (std::uint32_t v = 0; v < used.size(); ++v) {
    if (!used[v]) continue;
    const Vec3& p = rings.at(v);
    double lo[3] = {p.x - tol, p.y - tol, p.z - tol}, hi[3] = {p.x + tol, p.y + tol, p.z + tol};
    vboxes.emplace_back(lo, hi, v);
  }
  const double tol2 = tol * tol;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> hits;  // (edge, vertex)
  CGAL::box_intersection_d(eboxes.begin(), eboxes.end(), vboxes.begin(), vboxes.end(), [&](const Box& eb, const Box& vb) {
    const Edge& e = edges[eb.info()];
    const std::uint32_t v = vb.info();
    if (v == e.a || v == e.b) return;
    const P3 pv = p3(rings.at(v)), pa = p3(rings.at(e.a)), pb = p3(rings.at(e.b));
    // Point-to-segment distance is a construction: decide it in exact arithmetic.
    using E = CGAL::Exact_predicates_exact_constructions_kernel;
    const E::Point_3 ev(pv.x(), pv.y(), pv.z()), ea(pa.x(), pa.y(), pa.z()), eb2(pb.x(), pb.y(), pb.z());
    if (CGAL::squared_distance(ev, E::Segment_3(ea, eb2)) > E::FT(tol2)) return;
    // Within tol of an end point is a duplicate vertex, not a T-junction.
    if (CGAL::compare_squared_distance(pv, pa, tol2) != CGAL::LARGER || CGAL::compare_squared_distance(pv, pb, tol2) != CGAL::LARGER) return;
    hits.emplace_back(eb.info(), v);
  });
  if (hits.empty()) return;
  std::sort(hits.begin(), hits.end(), [&](const auto& x, const auto& y) {
    return std::tie(edges[x.first].owners.front(), x.first, x.second) < std::tie(edges[y.first].owners.front(), y.first, y.second);
  });
  // Per face, the vertices to insert into each of its edges.
  std::map<std::uint32_t, std::map<std::uint64_t, std::vector<std::uint32_t>>> inserts;
  for (const auto& [e, v] : hits) {
    for (auto g : edges[e].owners) {
      const auto& r = rings.ring[g];
      if (!rings.alive[g] || std::find(r.begin(), r.end(), v) != r.end()) continue;
      const Policy p = log.record(FindingKind::TJunction, g,
                                  "vertex " + std::to_string(v) + " lies on edge (" + std::to_string(edges[e].a) + ", " +
                                      std::to_string(edges[e].b) + ") of this face, which does not use it");
      if (p == Policy::Repair) inserts[g][edge_key(edges[e].a, edges[e].b)].push_back(v);
      else if (p == Policy::Skip) rings.alive[g] = 0;
    }
  }
  for (auto& [g, per_edge] : inserts) {
    if (!rings.alive[g]) continue;
    const auto old = rings.ring[g];
    std::vector<std::uint32_t> ring;
    for (std::size_t k = 0; k < old.size(); ++k) {
      const auto a = old[k], b = old[(k + 1) % old.size()];
      ring.push_back(a);
      auto it = per_edge.find(edge_key(a, b));
      if (it == per_edge.end()) continue;
      auto vs = it->second;
      const P3 pa = p3(rings.at(a));
      std::sort(vs.begin(), vs.end(), [&](std::uint32_t x, std::uint32_t y) {
        const auto c = CGAL::compare_distance_to_point(pa, p3(rings.at(x)), p3(rings.at(y)));
        return c == CGAL::SMALLER || (c == CGAL::EQUAL && x < y);
      });
      vs.erase(std::unique(vs.begin(), vs.end()), vs.end());
      ring.insert(ring.end(), vs.begin(), vs.end());
    }
    rings.ring[g] = std::move(ring);
    rings.changed[g] = 1;
  }
}

void orient_shells(Rings& rings, FindingLog& log) {
  const std::size_t F = rings.ring.size();
  struct Use { std::uint32_t face; bool forward; };
  std::unordered_map<std::uint64_t, std::vector<Use>> uses;
  for (std::uint32_t f = 0; f < F; ++f) {
    if (!rings.alive[f]) continue;
    const auto& r = rings.ring[f];
    for (std::size_t k = 0; k < r.size(); ++k) {
      const auto a = r[k], b = r[(k + 1) % r.size()];
      if (a != b) uses[edge_key(a, b)].push_back({f, a < b});
    }
  }
  std::vector<int> parity(F, -1);
  std::vector<char> seen(F, 0);
  for (std::uint32_t seed = 0; seed < F; ++seed) {
    if (!rings.alive[seed] || seen[seed]) continue;
    // One edge-connected component; closed when every edge of it has exactly two uses.
    std::vector<std::uint32_t> comp{seed};
    seen[seed] = 1;
    parity[seed] = 0;
    bool closed = true, orientable = true;
    for (std::size_t i = 0; i < comp.size(); ++i) {
      const auto f = comp[i];
      const auto& r = rings.ring[f];
      for (std::size_t k = 0; k < r.size(); ++k) {
        const auto a = r[k], b = r[(k + 1) % r.size()];
        if (a == b) continue;
        const auto& u = uses[edge_key(a, b)];
        if (u.size() != 2 || u[0].face == u[1].face) { closed = false; continue; }
        const Use& mine = u[0].face == f ? u[0] : u[1];
        const Use& other = u[0].face == f ? u[1] : u[0];
        const int want = parity[f] ^ (mine.forward == other.forward ? 1 : 0);
        if (!seen[other.face]) {
          seen[other.face] = 1;
          parity[other.face] = want;
          comp.push_back(other.face);
        } else if (parity[other.face] != want) {
          orientable = false;
        }
      }
    }
    if (!closed || !orientable || comp.size() < 4) continue;
    double area[2] = {0, 0};
    std::size_t count[2] = {0, 0};
    for (auto f : comp) { area[parity[f]] += ring_area(rings, rings.ring[f]); ++count[parity[f]]; }
    if (count[1] == 0) continue;
    const int minority = area[1] <= area[0] ? 1 : 0;
    std::sort(comp.begin(), comp.end());
    for (auto f : comp) {
      if (parity[f] != minority) continue;
      const Policy p = log.record(FindingKind::FlippedNormal, f,
                                  "front faces away from the other " + std::to_string(count[1 - minority]) +
                                      " faces of its closed shell (" + std::to_string(comp.size()) + " faces, " +
                                      fmt(100.0 * area[minority] / (area[0] + area[1])) + "% of its area flipped)");
      if (p == Policy::Repair) {
        std::reverse(rings.ring[f].begin(), rings.ring[f].end());
        rings.changed[f] = 1;
      } else if (p == Policy::Skip) {
        rings.alive[f] = 0;
      }
    }
  }
}

std::vector<char> find_overlaps(const PolygonSoup& s, std::size_t faces, FindingLog& log) {
  using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, std::uint32_t>;
  const std::size_t n = s.size();
  std::vector<Vec3> normal(n), centroid(n);
  std::vector<double> size(n);
  std::vector<Box> boxes;
  boxes.reserve(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    const auto b = s.offsets[i], e = s.offsets[i + 1];
    Vec3 N, C, lo = s.vertices[s.indices[b]], hi = lo;
    for (auto k = b; k < e; ++k) {
      const Vec3& p = s.vertices[s.indices[k]];
      const Vec3& q = s.vertices[s.indices[k + 1 < e ? k + 1 : b]];
      N += cross(p - s.vertices[s.indices[b]], q - s.vertices[s.indices[b]]);
      C += p;
      lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
      hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
    }
    const double len = length(N);
    normal[i] = len > 0 ? N / len : Vec3{};
    centroid[i] = C / double(e - b);
    size[i] = length(hi - lo);
    double l[3] = {lo.x, lo.y, lo.z}, h[3] = {hi.x, hi.y, hi.z};
    boxes.emplace_back(l, h, i);
  }
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;  // (earlier face, later face)
  auto corners = [&](std::uint32_t i) {
    return std::vector<std::uint32_t>(s.indices.begin() + s.offsets[i], s.indices.begin() + s.offsets[i + 1]);
  };
  CGAL::box_self_intersection_d(boxes.begin(), boxes.end(), [&](const Box& bx, const Box& by) {
    std::uint32_t i = bx.info(), j = by.info();
    const auto fi = s.source_face[i], fj = s.source_face[j];
    if (fi == fj) return;
    if (!(dot(normal[i], normal[j]) > 0)) return;  // opposite sides of one plane are a thin wall
    const double t = tol::kPlanarityRel * std::max(size[i], size[j]);
    const auto ci = corners(i), cj = corners(j);
    for (auto v : cj) if (std::fabs(dot(normal[i], s.vertices[v] - centroid[i])) > t) return;
    for (auto v : ci) if (std::fabs(dot(normal[j], s.vertices[v] - centroid[j])) > t) return;
    // Project along i's dominant normal axis, oriented so that i is counter-clockwise.
    const Vec3& nn = normal[i];
    const double ax = std::fabs(nn.x), ay = std::fabs(nn.y), az = std::fabs(nn.z);
    const int k = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2);
    int u = (k + 1) % 3, w = (k + 2) % 3;
    if (nn[k] < 0) std::swap(u, w);
    auto proj = [&](const std::vector<std::uint32_t>& c) {
      std::vector<P2> out;
      for (auto v : c) out.emplace_back(s.vertices[v][u], s.vertices[v][w]);
      return out;
    };
    const auto pi = proj(ci), pj = proj(cj);
    if (CGAL::orientation_2(pi.begin(), pi.end(), K()) != CGAL::COUNTERCLOCKWISE ||
        CGAL::orientation_2(pj.begin(), pj.end(), K()) != CGAL::COUNTERCLOCKWISE)
      return;
    // Convex polygons have disjoint interiors iff an edge line of one has the other on its
    // closed right side.
    auto separates = [](const std::vector<P2>& a, const std::vector<P2>& b) {
      for (std::size_t e = 0; e < a.size(); ++e) {
        const P2 &p = a[e], &q = a[(e + 1) % a.size()];
        bool all_right = true;
        for (const auto& x : b)
          if (CGAL::orientation(p, q, x) == CGAL::LEFT_TURN) { all_right = false; break; }
        if (all_right) return true;
      }
      return false;
    };
    if (separates(pi, pj) || separates(pj, pi)) return;
    pairs.emplace_back(std::min(fi, fj), std::max(fi, fj));
  });
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  std::vector<char> drop(faces, 0);
  for (const auto& [f, g] : pairs) {
    const Policy p = log.record(FindingKind::CoplanarOverlap, g,
                                "overlaps face " + std::to_string(f) + " (coplanar, same side: both would be lit and counted)");
    if (p != Policy::Warn) drop[g] = 1;
  }
  return drop;
}

}  // namespace detail
}  // namespace cellrad::meshing
