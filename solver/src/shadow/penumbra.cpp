// Occluders as face polygons and their penumbra bounds for one shooter (exact shadows, round 4).
#include "shadow_tolerances.h"

#include <cellrad/solver/shaft.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <numeric>
#include <string>

namespace cellrad::solver {

namespace st = shadow_tol;

Expected<OccluderSet> OccluderSet::build(const partition::FrozenScene& scene, const ShaftBvh& bvh,
                                         std::span<const std::uint32_t> subset) {
  static std::atomic<std::uint64_t> serial{0};
  OccluderSet o;
  o.id_ = ++serial;
  o.polys_.corner_offset.assign(1, 0);
  auto add = [&](const PolygonView& q) {
    for (std::size_t c = 0; c < q.count; ++c) {
      o.polys_.vx.push_back(q.x[c]);
      o.polys_.vy.push_back(q.y[c]);
      o.polys_.vz.push_back(q.z[c]);
    }
    o.polys_.corner_offset.push_back(static_cast<std::uint32_t>(o.polys_.vx.size()));
    o.polys_.area.push_back(0.0);
  };
  // Faces in the order of their first patch in `subset`, single patches where they come.
  std::vector<std::uint8_t> face_done;
  for (const std::uint32_t i : subset) {
    if (i >= scene.size())
      return bad_input("", 0, "occluder set: patch " + std::to_string(i) + " of the subset is not in the scene");
    const std::int32_t f = bvh.face_of(i);
    if (f < 0) {
      const auto b = scene.corner_offset[i];
      add({scene.vx.data() + b, scene.vy.data() + b, scene.vz.data() + b, scene.corners(i)});
      continue;
    }
    const auto fu = static_cast<std::size_t>(f);
    if (face_done.size() <= fu) face_done.resize(fu + 1, 0);
    if (face_done[fu]) continue;
    face_done[fu] = 1;
    add(bvh.face_polygon(f));
    ++o.faces_;
  }
  o.find_blockers();
  // The BVH's units: a blocker as one item (its corners), each other polygon as itself.
  partition::FrozenScene units;
  units.corner_offset.assign(1, 0);
  o.unit_begin_.assign(1, 0);
  o.unit_members_.clear();
  auto add_unit = [&](std::span<const Vec3> c) {
    for (const Vec3& p : c) {
      units.vx.push_back(p.x);
      units.vy.push_back(p.y);
      units.vz.push_back(p.z);
    }
    units.corner_offset.push_back(static_cast<std::uint32_t>(units.vx.size()));
    units.area.push_back(0.0);
    o.unit_begin_.push_back(static_cast<std::uint32_t>(o.unit_members_.size()));
  };
  std::vector<std::vector<std::uint32_t>> members(o.blockers());
  std::vector<Vec3> c;
  for (std::uint32_t k = 0; k < o.polys_.size(); ++k) {
    if (const std::int32_t b = o.blocker_of(k); b >= 0) {
      members[static_cast<std::size_t>(b)].push_back(k);
      continue;
    }
    const PolygonView q = o.polygon(k);
    c.clear();
    for (std::size_t j = 0; j < q.count; ++j) c.push_back({q.x[j], q.y[j], q.z[j]});
    o.unit_members_.push_back(k);
    add_unit(c);
  }
  for (std::size_t b = 0; b < members.size(); ++b) {
    o.unit_members_.insert(o.unit_members_.end(), members[b].begin(), members[b].end());
    add_unit(o.blocker_corners(static_cast<std::int32_t>(b)));
  }
  std::vector<std::uint32_t> all(units.size());
  std::iota(all.begin(), all.end(), 0u);
  if (!all.empty()) {
    auto b = ShaftBvh::build(units, all);
    if (!b) return b.error();
    o.bvh_ = std::move(b.value());
  }
  o.pretest_.reserve(o.polys_.size());
  for (std::uint32_t k = 0; k < o.polys_.size(); ++k) o.pretest_.emplace_back(o.polygon(k));
  return o;
}

void OccluderSet::candidates(const Shaft& shaft, std::vector<std::uint32_t>& out,
                             std::vector<std::uint32_t>& units) const {
  constexpr std::uint32_t kNone = 0xffffffffu;
  bvh_.candidates(shaft, kNone, kNone, units);
  out.clear();
  for (const std::uint32_t u : units)
    out.insert(out.end(), unit_members_.begin() + unit_begin_[u], unit_members_.begin() + unit_begin_[u + 1]);
  std::sort(out.begin(), out.end());
}

// Why a point x with dot(m, x) − d > slack for one of these planes cannot have O between it and
// S. The plane is kept only when every corner of S evaluates to >= −τ and every corner of O to
// <= τ (τ: the rounding of that evaluation). The half-space {y: dot(m, y) − d >= −τ} is convex and
// holds every corner of S, so all of S (their convex hull); likewise O lies in {y: ... <= τ}. A
// point y = (1 − t) x + t s of the segment from x to s ∈ S has, since the evaluation is affine,
// dot(m, y) − d = (1 − t)(dot(m, x) − d) + t(dot(m, s) − d) > (1 − t)·slack − t·τ, which exceeds τ
// unless t >= (slack − τ)/(slack + τ): the segment can meet O only within 2τ/slack of its length
// from s, and only where s itself is within τ of the plane (and O within τ on the other side).
// When S meets that band in a set of zero area (a contact line or point: the usual case, a plane
// through an edge of S), no part of S is hidden from x by O: O is irrelevant for x. The test
// checks only that S's corners are >= −τ, so S may also lie nearly in the plane over an area;
// O can then hide part of that band from x only by lying within 2τ of S (stacked contact, ~1e-14
// of the diagonal), which the test ignores: such a shadow is below what the clip resolves too.
namespace {

/// The separating-plane test shared by penumbra_planes and blocker_penumbra_planes: S's corners
/// against the corners `oc` of a convex occluder (O itself, or a blocker holding it).
class Separator {
 public:
  Separator(const PolygonView& S, std::span<const Vec3> oc) : S_(S), oc_(oc) {
    for (const Vec3& p : oc) size_ = std::max({size_, std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)});
    for (std::size_t k = 0; k < S.count; ++k) size_ = std::max({size_, std::fabs(S.x[k]), std::fabs(S.y[k]), std::fabs(S.z[k])});
  }
  /// Whether some corner lies more than eps_m in front of S's plane (else nothing can block).
  [[nodiscard]] bool in_front(const Vec3& nS, const Vec3& cS, double eps_m) const {
    return std::any_of(oc_.begin(), oc_.end(), [&](const Vec3& p) { return dot(nS, p - cS) > eps_m; });
  }
  /// Keeps the plane through `p` with normal `m` (either orientation) when it separates.
  void consider(Vec3 m, const Vec3& p, std::vector<SidePlane>& out) const {
    const double l = length(m);
    if (!(l > 0)) return;
    m = m / l;
    const double d = dot(m, p);
    // |m| = 1: the evaluation's rounding is bounded by kDotRoundingRel of (3 size + |d|).
    const double tau = st::kDotRoundingRel * (3 * size_ + std::fabs(d));
    // The sign S takes (+1 or -1), from its first corner off the plane; O must then lie on the
    // other side. Early exits: most candidate planes cut one polygon or the other.
    double sign = 0;
    for (std::size_t k = 0; k < S_.count && sign == 0; ++k) {
      const double f = dot(m, sv(k)) - d;
      sign = f > tau ? 1.0 : f < -tau ? -1.0 : 0.0;
    }
    if (sign == 0) return;  // S wholly in the plane: S's own plane, O in front of it
    for (std::size_t k = 0; k < S_.count; ++k)
      if (sign * (dot(m, sv(k)) - d) < -tau) return;
    for (const Vec3& q : oc_)
      if (sign * (dot(m, q) - d) > tau) return;
    out.push_back({m * sign, d * sign});
  }
  [[nodiscard]] Vec3 sv(std::size_t k) const { return {S_.x[k], S_.y[k], S_.z[k]}; }

