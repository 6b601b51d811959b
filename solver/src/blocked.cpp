// The blocked solver (the paper's Figure 3): the schedule over the cells, for any visibility
// between them (cell_visibility.h).
#include <cellrad/solver/blocked.h>
#include <cellrad/solver/footprint.h>
#include <cellrad/solver/visibility.h>
#include <cellrad/solver/tolerances.h>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <unordered_map>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "coupling.h"
#include "exact_visibility.h"
#include "facing.h"
#include "octahedral_masks.h"
#include "polygon_masks.h"
#include "portal_masks.h"
#include "shooting_state.h"

namespace cellrad::solver {
namespace {

using detail::CellVisibilityStrategy;
using detail::CompensatedSum;
using detail::ShooterGeometry;
using Clock = std::chrono::steady_clock;

/// A shot travelling between cells, wave by wave (see the visibility's Wave).
template <class V>
struct Shot {
  std::shared_ptr<const ShooterGeometry> shooter;
  std::array<double, 3> dB{};         // the shooter's unshot radiosity per band, W/m²
  std::array<double, 3> remaining{};  // W per band not yet received by any patch
  typename V::Wave wave;
  int pending = 0;                    // copies of the current wave still queued
};

/// What one cell does with one shooter's copies, built the first time and re-used: the mask a
/// shooter's copy brings to a given cell is the same at every shot (it only depends on geometry).
template <class V>
struct CopyList {
  std::vector<std::uint32_t> receiver;
  std::vector<double> fv;
  detail::RowSums sums;
  typename V::Exits exits;
  bool stored = false;    // receivers and exits kept in the cell's cache (else freed once shot)
  std::uint64_t tick = 0;  // its key in the cell's cache while stored
};

/// A patch's own shots: its row within its cell and where its light leaves the cell.
template <class V>
struct LocalList {
  detail::Row row;          // stored: kept in the cell's cache (its scratch vectors hold it)
  std::uint64_t tick = 0;   // the row's key in the cell's cache while stored
  std::optional<typename V::Exits> exits;
  std::shared_ptr<const ShooterGeometry> geometry;
};

/// A cell's row cache: its own rows and the copy lists it received, within its share of the
/// budget; when a new list does not fit, the least recently shot are dropped first (rebuilt,
/// identically, at their next shot).
struct CellCache {
  struct Entry {
    bool local;        // a row of the cell's own patch (else a copy list)
    std::uint32_t id;  // the patch, or the copy's shooter
    std::uint64_t bytes;
  };
  std::map<std::uint64_t, Entry> by_last_shot;  // tick of the last shot -> list
  std::uint64_t share = 0;  // for the lists: the budget's share by patch count less the pair table
  std::uint64_t used = 0, peak = 0, dropped = 0;
};

/// Bytes of a list's exits (the masks it keeps), for the report.
std::uint64_t exits_bytes(const detail::PortalMasks::Exits& e) {
  std::uint64_t b = e.forward.capacity() * sizeof(e.forward[0]);
  for (const auto& [cell, map] : e.forward)
    b += map.bits.w.capacity() * 8 + map.fine_index.capacity() * 4 + map.fine_bits.capacity() * 8;
  return b;
}
std::uint64_t exits_bytes(const detail::OctahedralMasks::Exits& e) {
  std::uint64_t b = (e.open.w.capacity() + e.closed.w.capacity()) * 8 + e.forward.capacity() * sizeof(e.forward[0]);
  for (const auto& [cell, mask] : e.forward) b += mask.w.capacity() * 8;
  return b;
}
std::uint64_t exits_bytes(const detail::PolygonMasks::Exits& e) {
  std::uint64_t b = e.forward.capacity() * sizeof(e.forward[0]);
  for (const auto& [cell, face] : e.forward) {
    b += face.pieces.capacity() * sizeof(face.pieces[0]);
    for (const auto& p : face.pieces) b += p.capacity() * sizeof(detail::P2);
  }
  return b;
}
std::uint64_t exits_bytes(const detail::ExactVisibility::Exits& e) { return e.capacity() * sizeof(e[0]); }

template <class V>
struct CellState {
  CellCache cache;
  std::vector<LocalList<V>> local;                            // per patch of the cell
  std::unordered_map<std::uint32_t, CopyList<V>> copy_lists;  // by shooter id
  std::deque<std::uint32_t> queue;                            // shots with a copy waiting here
  double unshot = 0;  // Σ ΔB·A over bands, exact as of the cell's last visit
  double best = 0;    // its best patch's unshot power as it left its last visit
};

/// Each iteration visits the cells in order. In cell l: first the queued copies from other cells
/// are shot into l's patches; then l's patch with the largest unshot power shoots into l's own
/// patches, and copies of its shot go to the cells its light enters (V decides which, and what
/// they still see). Copies, and the interaction lists they build, live in the receiving cell.
template <CellVisibilityStrategy V>
class Schedule {
 public:
  Schedule(const partition::FrozenScene& s, const BlockedOptions& o, const std::vector<RayCaster>& cell_rays, V& vis,
           const OccluderSet* shadows)
      : s_(s), o_(o), cell_rays_(cell_rays), vis_(vis), plane_eps_(tol::kPlaneSideRel * s.diagonal),
        off_(tol::kRayOffsetRel * s.diagonal), run_(s), builder_(s, o.cache_mb, o.reuse_rays, shadows),
        shadows_(shadows) {
    builder_.leave_rows_to_caller();
    cells_.resize(s_.cells.size());
    // The budget split by patch count; the rows get a cell's share less the pair table its rows
    // may claim (set aside from the start: it is claimed at the cell's first own shot, often
    // after copies from other cells have filled the cache).
    const double budget = (o.cache_mb < 0 ? default_cache_mb() : o.cache_mb) * 1024.0 * 1024.0;
    const bool pair_tables = o.reuse_rays && !shadows;
    for (std::size_t l = 0; l < s_.cells.size(); ++l) {
      const std::uint32_t n = s_.cells[l].size();
      const auto share = static_cast<std::uint64_t>(budget * double(n) / double(s_.size()));
      const std::uint64_t table = pair_tables ? detail::PairVisibility::bytes_for(n) : 0;
      cells_[l].cache.share = share - std::min(share, table);
    }
    for (std::size_t l = 0; l < s_.cells.size(); ++l) {
      cells_[l].local.resize(s_.cells[l].size());
      for (std::size_t i = s_.cells[l].begin; i < s_.cells[l].end; ++i)
        for (int b = 0; b < s_.bands; ++b) cells_[l].unshot += run_.sol.unshot[b][i] * s_.area[i];
    }
  }

