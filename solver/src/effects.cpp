// Effect analysis: what the scene calls for, decided from the frozen arrays before the solve.
#include <cellrad/solver/effects.h>
#include <cellrad/solver/tolerances.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>
#include <unordered_map>

namespace cellrad::solver {
namespace {

std::string num(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", x);
  return b;
}

/// An input face as the unreachable-light search sees it: its plane (when its patches share one),
/// the box of its corners, whether it emits and whether it reflects.
struct FaceNode {
  Vec3 n, lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  double d = 0;
  bool planar = true, emits = false, reflects = false;
  std::uint32_t first = 0;  // its first patch (the plane's)
};

/// max over the box of n·v − d: whether some of the box may lie in front of the plane (n, d).
double box_front(const FaceNode& plane, const FaceNode& box) {
  const Vec3& n = plane.n;
  return std::max(n.x * box.lo.x, n.x * box.hi.x) + std::max(n.y * box.lo.y, n.y * box.hi.y) +
         std::max(n.z * box.lo.z, n.z * box.hi.z) - plane.d;
}

/// Whether light may go from face a to face b: the solver's facing test (receiver centroid
/// strictly in front of the shooter's plane, some shooter corner strictly in front of the
/// receiver's) can hold for some patch pair. With half the facing band as threshold, a `false`
/// here implies false for every pair of their patches (tolerances.h: kEffectsCoplanarNormal).
bool may_send(const FaceNode& a, const FaceNode& b, double half_eps) {
  return (!a.planar || box_front(a, b) > half_eps) && (!b.planar || box_front(b, a) > half_eps);
}

struct Reach {
  std::vector<std::uint8_t> reached;  // per face node
  std::vector<std::uint32_t> node_of;  // per patch
  std::uint64_t faces = 0, pairs = 0;
  bool gave_up = false;
};

/// Which faces light can reach: from the emitting faces, through faces that reflect, by may_send.
Reach reachable_faces(const partition::FrozenScene& s, double eps) {
  Reach r;
  const std::size_t N = s.size();
  std::vector<FaceNode> nodes;
  std::unordered_map<std::uint32_t, std::uint32_t> index;
  r.node_of.resize(N);
  for (std::size_t p = 0; p < N; ++p) {
    const auto [it, fresh] = index.try_emplace(s.source_face[p], static_cast<std::uint32_t>(nodes.size()));
    if (fresh) {
      FaceNode f;
      f.n = s.normal(p);
      f.d = dot(f.n, s.centroid(p));
      f.first = static_cast<std::uint32_t>(p);
      nodes.push_back(f);
    }
    FaceNode& f = nodes[it->second];
    r.node_of[p] = it->second;
    if (length(s.normal(p) - f.n) > tol::kEffectsCoplanarNormal || std::abs(dot(f.n, s.centroid(p)) - f.d) > eps / 8)
      f.planar = false;
    for (int b = 0; b < s.bands; ++b) {
      f.emits = f.emits || s.emission[b][p] > 0;
      f.reflects = f.reflects || s.reflectance[b][p] > 0;
    }
    for (std::uint32_t c = s.corner_offset[p]; c < s.corner_offset[p + 1]; ++c) {
      const Vec3 v = s.corner(c);
      f.lo = {std::min(f.lo.x, v.x), std::min(f.lo.y, v.y), std::min(f.lo.z, v.z)};
      f.hi = {std::max(f.hi.x, v.x), std::max(f.hi.y, v.y), std::max(f.hi.z, v.z)};
    }
  }
  r.faces = nodes.size();
  r.reached.assign(nodes.size(), 0);
  std::vector<std::uint32_t> queue, open;  // reached faces still to spread from; faces not reached
  for (std::uint32_t f = 0; f < nodes.size(); ++f) {
    if (nodes[f].emits) {
      r.reached[f] = 1;
      queue.push_back(f);
    } else {
      open.push_back(f);
    }
  }
  while (!queue.empty() && !open.empty()) {
    const std::uint32_t a = queue.back();
    queue.pop_back();
    if (!nodes[a].reflects && !nodes[a].emits) continue;  // it absorbs all it gets
    if (static_cast<long long>(r.pairs + open.size()) > tol::kEffectsMaxFacePairs) {
      r.gave_up = true;
      break;
    }
    r.pairs += open.size();
    std::size_t kept = 0;
    for (const auto b : open) {
      if (may_send(nodes[a], nodes[b], eps / 2)) {
        r.reached[b] = 1;
        queue.push_back(b);
      } else {
        open[kept++] = b;
      }
    }
    open.resize(kept);
  }
  if (r.gave_up) std::fill(r.reached.begin(), r.reached.end(), 1);
  return r;
}

/// Whether some patch may occlude, by possible_occluders' own rule and arithmetic (some scene
/// point strictly, by eps, behind the patch's plane; the bounding box's lowest corner first), but
/// stopping at the first such patch: a room's walls are decided by the box alone and its first
/// furniture patch ends the search. nullopt when kEffectsMaxPointTests run out first (a large
/// convex scene, where every patch scans every point): occlusion then stays on.
std::optional<bool> any_possible_occluder(const partition::FrozenScene& s, double eps, std::uint64_t& tests) {
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  for (std::size_t k = 0; k < s.px.size(); ++k) {
    const Vec3 p{s.px[k], s.py[k], s.pz[k]};
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  for (std::size_t p = 0; p < s.size(); ++p) {
    const Vec3 n = s.normal(p);
    const double d = dot(n, s.centroid(p));
    const Vec3 low{n.x >= 0 ? lo.x : hi.x, n.y >= 0 ? lo.y : hi.y, n.z >= 0 ? lo.z : hi.z};
    ++tests;
    if (dot(n, low) - d >= -eps) continue;
    if (static_cast<long long>(tests + s.px.size()) > tol::kEffectsMaxPointTests) return std::nullopt;
    for (std::size_t k = 0; k < s.px.size(); ++k) {
      ++tests;
      if (n.x * s.px[k] + n.y * s.py[k] + n.z * s.pz[k] - d < -eps) return true;
    }
  }
  return false;
}

}  // namespace

Expected<EffectAnalysis> analyse_effects(const partition::FrozenScene& s, const EffectOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t N = s.size();
  if (N == 0) return bad_input("", 0, "effect analysis: the scene has no patches");
  EffectAnalysis a;
  a.forced = options.force;
  a.bands = s.bands;
  const double eps = tol::kPlaneSideRel * s.diagonal;
  const std::string forced = options.force ? " (--force-effects: simulated anyway)" : "";

  // Occlusion: a patch can lie strictly between a receiver point and a shooter point only if some
  // of the scene is strictly behind its plane (the exact-shadow BVH's own rule).
  std::uint64_t point_tests = 0;
  const auto occluder = any_possible_occluder(s, eps, point_tests);
  a.occlusion = !occluder || *occluder;
  a.effects.push_back(
      {"occlusion", a.occlusion || options.force, true,
       !occluder  ? "not decided: the search passed its budget of " + std::to_string(tol::kEffectsMaxPointTests) +
                       " point tests; simulated"
       : a.occlusion ? "some patch has scene points behind its plane and may occlude"
                     : "no patch has any of the scene behind its plane (a convex enclosure): nothing can occlude, "
                       "every facing pair sees all of the other, no ray or shaft" + forced,
       {{"point_tests", point_tests}}});

  // Interreflection: light reflects only off patches with some ρ > 0.
  std::uint64_t reflecting = 0, emitting = 0;
  for (std::size_t p = 0; p < N; ++p) {
    bool r = false, e = false;
    for (int b = 0; b < s.bands; ++b) {
      r = r || s.reflectance[b][p] > 0;
      e = e || s.emission[b][p] > 0;
    }
    reflecting += r;
    emitting += e;
  }
  a.interreflection = reflecting > 0;
  a.effects.push_back(
      {"interreflection", a.interreflection || options.force, true,
       a.interreflection ? std::to_string(reflecting) + " patches reflect (rho > 0)"
                         : "every rho is 0: only the " + std::to_string(emitting) +
                               " emitting patches shoot, each once, and the result is exact (tolerance 0)" + forced,
       {{"patches_tested", N}, {"reflecting_patches", reflecting}, {"emitting_patches", emitting}}});

  // Colour bands: decided at the freeze (one when every material is grey).
  a.effects.push_back({"spectral_bands", s.bands > 1, false,
                       s.bands > 1 ? "some material is not grey: 3 bands" : "every material is grey: 1 band",
                       {{"bands", static_cast<std::uint64_t>(s.bands)}}});

  // Near field: the solve has one rule; reported, not chosen.
  a.effects.push_back({"near_field", false, false,
                       "not decided per pair: the solve uses the point-to-polygon factor from each receiver's "
                       "centroid for every pair (viewfactors has adaptive rules: --ff-order, --ff-tol)",
                       {}});

  // Unreachable light: faces no emitter's light reaches, directly or by reflections.
  const Reach reach = reachable_faces(s, eps);
  a.reachable.assign(N, 1);
  std::uint64_t dark_faces = 0;
  for (const auto f : reach.reached) dark_faces += f == 0;
  for (std::size_t p = 0; p < N; ++p)
    if (!reach.reached[reach.node_of[p]]) {
      a.reachable[p] = 0;
      ++a.unreachable_patches;
      a.unreachable_area_m2 += s.area[p];
    }
  std::string reason;
  if (reach.gave_up)
    reason = "not decided: the search passed its budget of " + std::to_string(tol::kEffectsMaxFacePairs) +
             " face pairs; every patch kept";
  else if (a.unreachable_patches == 0)
    reason = "light may reach every input face";
  else
    reason = std::to_string(a.unreachable_patches) + " patches (" + num(a.unreachable_area_m2) + " m², " +
             std::to_string(dark_faces) + " input faces) face no surface light can reach: they stay at B = 0" +
             (options.force ? forced : ", left out of the row builds");
  a.effects.push_back({"unreachable_light", a.unreachable_patches == 0 || options.force, true, reason,
                       {{"faces", reach.faces}, {"face_pairs_tested", reach.pairs},
                        {"unreachable_faces", dark_faces}, {"unreachable_patches", a.unreachable_patches}}});
  if (a.unreachable_patches == 0) a.reachable.clear();
  a.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return a;
}

void apply_effects(const EffectAnalysis& a, ShootingOptions& shooting) {
  if (a.forced) return;
  if (!a.occlusion) shooting.occlusion = false;
  if (!a.interreflection) shooting.tolerance = 0;
  if (!a.reachable.empty()) shooting.receivers = &a.reachable;
}

}  // namespace cellrad::solver
