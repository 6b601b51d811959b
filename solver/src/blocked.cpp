#include <cellrad/solver/blocked.h>
#include <cellrad/solver/visibility.h>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <map>
#include <memory>
#include <unordered_map>

#include "coupling.h"
#include "facing.h"

namespace cellrad::solver {
namespace {

using detail::CompensatedSum;
using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// Octahedral map of the sphere of directions onto R×R texels (texel t = i + R·j).
class OctahedralMap {
 public:
  explicit OctahedralMap(int R) : R_(R) {}
  [[nodiscard]] int texels() const { return R_ * R_; }
  [[nodiscard]] Vec3 direction(int t) const {
    const double u = ((t % R_) + 0.5) / R_ * 2 - 1, v = ((t / R_) + 0.5) / R_ * 2 - 1;
    double x = u, y = v;
    const double z = 1 - std::fabs(u) - std::fabs(v);
    if (z < 0) fold(x, y);
    return normalize(Vec3{x, y, z});
  }
  [[nodiscard]] int texel(const Vec3& d) const {
    const double s = std::fabs(d.x) + std::fabs(d.y) + std::fabs(d.z);
    double x = d.x / s, y = d.y / s;
    if (d.z < 0) fold(x, y);
    const int i = std::clamp(static_cast<int>((x + 1) * 0.5 * R_), 0, R_ - 1);
    const int j = std::clamp(static_cast<int>((y + 1) * 0.5 * R_), 0, R_ - 1);
    return i + R_ * j;
  }