  Expected<Solution> run() {
    const auto t_start = Clock::now();
    auto& sol = run_.sol;
    bool done = false, all_cells = false;
    while (!done) {
      bool worked = false, held_back = false;
      for (std::uint32_t l = 0; l < cells_.size() && !done; ++l) {
        auto& cell = cells_[l];
        worked = worked || !cell.queue.empty();
        while (!cell.queue.empty()) {
          const std::uint32_t shot = cell.queue.front();
          cell.queue.pop_front();
          receive(l, shot);
        }
        // LOOP1 within the cell: its patch with the largest unshot power.
        const auto& range = s_.cells[l];
        const auto [best, best_power, sum] = detail::select_shooter(run_.power, range.begin, range.end);
        cell.unshot = sum;
        cell.best = best_power;
        double total = in_flight_, top = 0;
        for (const auto& c : cells_) {
          total += c.unshot;
          top = std::max(top, c.best);
        }
        sol.unshot_fraction = run_.fraction(total);
        if (sol.unshot_fraction < o_.tolerance) { sol.converged = true; done = true; break; }
        if (sol.shots >= o_.max_shots) { done = true; break; }
        if (run_.poll(o_.monitor, [this] { return flight(); })) { done = true; break; }
        if (best == range.end) continue;
        // Only shots within kBlockedShootFraction of the largest: `top` never overstates the largest
        // (a cell's best is as of its last visit, and only grows until its next).
        if (!all_cells && best_power < tol::kBlockedShootFraction * top) { held_back = true; continue; }
        shoot_local(l, best);
        // A cell's powers change only while it is visited (copies wait in its queue): its best
        // after the shot holds until its next visit, when copies can only have raised it.
        cell.best = detail::select_shooter(run_.power, range.begin, range.end).best_power;
        worked = true;
        ++sol.shots;
      }
      if (!done && !worked) {
        if (held_back && !all_cells) { all_cells = true; continue; }  // a sweep without the threshold
        sol.converged = true;  // nothing left anywhere
        done = true;
      }
      all_cells = false;
    }
    auto out = run_.finish(t_start, build_s_, flight());
    if (out) {
      out->cells = memory();
      out->stats.cache_bytes = 0;
      for (const auto& m : out->cells) out->stats.cache_bytes += m.rows;
    }
    return out;
  }

