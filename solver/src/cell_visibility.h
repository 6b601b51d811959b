#pragma once
// Internal: visibility between the cells of the blocked solver, one interface (the concept
// CellVisibilityStrategy) with three implementations: ExactVisibility (global rays, the reference),
// PortalMasks and OctahedralMasks (a cell reads only its own geometry, the paper's method).
#include <cellrad/core/vec3.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/form_factor.h>
#include <cellrad/solver/progressive.h>
#include <cellrad/solver/visibility.h>

#include <algorithm>
#include <cmath>
#include <concepts>
#include <map>
#include <cstdint>
#include <utility>
#include <vector>

namespace cellrad::solver::detail {

/// What a copy carries about its shooter: enough to shoot it into a cell that has never seen
/// the shooter's own cell (self-contained: this is what would travel between machines).
struct ShooterGeometry {
  std::uint32_t id = 0;
  std::uint32_t home = 0;  // the shooter's cell
  Vec3 centroid, normal, origin;  // origin: the centroid offset along the normal (ray start)
  std::vector<double> x, y, z;
  [[nodiscard]] PolygonView view() const { return {x.data(), y.data(), z.data(), x.size()}; }
};

/// One bit per texel: 1 = still unoccluded.
struct Mask {
  std::vector<std::uint64_t> w;
  Mask() = default;
  explicit Mask(int texels) : w((texels + 63) / 64, 0) {}
  [[nodiscard]] bool test(int t) const { return (w[t >> 6] >> (t & 63)) & 1u; }
  void set(int t) { w[t >> 6] |= std::uint64_t{1} << (t & 63); }
};

/// Ray o + t·d against an axis-aligned box: entry and exit parameters and the exit face.
struct SlabHit {
  double tin = -INFINITY, tout = INFINITY;
  int axis = 0, dir = 1;        // exit face: axis and side (+1: the box's hi face)
  int in_axis = 0, in_dir = -1; // entry face
};
inline SlabHit slab(const Vec3& o, const Vec3& d, const Vec3& lo, const Vec3& hi) {
  SlabHit h;
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0) {
      if (o[a] < lo[a] || o[a] > hi[a]) h.tout = -INFINITY;  // parallel and outside: no overlap
      continue;
    }
    const double t0 = (lo[a] - o[a]) / d[a], t1 = (hi[a] - o[a]) / d[a];
    const double tn = std::min(t0, t1), tf = std::max(t0, t1);
    if (tn > h.tin) { h.tin = tn; h.in_axis = a; h.in_dir = d[a] > 0 ? -1 : 1; }
    if (tf < h.tout) { h.tout = tf; h.axis = a; h.dir = d[a] > 0 ? 1 : -1; }
  }
  return h;
}

/// The in-cell part of a copied ray from the receiver end `to` along d (shooter -> receiver,
/// t in [0, 1] spans the pair): it starts where the ray enters the cell (h.tin), backed off by
/// the ray offset so a patch on the cell face still counts, and ends at the receiver.
inline void in_cell_segment(const Vec3& to, const Vec3& d, const SlabHit& h, double ray_offset, Vec3& org, Vec3& dir,
                            double& tn, double& tf) {
  org = to;
  dir = d;
  tn = std::max(0.0, h.tin - ray_offset / length(d));
  tf = 1.0;
}

/// What the schedule lends a visibility: the scene, each cell's own ray caster (its patches
/// only), and the ray offset (m) that lifts ray ends off the patches.
struct CellContext {
  const partition::FrozenScene& s;
  const std::vector<RayCaster>& cell_rays;
  double ray_offset = 0;
};

/// How a copy's light ended in a cell, for the counters.
enum class CopyEnd {
  Forwarded,  // some of it goes on to other cells
  Stopped,    // the cell's patches closed every direction it had (Figure 3, line 24)
  LeftScene,  // whatever was still open left the scene's box here
  Untracked,  // the visibility keeps no directions (exact)
};

/// Calls f(a, side, next) for each face (axis a, side -1 lo / +1 hi) of cell l through which
/// light from a shooter in cell `home` goes one cell further from home, into cell `next`; returns
/// false if no such face leads to a neighbour (what was open there leaves the scene).
template <class F>
bool for_each_exit_face(const partition::FrozenScene& s, std::uint32_t l, std::uint32_t home, F&& f) {
  const auto me = s.cell_coords(l), h = s.cell_coords(home);
  bool any_interior = false;
  for (int a = 0; a < 3; ++a)
    for (int side : {-1, 1}) {
      if (me[a] != h[a] && (me[a] > h[a]) != (side > 0)) continue;  // faces the shooter
      auto nb = me;
      nb[a] += side;
      const std::int64_t next = s.cell_at(nb);
      if (next < 0) continue;  // light through here leaves the scene
      any_interior = true;
      f(a, side, static_cast<std::uint32_t>(next));
    }
  return any_interior;
}