 private:
  static void fold(double& x, double& y) {
    const double ox = x;
    x = (1 - std::fabs(y)) * (ox >= 0 ? 1 : -1);
    y = (1 - std::fabs(ox)) * (y >= 0 ? 1 : -1);
  }
  int R_;
};

/// One bit per texel: 1 = still unoccluded.
struct Mask {
  std::vector<std::uint64_t> w;
  explicit Mask(int texels = 0) : w((texels + 63) / 64, 0) {}
  [[nodiscard]] bool test(int t) const { return (w[t >> 6] >> (t & 63)) & 1u; }
  void set(int t) { w[t >> 6] |= std::uint64_t{1} << (t & 63); }
  [[nodiscard]] bool any() const {
    return std::any_of(w.begin(), w.end(), [](std::uint64_t x) { return x != 0; });
  }
  bool operator==(const Mask&) const = default;
  [[nodiscard]] std::uint64_t hash(std::uint64_t seed) const {
    std::uint64_t h = seed * 0x9E3779B97F4A7C15ull;
    for (auto x : w) h = (h ^ x) * 0xBF58476D1CE4E5B9ull + (h >> 29);
    return h;
  }
};

/// What a copy carries about its shooter: enough to shoot it into a cell that has never seen
/// the shooter's own cell (self-contained: this is what would travel between machines).
struct ShooterGeometry {
  std::uint32_t id = 0;
  std::uint32_t home = 0;  // the shooter's cell
  Vec3 centroid, normal, origin;  // origin: the centroid offset along the normal (ray start)
  std::vector<double> x, y, z;
  [[nodiscard]] PolygonView view() const { return {x.data(), y.data(), z.data(), x.size()}; }
};

/// A portal mask: R×R texels on one face of the receiving cell (axis, side: -1 lo, +1 hi face);
/// a texel is 1 if the segment from the shooter to its centre is unoccluded up to that face.
struct FaceMap {
  int axis = 0, side = -1;
  Mask bits;
  // Refinement where the map has an edge: texel t with fine_index[t] != kNoFine carries 8×8
  // sub-texel bits in fine_bits[fine_index[t]] (bit su + kFine·sv).
  static constexpr std::uint32_t kNoFine = ~0u;
  std::vector<std::uint32_t> fine_index;
  std::vector<std::uint64_t> fine_bits;
};
constexpr int kFine = 8;  // sub-texels per side of a refined texel
using PortalSend = std::vector<std::pair<std::uint32_t, FaceMap>>;  // (neighbour cell, map)

/// A shot travelling between cells. Cells are reached in waves: wave d holds the cells at grid
/// (Manhattan) distance d from the shooter's cell. A straight ray from the shooter steps one cell
/// further away at every cell face it crosses, so every cell a texel's ray passes before a cell
/// of wave d lies in an earlier wave: when wave d is shot, the mask already holds all the
/// occlusion met on the way to it.
struct Shot {
  std::shared_ptr<const ShooterGeometry> shooter;
  std::array<double, 3> dB{};         // the shooter's unshot radiosity per band, W/m²
  std::array<double, 3> remaining{};  // W per band not yet received by any patch
  Mask mask;                          // texels unoccluded through the waves shot so far
  Mask closed;                        // texels the current wave's cells blocked
  std::map<std::uint32_t, Mask> next; // next wave: cell -> texels entering it
  std::map<std::uint32_t, std::vector<FaceMap>> portals, next_portals;  // portal masks by cell
  int pending = 0;                    // copies of the current wave still queued
};

struct Copy {
  std::uint32_t shot = 0;
};


/// What one cell does with one shooter's copies, built the first time and re-used: the mask a
/// shooter's copy brings to a given cell is the same at every shot (it only depends on geometry).
struct CopyList {
  std::vector<std::uint32_t> receiver;
  std::vector<double> fv;
  detail::RowSums sums;
  Mask closed;                                          // texels this cell blocks
  std::vector<std::pair<std::uint32_t, Mask>> forward;  // next cell -> texels entering it
  PortalSend portal_forward;
  bool left_scene = false;                              // some texels left the scene here
  bool stored = false;  // receivers kept within the row-cache budget (else rebuilt per copy)
};

struct LocalList {
  detail::Row row;
  bool forward_built = false;
  Mask open;                                            // front-hemisphere texels not blocked here
  std::vector<std::pair<std::uint32_t, Mask>> forward;
  PortalSend portal_forward;
  std::shared_ptr<const ShooterGeometry> geometry;
};

struct CellState {
  std::unique_ptr<RayCaster> rays;  // this cell's patches only
  std::vector<LocalList> local;     // per patch of the cell
  std::unordered_map<std::uint32_t, CopyList> copy_lists;  // by shooter id
  std::deque<Copy> queue;
  double unshot = 0;  // Σ ΔB·A over bands, exact as of the cell's last visit
};

/// Ray o + t·d against an axis-aligned box: entry and exit parameters and the exit face.
struct SlabHit {
  double tin = -INFINITY, tout = INFINITY;
  int axis = 0, dir = 1;        // exit face: axis and side (+1: the box's hi face)
  int in_axis = 0, in_dir = -1; // entry face
};
SlabHit slab(const Vec3& o, const Vec3& d, const Vec3& lo, const Vec3& hi) {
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

class Blocked {
 public:
  Blocked(const partition::FrozenScene& s, const BlockedOptions& o)
      : s_(s), o_(o), map_(o.mask_res), plane_eps_(tol::kPlaneSideRel * s.diagonal),
        off_(tol::kRayOffsetRel * s.diagonal) {}

  Expected<Solution> run() {
    const std::size_t n = s_.size();
    const int bands = s_.bands;
    Solution sol;
    sol.bands = bands;
    for (int b = 0; b < bands; ++b) {
      sol.radiosity[b].assign(n, 0.0);  // shot so far (see ShotState)
      sol.unshot[b] = s_.emission[b];
    }
    double emitted_total = 0;
    for (int b = 0; b < bands; ++b) {
      for (std::size_t i = 0; i < n; ++i) emitted_[b].add(s_.emission[b][i] * s_.area[i]);
      emitted_total += emitted_[b].value();
    }
    const auto t_start = Clock::now();
    cells_.resize(s_.cells.size());
    for (std::size_t l = 0; l < s_.cells.size(); ++l) {
      auto r = RayCaster::build(s_, s_.cells[l].begin, s_.cells[l].end);
      if (!r) return r.error();
      cells_[l].rays = std::make_unique<RayCaster>(std::move(r.value()));
      cells_[l].local.resize(s_.cells[l].size());
    }
    if (o_.visibility == CellVisibility::Exact && s_.cells.size() > 1) {
      auto r = RayCaster::build(s_);
      if (!r) return r.error();
      global_ = std::make_unique<RayCaster>(std::move(r.value()));
    }
    sol_ = &sol;
    power_.assign(n, 0.0);
    for (std::size_t i = 0; i < n; ++i) {
      double dB = 0;
      for (int b = 0; b < bands; ++b) dB += sol.unshot[b][i];
      power_[i] = dB * s_.area[i];
    }
    state_ = std::make_unique<detail::ShotState>(detail::ShotState{s_, sol.unshot, sol.radiosity, power_, bands});
    builder_ = std::make_unique<detail::RowBuilder>(s_, o_.cache_mb, o_.reuse_rays);
    for (std::size_t l = 0; l < s_.cells.size(); ++l)
      for (std::size_t i = s_.cells[l].begin; i < s_.cells[l].end; ++i)
        for (int b = 0; b < bands; ++b) cells_[l].unshot += sol.unshot[b][i] * s_.area[i];

    bool done = false;
    while (!done) {
      bool worked = false;
      for (std::uint32_t l = 0; l < cells_.size() && !done; ++l) {
        auto& cell = cells_[l];
        worked = worked || !cell.queue.empty();
        while (!cell.queue.empty()) {
          Copy c = std::move(cell.queue.front());
          cell.queue.pop_front();
          receive(l, c);
        }
        // LOOP1 within the cell: its patch with the largest unshot power.
        const auto& range = s_.cells[l];
        const auto [best, best_power, sum] = detail::select_shooter(power_, range.begin, range.end);
        cell.unshot = sum;
        double total = in_flight_;
        for (const auto& c : cells_) total += c.unshot;
        sol.unshot_fraction = emitted_total > 0 ? total / emitted_total : 0.0;
        if (sol.unshot_fraction < o_.tolerance) { sol.converged = true; done = true; break; }
        if (sol.shots >= o_.max_shots) { done = true; break; }
        if (best == range.end) continue;
        shoot_local(l, best);
        worked = true;
        ++sol.shots;
      }
      if (!done && !worked) { sol.converged = true; done = true; }  // nothing left anywhere
    }

    sol.stats.build_s = build_s_;
    sol.stats.shoot_s = since(t_start) - build_s_;
    std::array<double, 3> flight{};
    for (int b = 0; b < bands; ++b) {
      CompensatedSum f;
      for (const auto& sh : shots_)
        if (sh.pending > 0) f.add(sh.remaining[b]);
      flight[b] = f.value();
    }
    if (auto st = detail::finish_solution(s_, sol, emitted_, absorbed_, escaped_, flight); !st) return st.error();
    return sol;
  }

 private:
  /// Adds dB·fv to the listed receivers; returns the power they received, per band.
  std::array<double, 3> apply(const std::array<double, 3>& dB, const std::uint32_t* recv, const double* fv,
                              std::size_t count, const detail::RowSums& sums) {
    sol_->stats.receiver_updates += count;
    return detail::shoot_row(*state_, dB, recv, fv, count, sums, absorbed_);
  }

  /// Receivers of a shooter in cell l: parallel over the cell's 256-patch blocks, deterministic.
  /// Form factors as for the rows (detail::block_factors: SIMD classification and kernel); for
  /// each receiver with F > 0, `plan(from, to, reverse, org, dir, t0, t1)` (from the ray's offset
  /// endpoints on the receiver and the shooter; `reverse`: pair_ray would cast the whole segment
  /// from the shooter's end) either closes it (false) or names the segment org + t·dir, t in
  /// (t0, t1), that `caster` decides, a packet at a time.
  template <class Plan>
  void receivers(std::uint32_t l, const ShooterGeometry& g, const RayCaster& caster, Plan&& plan,
                 std::vector<std::uint32_t>& recv, std::vector<double>& fv) {
    const auto& range = s_.cells[l];
    const auto poly = g.view();
    std::vector<double> val(range.size(), 0.0);
    const std::size_t blocks = (range.size() + 255) / 256;
    std::vector<std::uint64_t> cast(blocks, 0);
    tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t blk) {
      const std::uint32_t b0 = range.begin + static_cast<std::uint32_t>(blk * 256);
      const std::uint32_t b1 = std::min<std::uint32_t>(range.end, b0 + 256);
      std::uint8_t cls[256];
      std::uint32_t idx[256];
      double F[256];
      // The shooter lives in another cell: no receiver of this block is skipped.
      const std::size_t m = detail::block_factors(s_, b0, b1, range.end, g.centroid, g.normal, poly, plane_eps_,
                                                  cls, idx, F);
      struct Rays {  // per thread: Vec3's initialisers would otherwise zero 12 KB per block
        Vec3 org[256], dir[256];
      };
      static thread_local Rays scratch;
      double t0[256], t1[256], hit_F[256];
      std::uint32_t hit[256];
      bool open[256];
      std::size_t n_rays = 0;
      for (std::size_t k = 0; k < m; ++k) {
        if (!(F[k] > 0)) continue;
        const std::uint32_t j = idx[k];
        Vec3 from, to;
        const bool sees_centroid = (cls[j - b0] & detail::kSeesCentroid) != 0;
        if (!detail::ray_endpoints(s_.centroid(j), s_.normal(j), g.centroid, g.normal, poly, sees_centroid, off_, from, to))
          continue;
        ++cast[blk];
        if (!plan(from, to, sees_centroid && g.id > j, scratch.org[n_rays], scratch.dir[n_rays], t0[n_rays], t1[n_rays])) continue;
        hit[n_rays] = j;
        hit_F[n_rays++] = F[k];
      }
      caster.unoccluded_many(scratch.org, scratch.dir, t0, t1, n_rays, open);
      for (std::size_t k = 0; k < n_rays; ++k)
        if (open[k]) val[hit[k] - range.begin] = hit_F[k];
    });
    for (auto c : cast) sol_->stats.rays += c;
    for (std::size_t k = 0; k < val.size(); ++k)
      if (val[k] > 0) {
        recv.push_back(static_cast<std::uint32_t>(range.begin + k));
        fv.push_back(val[k]);
      }
    sol_->stats.interactions += recv.size();
    sol_->stats.pairs_tested += recv.size();
  }