 private:
  /// Drops cell l's least recently shot lists until `bytes` more fit its share; false (nothing
  /// dropped) when they cannot fit even in an empty cache.
  bool make_room(std::uint32_t l, std::uint64_t bytes) {
    auto& cell = cells_[l];
    auto& c = cell.cache;
    const std::uint64_t share = c.share;
    if (bytes > share) return false;
    while (c.used + bytes > share && !c.by_last_shot.empty()) {
      const auto [tick, e] = *c.by_last_shot.begin();
      c.by_last_shot.erase(c.by_last_shot.begin());
      c.used -= e.bytes;
      ++c.dropped;
      if (e.local) {  // the row and the shooter's exits, rebuilt (identically) at its next shot
        auto& list = cell.local[e.id - s_.cells[l].begin];
        list.row.clear();
        list.row.stored = false;
        list.exits.reset();
      } else {
        cell.copy_lists.erase(e.id);  // receivers and exits alike
      }
    }
    return c.used + bytes <= share;
  }

  /// Keeps a just-built list of `count` entries and its exits (`exit_bytes`) in cell l's cache if
  /// they fit; returns its tick (0: not kept).
  std::uint64_t keep(std::uint32_t l, bool local, std::uint32_t id, std::size_t count, std::uint64_t exit_bytes) {
    const std::uint64_t bytes = count * (sizeof(std::uint32_t) + sizeof(double)) + exit_bytes;
    auto& c = cells_[l].cache;
    if (!make_room(l, bytes)) {
      ++run_.sol.stats.cache_rows_unstored;
      return 0;
    }
    c.used += bytes;
    c.peak = std::max(c.peak, c.used);
    c.by_last_shot.emplace(++tick_, CellCache::Entry{local, id, bytes});
    return tick_;
  }

  /// A cached list was shot again: it becomes cell l's most recently shot.
  std::uint64_t touch(std::uint32_t l, std::uint64_t tick) {
    auto& c = cells_[l].cache;
    auto node = c.by_last_shot.extract(tick);
    node.key() = ++tick_;
    c.by_last_shot.insert(std::move(node));
    return tick_;
  }

  std::vector<CellMemory> memory() const {
    std::vector<CellMemory> out(cells_.size());
    for (std::uint32_t l = 0; l < cells_.size(); ++l) {
      const auto& r = s_.cells[l];
      const auto& cell = cells_[l];
      auto& m = out[l];
      m.patches = r.size();
      std::size_t corners = 0;
      for (auto i = r.begin; i < r.end; ++i) corners += s_.corners(i);
      m.geometry = r.size() == 0 ? 0 : r.size() * bytes_per_patch(double(corners) / double(r.size()));
      m.rows_peak = cell.cache.peak;
      m.row_share = cell.cache.share;
      m.pair_table = builder_.pair_table_bytes(r.begin, r.end);
      m.rows_dropped = cell.cache.dropped;
      // Exits exist only with a stored list (the cache counts them with its entries).
      for (const auto& list : cell.local)
        if (list.exits) m.masks += exits_bytes(*list.exits);
      for (const auto& [id, list] : cell.copy_lists) m.masks += exits_bytes(list.exits);
      m.rows = cell.cache.used - std::min(cell.cache.used, m.masks);
    }
    return out;
  }

  /// W per band of the shots whose copies are still travelling.
  std::array<double, 3> flight() const {
    std::array<double, 3> f{};
    for (int b = 0; b < s_.bands; ++b) {
      CompensatedSum sum;
      for (const auto& sh : shots_)
        if (sh.pending > 0) sum.add(sh.remaining[b]);
      f[b] = sum.value();
    }
    return f;
  }

  /// Adds dB·fv to the listed receivers; returns the power they received, per band.
  std::array<double, 3> apply(const std::array<double, 3>& dB, const std::uint32_t* recv, const double* fv,
                              std::size_t count, const detail::RowSums& sums) {
    run_.sol.stats.receiver_updates += count;
    return detail::shoot_row(run_.shots, dB, recv, fv, count, sums, run_.absorbed);
  }

