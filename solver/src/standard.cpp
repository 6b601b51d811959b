// The standard solver (the paper's Figure 1): the whole scene's strongest patch shoots, over and
// over, through rows built in batches, the next batch speculatively while shooting.
#include <cellrad/solver/progressive.h>
#include <cellrad/solver/visibility.h>

#include <tbb/task_group.h>

#include <algorithm>
#include <optional>
#include <chrono>

#include "coupling.h"
#include "shooting_state.h"

namespace cellrad::solver {
namespace {

/// The standard solver's rows. Rows are pure functions of the geometry (and of the pair answers
/// of earlier batches), so the next batch can be built in the background while the main thread
/// shoots: the strongest patches without a row, chosen at a row miss, where the state is the same
/// at every thread count. The main thread never reads the rows of the batch in flight, and waits
/// for it before it builds or starts another: the batches form one fixed sequence.
class BatchedRows {
 public:
  BatchedRows(const partition::FrozenScene& s, const ShootingOptions& opt, const RayCaster& rays,
              const std::vector<double>& power, const OccluderSet* shadows)
      : n_(s.size()), opt_(opt), rays_(rays), power_(power),
        builder_(s, opt.cache_mb, opt.reuse_rays && opt.occlusion, shadows), rows_(n_), phase_(n_, kNone),
        batch_size_(static_cast<std::size_t>(std::max(1, opt.row_batch))) {
    builder_.set_effects(opt.occlusion, opt.shadows == Shadows::Exact, opt.receivers);
  }