  /// Traces the texels of `open` (or, when null, every texel of the shooter's front hemisphere)
  /// whose central ray passes through cell l: those the cell's own patches block go to `closed`,
  /// the others are grouped by the neighbour cell they enter next; a texel leaving the scene's
  /// box just ends. `closed` and the returned open mask cover only texels passing through l.
  Mask trace_texels(std::uint32_t l, const ShooterGeometry& g, const Mask* open, Mask& closed,
                    std::vector<std::pair<std::uint32_t, Mask>>& forward, bool& any_left) {
    const auto& cell = s_.cells[l];
    const int T = map_.texels();
    std::vector<int> next(T, -3);  // -3: not traced, -2: blocked, -1: leaves the scene, else cell
    const bool origin_cell = open == nullptr;
    tbb::parallel_for(tbb::blocked_range<int>(0, T, 64), [&](const auto& r) {
      for (int t = r.begin(); t != r.end(); ++t) {
        const Vec3 d = map_.direction(t);
        if (origin_cell ? !(dot(d, g.normal) > 0) : !open->test(t)) continue;
        const SlabHit h = slab(g.origin, d, cell.lo, cell.hi);
        if (!origin_cell && !(h.tout > h.tin)) continue;  // this texel's ray misses the cell
        // Extend by the ray offset both ways so a patch lying exactly in a cell face is seen.
        const double t0 = origin_cell ? 0.0 : std::max(0.0, h.tin - off_), t1 = h.tout + off_;
        if (!cells_[l].rays->unoccluded(g.origin, d, t0, t1)) { next[t] = -2; continue; }
        auto ijk = coords(l);
        ijk[h.axis] += h.dir;
        if (ijk[h.axis] < 0 || ijk[h.axis] >= s_.grid[h.axis]) { next[t] = -1; continue; }
        next[t] = ijk[0] + s_.grid[0] * (ijk[1] + s_.grid[1] * ijk[2]);
      }
    });
    std::map<std::uint32_t, Mask> groups;
    Mask still_open(T);
    closed = Mask(T);
    any_left = false;
    for (int t = 0; t < T; ++t) {
      if (next[t] == -3) continue;
      ++sol_->stats.mask_rays;
      if (next[t] == -2) { closed.set(t); continue; }
      still_open.set(t);
      if (next[t] == -1) { any_left = true; continue; }
      groups.try_emplace(static_cast<std::uint32_t>(next[t]), T).first->second.set(t);
    }
    for (auto& [c, m] : groups) forward.emplace_back(c, std::move(m));
    return still_open;
  }