  /// Receivers of a shooter from another cell in cell l: parallel over the cell's 256-patch
  /// blocks, deterministic. Form factors as for the rows (detail::block_factors: SIMD
  /// classification and kernel); for each receiver with F > 0, the visibility's plan either
  /// closes it or names the segment its caster decides, a packet at a time.
  void receivers(std::uint32_t l, const ShooterGeometry& g, const typename V::Wave& wave,
                 std::vector<std::uint32_t>& recv, std::vector<double>& fv) {
    const auto& range = s_.cells[l];
    const auto poly = g.view();
    const auto plan = vis_.plan(l, wave);
    const RayCaster& caster = vis_.caster(l);
    std::vector<double> val(range.size(), 0.0);
    const std::size_t blocks = (range.size() + 255) / 256;
    std::vector<std::uint64_t> cast(blocks, 0);
    std::vector<SolveStats> shadow_stats(shadows_ ? blocks : 0);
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
      if (shadows_) {  // exact shadows: the pair's F·V exactly as the standard solver's row has it
        static thread_local detail::PairShadowScratch shadow_scratch;
        SolveStats& st = shadow_stats[blk];
        for (std::size_t k = 0; k < m; ++k)
          if (F[k] > 0)
            val[idx[k] - range.begin] =
                detail::exact_shadow_fv(s_, *shadows_, idx[k], g.id, poly, F[k], plane_eps_, shadow_scratch, st);
        return;
      }
      for (std::size_t k = 0; k < m; ++k) {
        if (!(F[k] > 0)) continue;
        const std::uint32_t j = idx[k];
        Vec3 from, to;
        const bool sees_centroid = (cls[j - b0] & detail::kSeesCentroid) != 0;
        if (!detail::ray_endpoints(s_.centroid(j), s_.normal(j), g.centroid, g.normal, poly, sees_centroid, off_,
                                   from, to))
          continue;
        ++cast[blk];
        // `reverse`: pair_ray would cast the pair's whole segment from the shooter's end.
        if (!plan(from, to, sees_centroid && g.id > j, scratch.org[n_rays], scratch.dir[n_rays], t0[n_rays],
                  t1[n_rays]))
          continue;
        hit[n_rays] = j;
        hit_F[n_rays++] = F[k];
      }
      caster.unoccluded_many(scratch.org, scratch.dir, t0, t1, n_rays, open);
      for (std::size_t k = 0; k < n_rays; ++k)
        if (open[k]) val[hit[k] - range.begin] = hit_F[k];
    });
    auto& stats = run_.sol.stats;
    for (auto c : cast) stats.rays += c;
    std::uint64_t exact_pairs = 0;
    for (const auto& t : shadow_stats) {
      detail::add_shadow_counts(stats, t);
      exact_pairs += t.shadow_empty_shaft + t.shadow_unoccluded + t.shadow_covered + t.shadow_partial;
    }
    for (std::size_t k = 0; k < val.size(); ++k)
      if (val[k] > 0) {
        recv.push_back(static_cast<std::uint32_t>(range.begin + k));
        fv.push_back(val[k]);
      }
    stats.interactions += recv.size();
    // Exact shadows: every facing pair tested (as the rows count them); rays: the open ones
    // (the meaning this counter has had for copies).
    stats.pairs_tested += shadows_ ? exact_pairs : recv.size();
  }

  std::shared_ptr<const ShooterGeometry> geometry_of(std::uint32_t l, std::size_t i) const {
    const Vec3 ci = s_.centroid(i), ni = s_.normal(i);
    const auto poly = detail::polygon_of(s_, i);
    auto g = std::make_shared<ShooterGeometry>();
    g->id = static_cast<std::uint32_t>(i);
    g->home = l;
    g->centroid = ci;
    g->normal = ni;
    g->origin = ci + ni * off_;
    g->x.assign(poly.x, poly.x + poly.count);
    g->y.assign(poly.y, poly.y + poly.count);
    g->z.assign(poly.z, poly.z + poly.count);
    return g;
  }