  /// The row `best` shoots through (LOOP2): built the first time it shoots, or every time when
  /// the row cache had no room for it. Adds the wall time spent building or waiting to build_s.
  detail::Row& row_for(std::size_t best, SolveStats& stats, double& build_s) {
    auto& row = rows_[best];
    if (phase_[best] == kBuilt && row.stored) {
      ++stats.cache_hits;
      return row;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const bool was_pending = phase_[best] == kPending;
    finish_background(stats);  // also when best is not in it: batches are built strictly in turn
    if (!was_pending && !(phase_[best] == kBuilt && row.stored)) build_batch(best, stats);
    if (opt_.speculate && stats.cache_rows_unstored == 0) start_background();
    build_s += detail::seconds_since(t0);
    return row;
  }

  /// At the end: a batch built ahead for shooters that were not needed is still counted.
  void finish(SolveStats& stats, double& build_s) {
    if (!bg_running_) return;
    const auto t0 = std::chrono::steady_clock::now();
    finish_background(stats);
    build_s += detail::seconds_since(t0);
  }

 private:
  static constexpr std::uint8_t kNone = 0, kPending = 1, kBuilt = 2;

  /// With the shooter's first row, those of the next-strongest patches without one: they are
  /// the likely next shooters, and one parallel region for several rows costs less than one
  /// each. Ties by id; the batch never depends on the thread count. Once the row cache is full,
  /// rows built ahead could not be kept: only the shooter's.
  void build_batch(std::size_t best, SolveStats& stats) {
    std::vector<std::size_t> batch{best};
    if (phase_[best] == kNone && stats.cache_rows_unstored == 0) {
      const auto more = strongest_without_row(batch_size_ - 1, best);
      batch.insert(batch.end(), more.begin(), more.end());
    }
    std::vector<detail::Row*> targets;
    for (const auto i : batch) targets.push_back(&rows_[i]);
    builder_.build_many(batch.data(), targets.data(), batch.size(), 0, static_cast<std::uint32_t>(n_), rays_, stats);
    for (const auto i : batch) {
      phase_[i] = kBuilt;
      if (i != best && !rows_[i].stored) rows_[i].clear();  // over the budget: rebuilt when it shoots
    }
  }

  /// The k patches without a row with the most unshot power, descending; ties: lower id first.
  std::vector<std::size_t> strongest_without_row(std::size_t k, std::size_t skip) const {
    std::vector<std::size_t> top;
    if (k == 0) return top;
    for (std::size_t i = 0; i < n_; ++i) {
      if (i == skip || phase_[i] != kNone || !(power_[i] > 0)) continue;
      if (top.size() < k) top.push_back(i);
      else if (power_[i] > power_[top.back()]) top.back() = i;
      else continue;
      for (std::size_t q = top.size() - 1; q > 0 && power_[top[q]] > power_[top[q - 1]]; --q)
        std::swap(top[q], top[q - 1]);
    }
    return top;
  }

  void start_background() {
    bg_batch_ = strongest_without_row(batch_size_, n_);
    if (bg_batch_.empty()) return;
    bg_rows_.clear();
    for (const auto i : bg_batch_) {
      phase_[i] = kPending;
      bg_rows_.push_back(&rows_[i]);
    }
    bg_stats_ = {};
    bg_running_ = true;
    background_.run([this] {
      builder_.build_many(bg_batch_.data(), bg_rows_.data(), bg_batch_.size(), 0, static_cast<std::uint32_t>(n_),
                          rays_, bg_stats_);
    });
  }

  void finish_background(SolveStats& st) {
    if (!bg_running_) return;
    background_.wait();
    bg_running_ = false;
    st.rays += bg_stats_.rays;
    st.rays_reused += bg_stats_.rays_reused;
    st.pairs_tested += bg_stats_.pairs_tested;
    st.cache_misses += bg_stats_.cache_misses;
    st.interaction_lists += bg_stats_.interaction_lists;
    st.interactions += bg_stats_.interactions;
    st.cache_rows_unstored += bg_stats_.cache_rows_unstored;
    st.pairs_below_ray_resolution += bg_stats_.pairs_below_ray_resolution;
    st.pairs_visibility_skipped += bg_stats_.pairs_visibility_skipped;
    st.receiver_blocks_skipped += bg_stats_.receiver_blocks_skipped;
    detail::add_shadow_counts(st, bg_stats_);
    st.cache_bytes = std::max(st.cache_bytes, bg_stats_.cache_bytes);
    st.pair_table_bytes = std::max(st.pair_table_bytes, bg_stats_.pair_table_bytes);
    for (const auto i : bg_batch_) {
      phase_[i] = kBuilt;
      if (!rows_[i].stored) rows_[i].clear();  // over the budget: rebuilt when it shoots
    }
  }

  std::size_t n_;
  const ShootingOptions& opt_;
  const RayCaster& rays_;
  const std::vector<double>& power_;
  detail::RowBuilder builder_;
  std::vector<detail::Row> rows_;
  std::vector<std::uint8_t> phase_;
  std::size_t batch_size_;
  tbb::task_group background_;
  std::vector<std::size_t> bg_batch_;
  std::vector<detail::Row*> bg_rows_;
  SolveStats bg_stats_;
  bool bg_running_ = false;
};

}  // namespace

Expected<Solution> solve_standard(const partition::FrozenScene& s, const ShootingOptions& opt) {
  if (auto st = detail::check_tolerance(opt.tolerance); !st) return st.error();
  auto rays = RayCaster::build(s);
  if (!rays) return rays.error();
  const std::size_t n = s.size();
  detail::ShootingRun run(s);
  auto& sol = run.sol;
  // Exact shadows: candidate occluders come from a BVH over the patches' boxes (shaft culling).
  std::optional<OccluderSet> bvh;
  if (opt.receivers && opt.receivers->size() != n)
    return bad_input("", 0, "solve: the receivers mask has " + std::to_string(opt.receivers->size()) +
                                " entries for " + std::to_string(n) + " patches");
  if (opt.shadows == Shadows::Exact && opt.occlusion) {
    auto b = detail::occluder_bvh(s);
    if (!b) return b.error();
    bvh.emplace(std::move(*b));
  }
  BatchedRows rows(s, opt, *rays, run.power, bvh ? &*bvh : nullptr);
  const auto t_start = std::chrono::steady_clock::now();
  double build_s = 0;
  while (true) {
    // LOOP1: the patch with the largest unshot power; the same pass sums the unshot power.
    const auto [best, best_power, unshot_total] = detail::select_shooter(run.power, 0, n);
    sol.unshot_fraction = run.fraction(unshot_total);
    if (best == n || sol.unshot_fraction < opt.tolerance) { sol.converged = true; break; }
    if (sol.shots >= opt.max_shots) break;
    if (run.poll(opt.monitor, [] { return std::array<double, 3>{}; })) break;
    auto& row = rows.row_for(best, sol.stats, build_s);  // LOOP2
    // LOOP3: shoot.
    const auto dB = detail::take_unshot(run.shots, best);
    const auto got = detail::shoot_row(run.shots, dB, row.receiver, row.fv, row.count, row.sums, run.absorbed);
    for (int b = 0; b < s.bands; ++b) run.escaped[b].add(dB[b] * s.area[best] - got[b]);
    sol.stats.receiver_updates += row.count;
    if (!row.stored) row.clear();
    ++sol.shots;
  }
  rows.finish(sol.stats, build_s);
  return run.finish(t_start, build_s);
}

}  // namespace cellrad::solver