  bool portal_mode() const {
    return o_.visibility == CellVisibility::Masks && o_.mask_kind == MaskKind::Portal;
  }

  /// Texel of point p on a face of cell l perpendicular to `axis`.
  int face_texel(std::uint32_t l, int axis, const Vec3& p) const {
    const auto& c = s_.cells[l];
    const int R = o_.mask_res, u = (axis + 1) % 3, v = (axis + 2) % 3;
    auto index = [&](int k) {
      const double e = c.hi[k] - c.lo[k];
      return e > 0 ? std::clamp(static_cast<int>((p[k] - c.lo[k]) / e * R), 0, R - 1) : 0;
    };
    return index(u) + R * index(v);
  }

  /// Is the way from the shooter open up to point p, where it enters cell l through the face
  /// (axis, side)? `in` are the portal masks the cell received; null in the shooter's own cell.
  bool portal_open(const std::vector<FaceMap>* in, std::uint32_t l, int axis, int side, const Vec3& p) const {
    if (!in) return true;
    for (const auto& f : *in) {
      if (f.axis != axis || f.side != side) continue;
      const auto& c = s_.cells[l];
      const int R = o_.mask_res, u = (axis + 1) % 3, v = (axis + 2) % 3;
      double fu = 0, fv = 0;
      if (c.hi[u] > c.lo[u]) fu = std::clamp((p[u] - c.lo[u]) / (c.hi[u] - c.lo[u]) * R, 0.0, R - 1e-9);
      if (c.hi[v] > c.lo[v]) fv = std::clamp((p[v] - c.lo[v]) / (c.hi[v] - c.lo[v]) * R, 0.0, R - 1e-9);
      const int iu = static_cast<int>(fu), iv = static_cast<int>(fv), t = iu + R * iv;
      if (!f.fine_index.empty() && f.fine_index[t] != FaceMap::kNoFine) {
        const int su = std::min(kFine - 1, static_cast<int>((fu - iu) * kFine));
        const int sv = std::min(kFine - 1, static_cast<int>((fv - iv) * kFine));
        return (f.fine_bits[f.fine_index[t]] >> (su + kFine * sv)) & 1u;
      }
      return f.bits.test(t);
    }
    return false;  // no light came in through that face
  }