  /// Patch i of cell l shoots into the cell's own patches (LOOP2 and LOOP3 within the cell), and
  /// the rest of its light is copied to the cells it enters (Figure 3, lines 24-25).
  void shoot_local(std::uint32_t l, std::size_t i) {
    auto& cell = cells_[l];
    auto& list = cell.local[i - s_.cells[l].begin];
    auto& stats = run_.sol.stats;
    auto& row = list.row;
    if (!list.geometry) list.geometry = geometry_of(l, i);
    if (!list.exits) {
      const auto t0 = Clock::now();
      list.exits = vis_.origin_exits(l, *list.geometry, stats);
      build_s_ += detail::seconds_since(t0);
    }
    if (!row.stored) {
      // Receivers in this cell only, its own rays: a segment between two points of a convex
      // cell stays in the cell, so the cell's own patches are all that can block it.
      const auto t0 = Clock::now();
      builder_.build(i, s_.cells[l].begin, s_.cells[l].end, cell_rays_[l], row, stats);
      list.tick = keep(l, true, static_cast<std::uint32_t>(i), row.count, exits_bytes(*list.exits));
      row.stored = list.tick != 0;
      build_s_ += detail::seconds_since(t0);
    } else {
      ++stats.cache_hits;
      list.tick = touch(l, list.tick);
    }
    const auto dB = detail::take_unshot(run_.shots, i);
    std::array<double, 3> power{};
    for (int b = 0; b < s_.bands; ++b) power[b] = dB[b] * s_.area[i];
    const auto got = apply(dB, row.receiver, row.fv, row.count, row.sums);
    if (!row.stored) row.clear();
    // What the cell's receivers reflect stays unshot in this cell: re-sum the cell exactly.
    double sum = 0;
    for (std::size_t k = s_.cells[l].begin; k < s_.cells[l].end; ++k) sum += run_.power[k];
    cell.unshot = sum;

    Shot<V> shot;
    shot.shooter = list.geometry;
    shot.dB = dB;
    for (int b = 0; b < s_.bands; ++b) shot.remaining[b] = power[b] - got[b];
    const auto first_wave = vis_.start(*list.exits, shot.wave);
    if (!row.stored) list.exits.reset();  // outside the budget: rebuilt at the next shot
    if (first_wave.empty()) {
      for (int b = 0; b < s_.bands; ++b) run_.escaped[b].add(shot.remaining[b]);
      return;
    }
    const auto id = static_cast<std::uint32_t>(shots_.size());
    for (int b = 0; b < s_.bands; ++b) in_flight_ += shot.remaining[b];
    shots_.push_back(std::move(shot));
    for (const auto m : first_wave) send(id, m);
  }

  void send(std::uint32_t shot, std::uint32_t cell) {
    cells_[cell].queue.push_back(shot);
    ++shots_[shot].pending;
    ++run_.sol.stats.copies_forwarded;
  }

  /// Cell l's list for the shooter of `shot`: cached, or built (receivers, then where the light
  /// goes next) and kept within the row-cache budget.
  CopyList<V>& copy_list(std::uint32_t l, const Shot<V>& shot) {
    const ShooterGeometry& g = *shot.shooter;
    auto& stats = run_.sol.stats;
    // A list in the map is stored (receivers and exits within the budget): unstored ones are
    // erased once shot, dropped ones when dropped.
    auto it = cells_[l].copy_lists.find(g.id);
    if (it != cells_[l].copy_lists.end()) {
      ++stats.copy_cache_hits;
      it->second.tick = touch(l, it->second.tick);
      return it->second;
    }
    const auto t0 = Clock::now();
    CopyList<V> e;
    receivers(l, g, shot.wave, e.receiver, e.fv);
    e.sums = detail::row_sums(s_, e.receiver.data(), e.fv.data(), e.receiver.size());
    ++stats.cache_misses;
    e.exits = vis_.copy_exits(l, g, shot.wave, stats);
    e.tick = keep(l, false, g.id, e.receiver.size(), exits_bytes(e.exits));
    e.stored = e.tick != 0;
    if (e.stored) {  // the cache counts 12 bytes an entry: no spare capacity
      e.receiver.shrink_to_fit();
      e.fv.shrink_to_fit();
    }
    build_s_ += detail::seconds_since(t0);
    return cells_[l].copy_lists.emplace(g.id, std::move(e)).first->second;
  }