/// The waves of the visibilities that carry one map per cell face crossed (portal and polygon
/// masks): the maps a shot's copies bring, by the cell they enter, and the next wave's.
template <class Map>
struct FaceWaves {
  struct Exits {
    std::vector<std::pair<std::uint32_t, Map>> forward;  // (neighbour cell, map on its face)
    bool left_scene = false;  // no face led to a neighbour: what was open left the scene
  };
  struct Wave {
    std::map<std::uint32_t, std::vector<Map>> portals, next;
  };
  static std::vector<std::uint32_t> cells(const Wave& wave) {
    std::vector<std::uint32_t> out;
    for (const auto& [m, maps] : wave.portals) out.push_back(m);
    return out;
  }
  static std::vector<std::uint32_t> start(const Exits& e, Wave& wave) {
    for (const auto& [m, map] : e.forward) wave.portals[m].push_back(map);
    return cells(wave);
  }
  /// The maps cell l received in this wave (none: an empty list).
  static const std::vector<Map>& incoming(const Wave& wave, std::uint32_t l) {
    static const std::vector<Map> none;
    const auto it = wave.portals.find(l);
    return it != wave.portals.end() ? it->second : none;
  }
  static CopyEnd add(const Exits& e, Wave& wave) {
    for (const auto& [m, map] : e.forward) wave.next[m].push_back(map);
    if (!e.forward.empty()) return CopyEnd::Forwarded;
    return e.left_scene ? CopyEnd::LeftScene : CopyEnd::Stopped;  // Figure 3, line 24: every map is closed
  }
  static std::vector<std::uint32_t> advance(Wave& wave) {
    wave.portals = std::move(wave.next);
    wave.next.clear();
    return cells(wave);
  }
};

/// The start, add and advance of a visibility whose waves are FaceWaves<Map> (portal and polygon
/// masks inherit them).
template <class Map>
struct FaceWaveSteps {
  using Waves = FaceWaves<Map>;
  using Exits = typename Waves::Exits;  // (neighbour cell, map on its face)
  using Wave = typename Waves::Wave;    // a wave's maps by the cell they enter, and the next wave's
  [[nodiscard]] std::vector<std::uint32_t> start(const Exits& e, Wave& wave) const { return Waves::start(e, wave); }
  [[nodiscard]] CopyEnd add(const Exits& e, Wave& wave) const { return Waves::add(e, wave); }
  [[nodiscard]] std::vector<std::uint32_t> advance(Wave& wave) const { return Waves::advance(wave); }
};

/// A visibility strategy V, used by the blocked schedule (blocked.cpp) as follows. A shot from
/// cell l starts with V::Exits e = origin_exits(l, g) (kept per shooter) and its first wave goes
/// to the cells start(e, wave) returns. A copy in cell l builds its receivers once per shooter:
/// for each receiver with F > 0, plan(l, wave)(from, to, reverse, org, dir, t0, t1) says whether
/// its ray is traced and as which segment, which caster(l) decides; copy_exits(l, g, wave) says
/// where the light goes next (also kept per shooter). Every copy of a wave adds its cell's exits
/// to the shot (add); when the wave is complete, advance(wave) folds them in and names the cells
/// of the next wave (none: the shot is over).
template <class V>
concept CellVisibilityStrategy =
    std::default_initializable<typename V::Exits> && std::default_initializable<typename V::Wave> &&
    requires(V& v, const V& cv, std::uint32_t l, const ShooterGeometry& g, typename V::Wave& wave,
             const typename V::Exits& e, SolveStats& stats, const Vec3& p, Vec3& q, double& t) {
      { v.origin_exits(l, g, stats) } -> std::same_as<typename V::Exits>;
      { cv.start(e, wave) } -> std::same_as<std::vector<std::uint32_t>>;
      { cv.caster(l) } -> std::same_as<const RayCaster&>;
      { cv.plan(l, std::as_const(wave))(p, p, true, q, q, t, t) } -> std::same_as<bool>;
      { v.copy_exits(l, g, std::as_const(wave), stats) } -> std::same_as<typename V::Exits>;
      { cv.add(e, wave) } -> std::same_as<CopyEnd>;
      { cv.advance(wave) } -> std::same_as<std::vector<std::uint32_t>>;
    };

}  // namespace cellrad::solver::detail