 private:
  const PolygonView& S_;
  std::span<const Vec3> oc_;
  double size_ = 0;  // the largest coordinate magnitude of the corners
};

}  // namespace

bool penumbra_planes(const PolygonView& S, const Vec3& nS, const Vec3& cS, const PolygonView& O, double eps_m,
                     std::vector<SidePlane>& out) {
  if (S.count < 3 || O.count < 3) return false;
  Vec3 buf[16];
  std::vector<Vec3> big;
  Vec3* oc = buf;
  if (O.count > 16) {
    big.resize(O.count);
    oc = big.data();
  }
  for (std::size_t k = 0; k < O.count; ++k) oc[k] = {O.x[k], O.y[k], O.z[k]};
  const std::span<const Vec3> ov(oc, O.count);
  const Separator sep(S, ov);
  if (!sep.in_front(nS, cS, eps_m)) return false;
  {
    Vec3 N;
    for (std::size_t k = 1; k + 1 < O.count; ++k) N += cross(ov[k] - ov[0], ov[k + 1] - ov[0]);
    sep.consider(N, ov[0], out);
  }
  for (std::size_t e = 0; e < O.count; ++e) {
    const Vec3 a = ov[e], b = ov[e + 1 == O.count ? 0 : e + 1];
    for (std::size_t k = 0; k < S.count; ++k) sep.consider(cross(b - a, sep.sv(k) - a), a, out);
  }
  // The planes through an edge of S and a corner of O separate too, and bound the penumbra near
  // S; left out: on largeroom_model (--patch-size 0.7) they cost 20.5 s against 17.5 s user
  // without them (the same factors: a looser bound only sends more points to the clip), and the
  // Cornell box did not change (1.49 / 1.54 s).
  return true;
}