  /// A copy of `id` is shot into cell l's patches; the last copy of a wave sends the next wave.
  void receive(std::uint32_t l, std::uint32_t id) {
    auto& stats = run_.sol.stats;
    ++stats.copies_processed;
    CopyList<V>& e = copy_list(l, shots_[id]);
    Shot<V>& shot = shots_[id];
    const auto got = apply(shot.dB, e.receiver.data(), e.fv.data(), e.receiver.size(), e.sums);
    for (int b = 0; b < s_.bands; ++b) {
      shot.remaining[b] -= got[b];
      in_flight_ -= got[b];
    }
    switch (vis_.add(e.exits, shot.wave)) {
      case detail::CopyEnd::LeftScene: ++stats.copies_left_scene; break;
      case detail::CopyEnd::Stopped: ++stats.copies_stopped; break;
      case detail::CopyEnd::Forwarded:
      case detail::CopyEnd::Untracked: break;
    }
    // Over the budget: receivers and exits are freed (the wave holds what goes on).
    if (!e.stored) cells_[l].copy_lists.erase(shots_[id].shooter->id);
    if (--shot.pending > 0) return;
    for (const auto m : vis_.advance(shot.wave)) send(id, m);
    if (shots_[id].pending == 0) {  // no wave left: what no patch received has left the scene
      Shot<V>& done = shots_[id];
      for (int b = 0; b < s_.bands; ++b) {
        run_.escaped[b].add(done.remaining[b]);
        in_flight_ -= done.remaining[b];
        done.remaining[b] = 0;
      }
      done.wave = {};
      done.shooter.reset();
    }
  }

  const partition::FrozenScene& s_;
  const BlockedOptions& o_;
  const std::vector<RayCaster>& cell_rays_;
  V& vis_;
  double plane_eps_, off_;
  detail::ShootingRun run_;
  detail::RowBuilder builder_;
  const OccluderSet* shadows_;  // exact shadows (with exact visibility): copies' F·V as the rows'
  std::vector<CellState<V>> cells_;
  std::vector<Shot<V>> shots_;
  std::uint64_t tick_ = 0;  // shots of cached lists so far (the caches' clock)
  double in_flight_ = 0;  // Σ over bands, W
  double build_s_ = 0;
};

template <class V>
Expected<Solution> run_schedule(const partition::FrozenScene& s, const BlockedOptions& o,
                                const std::vector<RayCaster>& cell_rays, V vis, const OccluderSet* shadows = nullptr) {
  return Schedule<V>(s, o, cell_rays, vis, shadows).run();
}

Expected<Solution> solve_cells(const partition::FrozenScene& scene, const BlockedOptions& options) {
  if (auto st = detail::check_tolerance(options.tolerance); !st) return st.error();
  if (options.mask_res < 2 || options.mask_res > 1024)
    return bad_input("", 0, "--mask-res must be in [2, 1024]");
  std::vector<RayCaster> cell_rays;  // each cell's own patches
  cell_rays.reserve(scene.cells.size());
  for (const auto& c : scene.cells) {
    auto r = RayCaster::build(scene, c.begin, c.end);
    if (!r) return r.error();
    cell_rays.push_back(std::move(r.value()));
  }
  const detail::CellContext ctx{scene, cell_rays, tol::kRayOffsetRel * scene.diagonal};
  if (options.shadows == Shadows::Exact && options.visibility != CellVisibility::Exact)
    return bad_input("", 0,
                     "exact shadows need the blocked solver's exact visibility (--visibility exact): a cell's "
                     "masks see only its own geometry");
  if (options.visibility == CellVisibility::Exact) {
    auto exact = detail::ExactVisibility::make(ctx);
    if (!exact) return exact.error();
    std::optional<OccluderSet> bvh;
    if (options.shadows == Shadows::Exact) {
      auto b = detail::occluder_bvh(scene);
      if (!b) return b.error();
      bvh.emplace(std::move(b.value()));
    }
    return run_schedule(scene, options, cell_rays, std::move(exact.value()), bvh ? &*bvh : nullptr);
  }
  if (options.mask_kind == MaskKind::Polygon) {
    auto masks = detail::PolygonMasks::make(ctx, tol::kPolygonMaskMaxVertices);
    if (!masks) return masks.error();
    return run_schedule(scene, options, cell_rays, std::move(masks.value()));
  }
  if (options.mask_kind == MaskKind::Portal)
    return run_schedule(scene, options, cell_rays, detail::PortalMasks(ctx, options.mask_res, options.mask_refine));
  return run_schedule(scene, options, cell_rays, detail::OctahedralMasks(ctx, options.mask_res));
}

}  // namespace

Expected<Solution> solve_blocked(const partition::FrozenScene& scene, const BlockedOptions& options) {
  auto sol = solve_cells(scene, options);
  // The cells' data (BVHs, occluders, rows, masks: many small blocks, most allocated by the worker
  // threads) is freed by now, but glibc keeps freed pages inside its per-thread arenas, where the
  // caller's later allocations on the main thread (the export) cannot reuse them: give them back,
  // or they stay resident on top of everything allocated after the solve.
#if defined(__GLIBC__)
  malloc_trim(0);
#endif
  return sol;
}

}  // namespace cellrad::solver
