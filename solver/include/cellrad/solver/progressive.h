#pragma once
// Progressive (shooting) radiosity, the paper's Figure 1.
#include <cellrad/core/expected.h>
#include <cellrad/partition/frozen_scene.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <vector>

namespace cellrad::solver {

/// How a receiver point's visibility of a shooter is decided.
enum class Shadows {
  Ray,    // one Embree ray between the (offset) centroids: V in {0, 1} (the paper's method)
  Exact,  // the occluders in the shaft clipped out of the shooter's polygon as seen from the
          // receiver's centroid (solver/occluded_form_factor.h): F·V computed, not sampled
};

struct Solution;

/// How far a running solve has come (for a caller's progress line; the solver prints nothing).
struct ShotProgress {
  std::int64_t shots = 0;
  double unshot_fraction = 1.0;  // (unshot + in flight) / emitted power after `shots` shots
  double seconds = 0;            // wall time since the solve set up its state (before the first shot)
};

/// A caller's window into a running solve, through `ShootingOptions::monitor` or
/// `BlockedOptions::monitor`. Between shots the solver reads `stop` (one relaxed atomic load: a
/// signal handler may set it); when it is non-zero the solve returns the state after the shot it
/// had finished, with `converged = false` and `stopped = true`. `on_progress` is called between
/// shots when `every_shots` more shots (0: never by count; exactly at multiples of it) or
/// `every_s` seconds (0: never by time) have passed since its last call; `state()` there gives
/// the Solution as if the solve ended at that shot (B = shot + unshot, the ledger), at the cost of
/// one copy of the arrays. Neither changes the result: a monitored solve is bitwise the same.
struct SolveMonitor {
  const std::atomic<int>* stop = nullptr;
  std::int64_t every_shots = 0;
  double every_s = 0;
  std::function<void(const ShotProgress&, const std::function<Expected<Solution>()>& state)> on_progress;
};

struct ShootingOptions {
  double tolerance = 1e-3;             // stop when unshot power / emitted power < this
  std::int64_t max_shots = 10'000'000; // hard stop; the result then says converged = false
  double cache_mb = -1;                // row cache budget in MiB; < 0: a quarter of physical RAM
  bool reuse_rays = true;              // one ray for both directions of a symmetric pair
  int row_batch = 8;                   // rows built together at a shooter's first shot (it and the
                                       // next-strongest patches without a row); 1: only its own
  bool speculate = true;               // build the next batch while shooting (same results)
  Shadows shadows = Shadows::Ray;      // visibility of each (receiver centroid, shooter) pair
  const SolveMonitor* monitor = nullptr;  // progress calls and the stop token (nullptr: none)
  // Effects the scene does not call for (solver/effects.h decides; the defaults simulate all):
  bool occlusion = true;  // false: V = 1 for every facing pair, no ray and no shaft: only right
                          // where no patch can occlude (possible_occluders is empty)
  const std::vector<std::uint8_t>* receivers = nullptr;  // per patch, 0: no light can reach it, so
                          // row builds skip blocks of 256 receivers that are all 0; nullptr: all
};

/// The memory this process may use, bytes: the smallest of physical memory, RLIMIT_AS,
/// RLIMIT_DATA and its cgroup's memory limit (v2 memory.max or v1 memory.limit_in_bytes).
[[nodiscard]] double memory_limit_bytes();

/// The default row-cache budget: a quarter of memory_limit_bytes(), MiB. A row the budget
/// admits but the system cannot allocate is rebuilt at every shot instead (no failure).
[[nodiscard]] double default_cache_mb();

/// Power bookkeeping, W, averaged over the bands (so a grey scene reads the same whether it is
/// solved with one band or three). emitted = absorbed + escaped + unshot, kept during the solve.
/// `escaped` is what shots sent that no receiver got: in a closed scene it measures the closure
/// error of the form factors and may be negative; it is reported, never clamped.
struct EnergyLedger {
  double emitted = 0, absorbed = 0, escaped = 0, unshot = 0;
  double in_flight = 0;  // blocked solver: shot power still travelling in copies between cells
  [[nodiscard]] double imbalance() const { return emitted - absorbed - escaped - unshot - in_flight; }
};

struct SolveStats {
  std::uint64_t interaction_lists = 0;  // distinct shooters whose list was built
  std::uint64_t pairs_tested = 0;       // facing pairs whose form factor was computed
  std::uint64_t rays = 0;               // occlusion rays cast
  std::uint64_t rays_reused = 0;        // pairs answered by the reverse pair's ray (no ray cast)
  std::uint64_t interactions = 0;       // stored (receiver, F·V) entries
  std::uint64_t receiver_updates = 0;   // receiver updates summed over all shots
  std::uint64_t cache_hits = 0;         // shots served from a stored row
  std::uint64_t cache_misses = 0;       // rows built (first shots, and re-shots of unstored rows)
  std::uint64_t cache_bytes = 0;        // bytes held by stored rows at the end
  std::uint64_t pair_table_bytes = 0;   // bytes reserved for reverse-pair answers (in the budget)
  std::uint64_t cache_rows_unstored = 0;  // row builds not kept because the budget was full
  std::uint64_t pairs_below_ray_resolution = 0;  // ray pairs closer than Embree resolves (warned)
  // Exact shadows only: facing pairs by outcome (they sum to pairs_tested).
  std::uint64_t shadow_empty_shaft = 0; // no candidate occluder in the shaft: the kernel's F as is
  std::uint64_t shadow_unoccluded = 0;  // candidates, none of which hides any of the shooter
  std::uint64_t shadow_covered = 0;     // the shooter wholly hidden: exactly 0
  std::uint64_t shadow_partial = 0;     // part hidden: the visible pieces through the kernel
  std::uint64_t shadow_occluders = 0;   // candidate occluders clipped, summed over pairs
  // Exact shadows, time by stage (thread-seconds, summed over threads): the group shafts (one
  // query per 64 receivers; all of an empty group's pairs), then each pair's own test and clipping
  // by its outcome.
  double shadow_group_s = 0, shadow_empty_s = 0, shadow_unoccluded_s = 0, shadow_covered_s = 0, shadow_partial_s = 0;
  // Effects skipped (ShootingOptions::occlusion, ::receivers).
  std::uint64_t pairs_visibility_skipped = 0;  // facing pairs given V = 1 without a ray or shaft
  std::uint64_t receiver_blocks_skipped = 0;   // (row, 256-receiver block) builds skipped: no
                                               // patch of the block can receive light
  // Blocked solver only.
  std::uint64_t copies_forwarded = 0;   // copies sent to a neighbour cell
  std::uint64_t copies_stopped = 0;     // copies whose mask became all zero in a cell: not forwarded
  std::uint64_t copies_left_scene = 0;  // copies whose open texels all left the scene's box
  std::uint64_t copies_processed = 0;   // copies shot into a cell's patches
  std::uint64_t copy_cache_hits = 0;    // copies that re-used a cached (shooter, mask) list
  std::uint64_t mask_rays = 0;          // texel rays cast to build and update masks
  std::uint64_t mask_regions = 0;       // polygon masks: non-empty face regions built (sent on)
  std::uint64_t mask_region_vertices = 0;      // their vertices, summed (mean: / mask_regions)
  std::uint64_t mask_region_vertices_max = 0;  // the most in one region
  std::uint64_t mask_regions_capped = 0;  // regions that reached kPolygonMaskMaxVertices: their cell
                                          // stopped subtracting occluders (kept larger than exact)
  double build_s = 0;                   // time building interaction lists (F and V); standard
                                        // solver: main-thread time in builds or waiting for them
  double shoot_s = 0;                   // time selecting shooters and updating receivers
};

/// Blocked solver only: what one cell holds at the end of the solve, bytes. Its rows and copy
/// lists live in its own cache, within its share of the row-cache budget.
struct CellMemory {
  std::uint32_t patches = 0;
  std::uint64_t geometry = 0;      // the cell's patches' solver arrays (bytes_per_patch each)
  std::uint64_t rows = 0;          // cached rows and copy lists (receiver + F·V, 12 B an entry)
  std::uint64_t rows_peak = 0;     // the most they and their masks held at once
  std::uint64_t row_share = 0;     // the budget's share by patch count, less the pair table (rows + masks)
  std::uint64_t pair_table = 0;    // reverse-pair answers of the cell's own rows
  std::uint64_t masks = 0;         // exits (masks, next cells) of the cached lists, kept and dropped with them
  std::uint64_t rows_dropped = 0;  // cached lists dropped, least recently shot first, to fit the share
};

struct Solution {
  int bands = 3;  // bands actually solved; radiosity always has three (copies for grey)
  std::array<std::vector<double>, 3> radiosity;  // B per patch, W/m²
  std::array<std::vector<double>, 3> unshot;     // ΔB per patch, W/m²
  std::array<std::vector<double>, 3> irradiance; // H per patch, W/m²: incident flux density
                                                 // delivered by the shots (B = E + ρ H)
  std::int64_t shots = 0;
  bool converged = false;
  bool stopped = false;          // the monitor's stop token ended the solve early
  double unshot_fraction = 1.0;  // unshot power / emitted power at the end
  EnergyLedger energy;
  SolveStats stats;
  std::vector<CellMemory> cells;  // blocked solver only, one per cell
};

/// Shoots from the patch with the largest unshot power ΔB·A (ties: lowest id) to every patch
/// facing it: ΔB_j += ρ_j ΔB_i F_{j→i} V_ij, with F the point-to-polygon factor from j's
/// centroid and V one Embree ray between the (offset) centroids, cast in one direction per pair
/// (from the higher patch id's end when both see each other's centroid), so a reverse pair's
/// answer can be re-used and every solver decides the pair alike. Interaction lists are built the
/// first time a patch shoots, in parallel (deterministic: results do not depend on threads).
[[nodiscard]] Expected<Solution> solve_standard(const partition::FrozenScene& scene,
                                                const ShootingOptions& options = {});

/// The coupling matrix of solve_standard with Shadows::Exact, dense: entry [j·N + i] is F_{j→i}·V,
/// receiver j's exact occluded point factor from its centroid to patch i, bit for bit the value
/// its rows hold (0 where the two do not face). So B = E + diag(ρ) M B is the discrete system the
/// shooting converges to. N² doubles: for tests and small scenes. Errors: as the solver's
/// exact-shadow BVH (an empty scene, bad corners).
[[nodiscard]] Expected<std::vector<double>> exact_shadow_coupling(const partition::FrozenScene& scene);

}  // namespace cellrad::solver