// A blocker's planes (round 6): the same test with O's corners replaced by all of the blocker
// K's. A plane kept here has S's corners >= −τ_K and every corner of K — so every corner of each
// member polygon O of K, and by convexity all of each O — <= τ_K, with τ_K the evaluation's
// rounding bound over K's and S's coordinates. The proof above uses τ only as a bound that the
// plane's evaluations satisfy, so it holds with τ_K in place of τ: a point x more than the slack on
// S's side has segments to S that can meet a member only within 2τ_K/slack of their length from
// S, in S's part within τ_K of the plane — of zero area, or a stacked contact within 2τ_K of S,
// ignored as there. τ_K is as small as τ (both ~1e-15 of the coordinates' size: K's corners are
// as far from the origin as O's), far below the slack (kPenumbraSlackRel, 1e-8 of the diagonal).
// (This does not make a member's own check accept the same plane — a larger τ_K is looser, and
// the blocker's planes and a member's are different outer bounds, not nested — only sound.)
bool blocker_penumbra_planes(const PolygonView& S, const Vec3& nS, const Vec3& cS, std::span<const Vec3> corners,
                             std::span<const std::array<std::uint32_t, 2>> edges, std::span<const Vec3> facet_normals,
                             double eps_m, std::vector<SidePlane>& out) {
  if (S.count < 3 || corners.size() < 3) return false;
  const Separator sep(S, corners);
  if (!sep.in_front(nS, cS, eps_m)) return false;
  // Facet planes: through the corner of K farthest along the normal (the facet's own corners).
  for (const Vec3& n : facet_normals) {
    std::size_t best = 0;
    for (std::size_t k = 1; k < corners.size(); ++k)
      if (dot(n, corners[k]) > dot(n, corners[best])) best = k;
    sep.consider(n, corners[best], out);
  }
  for (const auto& e : edges) {
    const Vec3 a = corners[e[0]], b = corners[e[1]];
    for (std::size_t k = 0; k < S.count; ++k) sep.consider(cross(b - a, sep.sv(k) - a), a, out);
  }
  return true;
}

}  // namespace cellrad::solver