  /// The portal masks cell l sends on: one per face leading one cell further from the shooter's
  /// cell. Texel centres q on the face are tested: the segment shooter -> q must be open where it
  /// entered l (the masks `in`) and through l's own patches. Faces on the scene's boundary send
  /// nothing (`any_boundary`); `any_interior` says whether there was a neighbour to send to.
  PortalSend portal_exits(std::uint32_t l, const ShooterGeometry& g, const std::vector<FaceMap>* in,
                          bool& any_interior) {
    const auto me = coords(l), home = coords(g.home);
    const int R = o_.mask_res, T = R * R;
    const auto& box = s_.cells[l];
    PortalSend out;
    any_interior = false;
    for (int a = 0; a < 3; ++a)
      for (int side : {-1, 1}) {
        if (me[a] != home[a] && (me[a] > home[a]) != (side > 0)) continue;  // faces the shooter
        auto nb = me;
        nb[a] += side;
        if (nb[a] < 0 || nb[a] >= s_.grid[a]) continue;  // light through here leaves the scene
        any_interior = true;
        const int u = (a + 1) % 3, v = (a + 2) % 3;
        FaceMap fm;
        fm.axis = a;
        fm.side = -side;  // as the neighbour sees it
        fm.bits = Mask(T);
        // Trace the point at texel coordinates (fu, fv) on the face: 1 if open, 0 if not, -1 if
        // it is behind the shooter (not traced).
        auto trace = [&](double fu, double fv, std::uint64_t& rays) -> int {
          double c[3];
          c[a] = side > 0 ? box.hi[a] : box.lo[a];
          c[u] = box.lo[u] + (box.hi[u] - box.lo[u]) * fu / R;
          c[v] = box.lo[v] + (box.hi[v] - box.lo[v]) * fv / R;
          const Vec3 d = Vec3{c[0], c[1], c[2]} - g.origin;
          const double len = length(d);
          if (!(len > 0)) return -1;
          double t0 = 0;
          if (!in) {
            if (!(dot(d, g.normal) > 0)) return -1;  // behind the shooter
          } else {
            const SlabHit h = slab(g.origin, d, box.lo, box.hi);
            if (!portal_open(in, l, h.in_axis, h.in_dir, g.origin + d * h.tin)) return 0;
            t0 = std::max(0.0, h.tin - off_ / len);
          }
          ++rays;
          // Reach a little past the face so a patch lying exactly in it is tested too.
          return cells_[l].rays->unoccluded(g.origin, d, t0, 1.0 + off_ / len) ? 1 : 0;
        };
        std::vector<int> open(T, 0);
        const std::size_t blocks = (T + 31) / 32;
        std::vector<std::uint64_t> rays(blocks, 0);
        tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t blk) {
          for (int t = static_cast<int>(blk * 32); t < std::min(T, static_cast<int>(blk * 32 + 32)); ++t)
            open[t] = trace((t % R) + 0.5, (t / R) + 0.5, rays[blk]);
        });
        // Refine texels on an edge of the map (a neighbour disagrees) into kFine × kFine sub-texels.
        std::vector<std::uint64_t> fine(T, 0);
        std::vector<char> refine(T, 0);
        if (o_.mask_refine) {
          for (int t = 0; t < T; ++t) {
            const int iu = t % R, iv = t / R;
            for (int dv = -1; dv <= 1 && !refine[t]; ++dv)
              for (int du = -1; du <= 1; ++du) {
                const int nu = iu + du, nv = iv + dv;
                if (nu < 0 || nv < 0 || nu >= R || nv >= R) continue;
                if ((open[nu + R * nv] == 1) != (open[t] == 1)) { refine[t] = 1; break; }
              }
          }
          tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t blk) {
            for (int t = static_cast<int>(blk * 32); t < std::min(T, static_cast<int>(blk * 32 + 32)); ++t) {
              if (!refine[t]) continue;
              std::uint64_t bits = 0;
              for (int sv = 0; sv < kFine; ++sv)
                for (int su = 0; su < kFine; ++su)
                  if (trace((t % R) + (su + 0.5) / kFine, (t / R) + (sv + 0.5) / kFine, rays[blk]) == 1)
                    bits |= std::uint64_t{1} << (su + kFine * sv);
              fine[t] = bits;
            }
          });
        }
        for (auto r : rays) sol_->stats.mask_rays += r;
        bool any = false;
        for (int t = 0; t < T; ++t) {
          if (refine[t]) {
            if (fm.fine_index.empty()) fm.fine_index.assign(T, FaceMap::kNoFine);
            fm.fine_index[t] = static_cast<std::uint32_t>(fm.fine_bits.size());
            fm.fine_bits.push_back(fine[t]);
            any = any || fine[t] != 0;
          }
          if (open[t] == 1) { fm.bits.set(t); any = true; }
        }
        if (any) out.emplace_back(static_cast<std::uint32_t>(nb[0] + s_.grid[0] * (nb[1] + s_.grid[1] * nb[2])), std::move(fm));
      }
    return out;
  }

  std::array<int, 3> coords(std::uint32_t l) const {
    const int c = static_cast<int>(l);
    return {c % s_.grid[0], (c / s_.grid[0]) % s_.grid[1], c / (s_.grid[0] * s_.grid[1])};
  }

  void shoot_local(std::uint32_t l, std::size_t i) {
    auto& cell = cells_[l];
    auto& list = cell.local[i - s_.cells[l].begin];
    const Vec3 ci = s_.centroid(i), ni = s_.normal(i);
    const auto poly = detail::polygon_of(s_, i);
    auto& row = list.row;
    if (!row.stored) {
      // LOOP2 within the cell: receivers in this cell only, its own rays. A segment between two
      // points of a convex cell stays in the cell, so the cell's own patches are all that can
      // block it.
      const auto t0 = Clock::now();
      builder_->build(i, s_.cells[l].begin, s_.cells[l].end, *cell.rays, row, sol_->stats);
      build_s_ += since(t0);
    } else {
      ++sol_->stats.cache_hits;
    }
    // LOOP3: shoot into the cell's own patches.
    const auto dB = detail::take_unshot(*state_, i);
    std::array<double, 3> power{};
    for (int b = 0; b < s_.bands; ++b) power[b] = dB[b] * s_.area[i];
    const auto got = apply(dB, row.receiver, row.fv, row.count, row.sums);
    if (!row.stored) row.clear();
    // What the cell's receivers reflect stays unshot in this cell: re-sum the cell exactly.
    double sum = 0;
    for (std::size_t k = s_.cells[l].begin; k < s_.cells[l].end; ++k) sum += power_[k];
    cell.unshot = sum;

    // Copies of the shot to the cells its light enters (Figure 3, lines 24-25).
    if (!list.geometry) {
      auto g = std::make_shared<ShooterGeometry>();
      g->id = static_cast<std::uint32_t>(i);
      g->home = l;
      g->centroid = ci;
      g->normal = ni;
      g->origin = ci + ni * off_;
      g->x.assign(poly.x, poly.x + poly.count);
      g->y.assign(poly.y, poly.y + poly.count);
      g->z.assign(poly.z, poly.z + poly.count);
      list.geometry = std::move(g);
    }
    if (!list.forward_built) {
      const auto t0 = Clock::now();
      if (o_.visibility == CellVisibility::Exact) {
        for (std::uint32_t m = 0; m < cells_.size(); ++m)
          if (m != l && s_.cells[m].size() > 0) list.forward.emplace_back(m, Mask{});
      } else if (portal_mode()) {
        bool interior = false;
        list.portal_forward = portal_exits(l, *list.geometry, nullptr, interior);
      } else {
        bool left = false;
        Mask closed;
        list.open = trace_texels(l, *list.geometry, nullptr, closed, list.forward, left);
      }
      list.forward_built = true;
      build_s_ += since(t0);
    }
    Shot shot;
    shot.shooter = list.geometry;
    shot.dB = dB;
    for (int b = 0; b < s_.bands; ++b) shot.remaining[b] = power[b] - got[b];
    if (list.forward.empty() && list.portal_forward.empty()) {
      for (int b = 0; b < s_.bands; ++b) escaped_[b].add(shot.remaining[b]);
      return;
    }
    const auto id = static_cast<std::uint32_t>(shots_.size());
    for (int b = 0; b < s_.bands; ++b) in_flight_ += shot.remaining[b];
    shot.mask = list.open;
    for (const auto& [m, fm] : list.portal_forward) shot.portals[m].push_back(fm);
    shots_.push_back(std::move(shot));
    for (const auto& [m, texels] : list.forward) send(id, m);
    for (const auto& [m, maps] : shots_[id].portals) send(id, m);
  }

  void send(std::uint32_t shot, std::uint32_t cell) {
    cells_[cell].queue.push_back(Copy{shot});
    ++shots_[shot].pending;
    ++sol_->stats.copies_forwarded;
  }

  CopyList& copy_list(std::uint32_t l, const Shot& shot) {
    const ShooterGeometry& g = *shot.shooter;
    auto it = cells_[l].copy_lists.find(g.id);
    if (it != cells_[l].copy_lists.end() && it->second.stored) {
      ++sol_->stats.copy_cache_hits;
      return it->second;
    }
    const bool known = it != cells_[l].copy_lists.end();  // maps known, receivers not stored
    const auto t0 = Clock::now();
    CopyList fresh;
    CopyList& e = known ? it->second : fresh;
    const auto& box = s_.cells[l];
    const bool exact = o_.visibility == CellVisibility::Exact;
    const bool portal = portal_mode();
    const std::vector<FaceMap>* in = nullptr;
    if (portal) {
      auto it = shot.portals.find(l);
      static const std::vector<FaceMap> none;
      in = it != shot.portals.end() ? &it->second : &none;
    }
    const RayCaster& caster = exact ? *global_ : *cells_[l].rays;
    receivers(l, g, caster, [&](const Vec3& from, const Vec3& to, bool reverse, Vec3& org, Vec3& dir, double& tn,
                                double& tf) {
      tf = 1.0;
      if (exact) {  // the whole pair's segment, cast in pair_ray's direction
        org = reverse ? to : from;
        dir = reverse ? from - to : to - from;
        tn = 0.0;
        return true;
      }
      const Vec3 d = from - to;  // shooter -> receiver
      if (portal) {
        const SlabHit h = slab(to, d, box.lo, box.hi);
        if (!portal_open(in, l, h.in_axis, h.in_dir, to + d * h.tin)) return false;
        org = to;
        dir = d;
        tn = std::max(0.0, h.tin - off_ / length(d));
        return true;
      }
      // The mask says whether the way from the shooter to this cell is open; this cell's own
      // patches decide the rest, from where the ray enters the cell.
      if (!shot.mask.test(map_.texel(d))) return false;
      const SlabHit h = slab(to, d, box.lo, box.hi);
      org = to;
      dir = d;
      tn = std::max(0.0, h.tin - off_ / length(d));
      return true;
    }, e.receiver, e.fv);
    e.sums = detail::row_sums(s_, e.receiver.data(), e.fv.data(), e.receiver.size());
    ++sol_->stats.cache_misses;
    if (known) {
      build_s_ += since(t0);
      return it->second;
    }
    if (portal) {
      bool interior = false;
      e.portal_forward = portal_exits(l, g, in, interior);
      e.left_scene = !interior;
    } else if (!exact) {
      trace_texels(l, g, &shot.mask, e.closed, e.forward, e.left_scene);
    }
    e.stored = builder_->reserve(e.receiver.size() * (sizeof(std::uint32_t) + sizeof(double)), sol_->stats);
    build_s_ += since(t0);
    return cells_[l].copy_lists.emplace(g.id, std::move(e)).first->second;
  }

  void receive(std::uint32_t l, const Copy& c) {
    ++sol_->stats.copies_processed;
    CopyList& e = copy_list(l, shots_[c.shot]);
    Shot& shot = shots_[c.shot];
    const auto got = apply(shot.dB, e.receiver.data(), e.fv.data(), e.receiver.size(), e.sums);
    if (!e.stored) {  // over the budget: free the receivers, keep the (small) masks
      std::vector<std::uint32_t>().swap(e.receiver);  // not `= {}`, which keeps the capacity
      std::vector<double>().swap(e.fv);
    }
    for (int b = 0; b < s_.bands; ++b) {
      shot.remaining[b] -= got[b];
      in_flight_ -= got[b];
    }
    if (portal_mode()) {
      for (const auto& [m, fm] : e.portal_forward) shot.next_portals[m].push_back(fm);
      if (e.portal_forward.empty()) {
        if (e.left_scene) ++sol_->stats.copies_left_scene;
        else ++sol_->stats.copies_stopped;  // Figure 3, line 24: every mask is all zero
      }
    } else if (o_.visibility == CellVisibility::Masks) {
      if (shot.closed.w.empty()) shot.closed = Mask(map_.texels());
      for (std::size_t k = 0; k < e.closed.w.size(); ++k) shot.closed.w[k] |= e.closed.w[k];
      for (const auto& [m, texels] : e.forward) {
        auto& into = shot.next.try_emplace(m, map_.texels()).first->second;
        for (std::size_t k = 0; k < texels.w.size(); ++k) into.w[k] |= texels.w[k];
      }
      if (e.forward.empty()) {
        if (e.left_scene) ++sol_->stats.copies_left_scene;
        else ++sol_->stats.copies_stopped;  // Figure 3, line 24: nothing left to forward
      }
    }
    if (--shot.pending > 0) return;
    // The wave is complete: fold its occlusion into the mask and send the next wave.
    if (!shot.closed.w.empty())
      for (std::size_t k = 0; k < shot.mask.w.size(); ++k) shot.mask.w[k] &= ~shot.closed.w[k];
    shot.closed = Mask{};
    auto next = std::move(shot.next);
    shot.next.clear();
    shot.portals = std::move(shot.next_portals);
    shot.next_portals.clear();
    for (const auto& [m, texels] : next) send(c.shot, m);
    for (const auto& [m, maps] : shots_[c.shot].portals) send(c.shot, m);
    if (shots_[c.shot].pending == 0) {  // no wave left: what no patch received has left the scene
      Shot& done = shots_[c.shot];
      for (int b = 0; b < s_.bands; ++b) {
        escaped_[b].add(done.remaining[b]);
        in_flight_ -= done.remaining[b];
        done.remaining[b] = 0;
      }
      done.mask = Mask{};
      done.portals.clear();
      done.shooter.reset();
    }
  }

  const partition::FrozenScene& s_;
  BlockedOptions o_;
  OctahedralMap map_;
  double plane_eps_, off_;
  std::vector<CellState> cells_;
  std::unique_ptr<RayCaster> global_;
  std::vector<Shot> shots_;
  std::vector<double> power_;  // Σ_b ΔB_b · A per patch
  std::unique_ptr<detail::ShotState> state_;
  std::unique_ptr<detail::RowBuilder> builder_;
  Solution* sol_ = nullptr;
  std::array<CompensatedSum, 3> emitted_, absorbed_, escaped_;
  double in_flight_ = 0;  // Σ over bands, W
  double build_s_ = 0;
};

}  // namespace

Expected<Solution> solve_blocked(const partition::FrozenScene& scene, const BlockedOptions& options) {
  if (!(options.tolerance >= 0) || !std::isfinite(options.tolerance))
    return bad_input("", 0, "--tolerance must be a finite number >= 0");
  if (options.mask_res < 2 || options.mask_res > 1024)
    return bad_input("", 0, "--mask-res must be in [2, 1024]");
  return Blocked(scene, options).run();
}

}  // namespace cellrad::solver
