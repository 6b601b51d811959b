#pragma once
// Internal: the geometric part of one shooter -> receiver interaction, shared by the standard
// and the blocked solvers so both compute bit-identical factors.

#include <cellrad/core/compensated_sum.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/form_factor.h>
#include <cellrad/solver/progressive.h>
#include <cellrad/solver/shaft.h>
#include <cellrad/solver/tolerances.h>

#include "facing.h"

#include <algorithm>
#include <map>
#include <memory>
#include <utility>

namespace cellrad::solver::detail {

/// The visibility ray's endpoints, offset off both patches along their normals: `from` on the
/// receiver, `to` at the shooter's centroid, or at the centroid of its visible part when it
/// straddles the receiver's plane. `sees_centroid` is dot(nj, ci − cj) > plane_eps (the row builds
/// have it from classify_receivers' kSeesCentroid). False if nothing of the shooter is in front.
/// The masks' partial rays need this receiver/shooter orientation; whole-pair rays take pair_ray.
inline bool ray_endpoints(const Vec3& cj, const Vec3& nj, const Vec3& ci, const Vec3& ni, const PolygonView& poly,
                          bool sees_centroid, double ray_offset, Vec3& from, Vec3& to) {
  Vec3 target = ci;
  if (!sees_centroid && !clipped_centroid(cj, nj, poly, target)) return false;
  // Near contact the scene-wide offset would push the ends past each other's planes (facing
  // plates 1e-6·diag apart came out black): at most a quarter of the pair's own separation,
  // the same value from both ends (the two heights swap with the roles).
  const double gap = std::min(dot(nj, target - cj), dot(ni, cj - target));
  const double off = std::min(ray_offset, tol::kRayOffsetGapFraction * gap);
  from = cj + nj * off;
  to = target + ni * off;
  return true;
}

/// One thread's per-shooter bounds of the occluders (exact shadows): for the current shooter,
/// each occluder's penumbra planes (penumbra_planes) and whether it may hide the shooter at all
/// (HidePretest::may_hide_from), computed the first time the occluder is asked for and kept
/// until the shooter changes. A pure function of (shooter, occluder): results do not depend on
/// which receivers asked first.
struct ShooterOccluders {
  struct Info {
    std::uint32_t b = 0, e = 0;  // planes [b, e)
    std::int32_t hide = -1;      // its umbra test (index into hide); -1: it cannot hide the shooter,
                                 // -2: it may, the test not built yet
  };
  const OccluderSet* set = nullptr;
  std::uint64_t set_id = 0;
  std::uint32_t shooter = 0xffffffffu;
  std::vector<std::int32_t> slot;     // per occluder: -1 not yet computed, -2 cannot block, else info index
  std::vector<std::uint32_t> touched; // the occluders whose slot is set
  std::vector<Info> info;
  std::vector<SidePlane> planes;
  std::vector<HideTest> hide;
  // Per blocker of the set (OccluderSet::blocker_of): -1 not yet computed, -2 cannot block, else
  // the index of its planes' range in bplanes (blocker_penumbra_planes, built on first use).
  std::vector<std::int32_t> bslot;
  std::vector<std::uint32_t> btouched;
  std::vector<std::array<std::uint32_t, 2>> bplanes;
  // Whether a blocker's polygons take the blocker's planes (sets of more than kDirectOccluders
  // polygons), so that every decision is the blocker's; else each keeps its own.
  bool share = false;
  /// The penumbra planes of blocker b for the shooter, or an empty span with false when none of
  /// its polygons can block (no corner more than plane_eps in front of S's plane).
  bool blocker_planes(std::int32_t b, const PolygonView& S, const Vec3& nS, const Vec3& cS, double plane_eps,
                      std::span<const SidePlane>& out);
  /// Forgets the previous shooter's bounds when (set, shooter) changes.
  void use(const OccluderSet& s, std::uint32_t i);
  /// The bounds of occluder o for the shooter (polygon S, normal nS, centroid cS), or null when
  /// o has no corner more than plane_eps in front of S's plane (it cannot block).
  const Info* get(std::uint32_t o, const PolygonView& S, const Vec3& nS, const Vec3& cS, double plane_eps) {
    const std::int32_t k = slot[o];
    if (k >= 0) return &info[static_cast<std::size_t>(k)];
    return k == -2 ? nullptr : compute(o, S, nS, cS, plane_eps);
  }
  /// get's first call for o: its bounds computed and kept.
  const Info* compute(std::uint32_t o, const PolygonView& S, const Vec3& nS, const Vec3& cS, double plane_eps);
  /// Whether occluder o (bounds already got) hides the shooter from x: its HideTest, built on
  /// first use (occluder_hides_point's answer).
  bool umbra_hides(std::uint32_t o, const PolygonView& S, const Vec3& x, const Vec3& n, double margin_m);
  [[nodiscard]] std::span<const SidePlane> planes_of(const Info& in) const {
    return {planes.data() + in.b, in.e - in.b};
  }
};

/// Working memory of exact_shadow_fv (one per thread).
struct PairShadowScratch {
  PatchShadowScratch pair;
  ShooterOccluders vol;
  std::vector<std::uint32_t> units;  // OccluderSet::candidates' working memory
};

/// F·V of receiver j (centroid, normal) towards shooter i (polygon `poly`) with exact shadows:
/// `F` (the kernel's value) when no occluder's penumbra holds the receiver, 0 when one occluder's
/// umbra does, else the occluded point factor over the occluders whose penumbra holds it; counts
/// the outcome in `st`. The blocked solver's copies (one pair at a time: its candidates from the
/// pair's point shaft).
double exact_shadow_fv(const partition::FrozenScene& s, const OccluderSet& occ, std::uint32_t j, std::uint32_t i,
                       const PolygonView& poly, double F, double plane_eps, PairShadowScratch& sc, SolveStats& st);

/// The exact-shadow occluders of the solvers (standard and blocked alike): the possible
/// occluders only, with the facing decisions' band kPlaneSideRel·diag, as face polygons where a
/// face's patches tile it. A patch with the whole scene on or in front of its plane (a convex
/// room's wall) cannot lie strictly between a receiver point and a shooter point, so leaving it
/// out changes no factor (Cornell box: only the blocks' faces remain).
inline Expected<OccluderSet> occluder_bvh(const partition::FrozenScene& s) {
  const auto subset = possible_occluders(s, tol::kPlaneSideRel * s.diagonal);
  auto b = ShaftBvh::build(s, subset);
  if (!b) return b.error();
  return OccluderSet::build(s, *b, subset);
}

/// Working memory of exact_shadow_block (one per thread).
struct BlockShadowScratch {
  PairShadowScratch pair;
  Shaft shaft;                              // the group's points_shaft
  std::vector<std::uint32_t> candidates;    // its candidate occluders, ascending
  std::vector<std::uint32_t> units;         // OccluderSet::candidates' working memory
  std::vector<std::uint32_t> kept;          // those whose penumbra may hold some of the group
  std::vector<std::uint32_t> sub;           // of those, the ones that may reach a sub-group
  std::vector<Vec3> x, n;                   // the receivers' centroids and normals
  std::vector<std::int8_t> blocker_out;     // per blocker, for the current box: 0 not tested, 1 outside, 2 not
  std::vector<std::int32_t> blockers_seen;  // those set
};

/// exact_shadow_fv for the `m` receivers idx[k] of one block (F[k] their kernel factors; those
/// not > 0 are skipped, fv[k] left alone) towards shooter i, into fv[k]: per group of 64
/// receivers one points_shaft query for candidate occluders, those whose penumbra planes put the
/// group's box wholly outside dropped, then per receiver its own penumbra and umbra tests and
/// the clip of the occluders whose penumbra holds it. A group with no candidate left gives every
/// pair the kernel's F with no per-pair work (counted as empty shafts).
void exact_shadow_block(const partition::FrozenScene& s, const OccluderSet& occ, std::uint32_t i,
                        const PolygonView& poly, const std::uint32_t* idx, const double* F, std::size_t m,
                        double plane_eps, BlockShadowScratch& sc, SolveStats& st, double* fv);

/// Adds the exact-shadow outcome counters of `from` into `into`.
inline void add_shadow_counts(SolveStats& into, const SolveStats& from) {
  into.shadow_empty_shaft += from.shadow_empty_shaft;
  into.shadow_unoccluded += from.shadow_unoccluded;
  into.shadow_covered += from.shadow_covered;
  into.shadow_partial += from.shadow_partial;
  into.shadow_occluders += from.shadow_occluders;
  into.shadow_group_s += from.shadow_group_s;
  into.shadow_empty_s += from.shadow_empty_s;
  into.shadow_unoccluded_s += from.shadow_unoccluded_s;
  into.shadow_covered_s += from.shadow_covered_s;
  into.shadow_partial_s += from.shadow_partial_s;
}

/// Whether a pair is closer than the ray caster resolves (its rays' answers are then not trusted).
inline bool below_ray_resolution(const Vec3& cj, const Vec3& nj, const Vec3& ci, const Vec3& ni, double diagonal) {
  const double gap = std::min(dot(nj, ci - cj), dot(ni, cj - ci));
  return tol::kRayOffsetGapFraction * gap < tol::kRayResolutionRel * diagonal;
}

/// The ray that decides V for receiver j and shooter i, in the direction it is cast. When j sees
/// i's centroid the ray is the segment between the two offset centroids, the same segment the
/// reverse pair asks for, and it runs from the higher patch id's end to the lower's: Embree may
/// decide a grazing segment differently when it is reversed, so a pair gets one answer whichever
/// solver, row or reverse-pair re-use asks for it. (Most rays ran this way before: from the
/// receivers of the first rows built. Lower to higher moves room_model's radiosity by 6e-4 on
/// average, the size of its direction-dependent pairs, where this direction moves it by 1e-5.)
/// Otherwise the segment belongs to (j, i) alone and runs from the receiver to the shooter's
/// visible part. False if nothing of i is in front.
inline bool pair_ray(const Vec3& cj, const Vec3& nj, std::uint32_t j, const Vec3& ci, const Vec3& ni,
                     std::uint32_t i, const PolygonView& poly, bool sees_centroid, double ray_offset, Vec3& from,
                     Vec3& to) {
  if (!ray_endpoints(cj, nj, ci, ni, poly, sees_centroid, ray_offset, from, to)) return false;
  if (sees_centroid && i > j) std::swap(from, to);
  return true;
}

/// F_{j→i}: the point-to-polygon factor from receiver point cj (normal nj) to the shooter's
/// polygon, or 0 if the two do not face each other; on success also the pair's ray (pair_ray).
inline double facing_factor(const Vec3& cj, const Vec3& nj, std::uint32_t j, const Vec3& ci, const Vec3& ni,
                            std::uint32_t i, const PolygonView& poly, double plane_eps, double ray_offset,
                            Vec3& from, Vec3& to) {
  if (!facing(cj, nj, ci, ni, poly, plane_eps)) return 0.0;
  const double F = point_to_polygon(cj, nj, poly);
  if (!(F > 0)) return 0.0;
  if (!pair_ray(cj, nj, j, ci, ni, i, poly, dot(nj, ci - cj) > plane_eps, ray_offset, from, to)) return 0.0;
  return F;
}

/// The receivers of one block [b0, b1) (at most 256) that face the shooter (centroid ci, normal
/// ni, polygon), with their F_{j→i}: classified in SIMD, the ones that see the whole polygon
/// through the SIMD kernel, the ones that need clipping through the scalar path. Writes their
/// ids to idx and factors to F (m of each, m returned) and every receiver's classification
/// (facing.h) to cls; `skip` (the shooter itself, or any id outside the block) is left out.
/// Shared by the rows and the blocked solver's copies so both compute the same factors.
std::size_t block_factors(const partition::FrozenScene& s, std::uint32_t b0, std::uint32_t b1, std::uint32_t skip,
                          const Vec3& ci, const Vec3& ni, const PolygonView& poly, double plane_eps, std::uint8_t* cls,
                          std::uint32_t* idx, double* F);

inline PolygonView polygon_of(const partition::FrozenScene& s, std::size_t i) {
  const auto b = s.corner_offset[i];
  return {s.vx.data() + b, s.vy.data() + b, s.vz.data() + b, s.corners(i)};
}

// Ledgers must balance to ~1e-12 after millions of updates: core's compensated sum.
using cellrad::CompensatedSum;

}  // namespace cellrad::solver::detail

namespace cellrad::solver::detail {

/// What a row's receivers take from a shot of unit radiosity, summed once when the row is built
/// (Neumaier) so that a shot costs no reduction: received = Σ_k F·V_k A_k (m²),
/// absorbed[b] = Σ_k (1 − ρ_b) F·V_k A_k. A shot of ΔB then delivers ΔB·received watts.
struct RowSums {
  double received = 0;
  std::array<double, 3> absorbed{};
};
[[nodiscard]] RowSums row_sums(const partition::FrozenScene& s, const std::uint32_t* recv, const double* fv,
                               std::size_t count);

/// A shooter's interaction list: receivers and F_{j→i}·V_ij (the row cache; 12 bytes per
/// entry: F·V stays double, as float would put 1e-7 of closure error into every closed scene).
/// `stored` is false when the memory budget was exhausted: the list is then rebuilt at every shot
/// of this shooter.
struct Row {
  bool built = false, stored = false;
  const std::uint32_t* receiver = nullptr;  // `count` entries: in the RowArena when stored,
  const double* fv = nullptr;               // else in the scratch vectors below
  std::size_t count = 0;
  std::vector<std::uint32_t> scratch_receiver;
  std::vector<double> scratch_fv;
  RowSums sums;
  void clear() {  // an unstored row after its shot
    receiver = nullptr;
    fv = nullptr;
    count = 0;
    // Not `= {}`: that picks operator=(initializer_list), which keeps the capacity (it kept every
    // unstored row's memory: 56 MB on the Cornell box at --cache-mb 0, heaptrack).
    std::vector<std::uint32_t>().swap(scratch_receiver);
    std::vector<double>().swap(scratch_fv);
  }
};

/// Bump allocator for the stored rows, in 2 MiB-page chunks: on this project's VMs a page fault
/// costs ~7 µs, and the ~100 MB of largeroom_model's rows took ~25 000 of them on 4 KiB pages
/// (0.18 s of system time). Freed all at once with the solve.
class RowArena {
 public:
  RowArena() = default;
  RowArena(const RowArena&) = delete;
  RowArena& operator=(const RowArena&) = delete;
  ~RowArena();
  /// `bytes` of 16-byte aligned memory, valid until the arena dies.
  void* allocate(std::size_t bytes);

 private:
  struct Chunk {
    void* p;
    std::size_t size;
  };
  std::vector<Chunk> chunks_;
  char* cur_ = nullptr;
  std::size_t left_ = 0;
};

/// Rows with at least this many receivers are updated in parallel. Each receiver's update is
/// independent of the others (no reduction), so the results do not depend on threads; the
/// threshold only keeps TBB's hand-off (microseconds) off the short rows, which take about
/// as long to update serially.
inline constexpr std::size_t kParallelUpdateMin = 32768;

/// Mutable solver state that every shot updates. During the solve `shot` holds the radiosity
/// each patch has already shot (B = shot + unshot; ShootingRun::finish forms B), so a receiver's
/// update touches only its unshot radiosity and its power.
struct ShotState {
  const partition::FrozenScene& s;
  std::array<std::vector<double>, 3>& unshot;
  std::array<std::vector<double>, 3>& shot;
  std::array<std::vector<double>, 3>& irradiance;  // Σ of ΔB_i F·V received so far, W/m²
  std::vector<double>& power;  // Σ_b ΔB_b · A per patch: what the shooter selection scans
  int bands;
};

/// Takes patch i's unshot radiosity for a shot: returns ΔB_i per band, moves it into `shot`,
/// and zeroes its unshot radiosity and power.
std::array<double, 3> take_unshot(ShotState& st, std::size_t i);

/// H_j += dB F V and ΔB_j += ρ_j dB F V for every receiver of the row; returns the power they received per band
/// (W, from the row's sums) and adds what they absorbed to `absorbed`.
std::array<double, 3> shoot_row(ShotState& st, const std::array<double, 3>& dB, const std::uint32_t* recv,
                                const double* fv, std::size_t count, const RowSums& sums,
                                std::array<CompensatedSum, 3>& absorbed);

/// The shooter selection (LOOP1) over power[begin, end): the first index of the largest value
/// (end if none is > 0) and the sum (four interleaved partial sums added in a fixed order).
struct Selection {
  std::size_t best;
  double best_power, sum;
};
[[nodiscard]] Selection select_shooter(const std::vector<double>& power, std::size_t begin, std::size_t end);

}  // namespace cellrad::solver::detail

namespace cellrad::solver {
class RayCaster;
}

namespace cellrad::solver::detail {

/// The visibility answers the row builds found, for their reverse pairs: patches of one range
/// [begin, begin + m), two bits per ordered pair (known, open), 32 pairs a 64-bit word. The ray of
/// a pair whose receiver sees the shooter's centroid in front of its plane is the segment between
/// the two offset centroids, and the reverse pair would cast the same segment the other way: the
/// build of row i records what its ray to j found at (i, j); the build of row j reads it back.
/// Threads: a build writes only its own row (its 256-receiver blocks are whole words, one task
/// each), and a build never reads the rows of shooters in its own batch, so nothing is read while
/// it is written and what a build reads never depends on the order the batch ran in.
class PairVisibility {
 public:
  PairVisibility(std::uint32_t begin, std::uint32_t m);
  [[nodiscard]] static std::uint64_t bytes_for(std::uint32_t m) {
    return std::uint64_t{m} * ((m + 31) / 32) * sizeof(std::uint64_t);
  }
  /// What the build of row `shooter` found for its ray to `receiver`: -1 not known, 0 occluded, 1 open.
  [[nodiscard]] int found(std::uint32_t shooter, std::uint32_t receiver) const {
    const std::uint64_t v = bits_[index(shooter, receiver)] >> shift(receiver);
    return (v & 1) ? static_cast<int>((v >> 1) & 1) : -1;
  }
  void record(std::uint32_t shooter, std::uint32_t receiver, bool open) {
    bits_[index(shooter, receiver)] |= (open ? std::uint64_t{3} : std::uint64_t{1}) << shift(receiver);
  }

 private:
  [[nodiscard]] std::size_t index(std::uint32_t i, std::uint32_t j) const {
    return std::size_t{i - begin_} * words_ + (j - begin_) / 32;
  }
  [[nodiscard]] unsigned shift(std::uint32_t j) const { return 2 * ((j - begin_) % 32); }
  struct Free {
    std::size_t bytes = 0;
    void operator()(std::uint64_t* p) const;
  };
  std::uint32_t begin_;
  std::size_t words_;
  // mmap'ed: zero pages until written.
  std::unique_ptr<std::uint64_t[], Free> bits_;
};

/// Builds rows (LOOP2) for shooters against the receivers [begin, end) and keeps the row cache
/// within its budget. With `reuse_rays`, a PairVisibility per range (charged to the same budget,
/// skipped when it does not fit) lets the reverse pair of every symmetric ray skip its ray.
class RowBuilder {
 public:
  /// `shadows`: when set, exact shadows (occluded point factors over this BVH) instead of rays.
  RowBuilder(const partition::FrozenScene& s, double cache_mb, bool reuse_rays = true,
             const OccluderSet* shadows = nullptr);
  void build(std::size_t shooter, std::uint32_t begin, std::uint32_t end, const RayCaster& rays, Row& row,
             SolveStats& stats);
  /// The rows of `count` shooters at once, in parallel over (receiver block, row): one parallel
  /// region for the batch instead of one per row. Row r's values depend only on the geometry
  /// and on the answers recorded by earlier batches (never on the thread count or task order).
  void build_many(const std::size_t* shooters, Row* const* rows, std::size_t count, std::uint32_t begin,
                  std::uint32_t end, const RayCaster& rays, SolveStats& stats);
  /// Claims `bytes` of the budget for a list kept elsewhere.
  bool reserve(std::uint64_t bytes, SolveStats& stats);
  /// Effects left out (ShootingOptions::occlusion, ::receivers): `occlusion` false gives every
  /// facing pair V = 1 (with `exact`, as exact shadows with an empty shaft: F; else as an open
  /// ray: F where the pair has a ray, 0 where nothing of the shooter is in front of the receiver's
  /// plane); `receivers` (per patch, 0: never lit) skips blocks of receivers that are all 0.
  void set_effects(bool occlusion, bool exact, const std::vector<std::uint8_t>* receivers) {
    occlusion_ = occlusion;
    occlusion_exact_ = exact;
    receivers_ = receivers;
  }
  /// The caller keeps the rows (the blocked solver's per-cell caches): every row built is left in
  /// its scratch vectors with `stored` false, and the budget covers only the pair tables.
  void leave_rows_to_caller() { arena_rows_ = false; }
  /// Bytes of the pair table of the receivers [begin, end) (0: none, or it did not fit).
  [[nodiscard]] std::uint64_t pair_table_bytes(std::uint32_t begin, std::uint32_t end) const;

 private:
  PairVisibility* pairs_for(std::uint32_t begin, std::uint32_t end, SolveStats& stats);
  /// The second half of build_many: each row's entries, left by its (row, block) tasks in the
  /// task buffers, gathered in receiver order into the arena (within the budget) or its scratch.
  void store_rows(Row* const* rows, std::size_t count, std::size_t blocks,
                  const std::vector<std::uint32_t>& task_count, SolveStats& stats);
  /// Takes `bytes` from the budget if they fit (reserve also counts them as a row or list).
  bool claim(std::uint64_t bytes);

  /// A 256-receiver block's bounds, to skip the block as a whole when no receiver in it can
  /// face the shooter: its centroids' box, and, when its normals agree to within `spread`,
  /// the first normal n and the least n·c over the block.
  struct BlockBound {
    Vec3 lo, hi, n;
    double spread = 2;  // max |n_j − n| (2: no common normal)
    double min_nc = 0;
  };
  const std::vector<BlockBound>& bounds_for(std::uint32_t begin, std::uint32_t end);
  [[nodiscard]] bool block_faces_away(const BlockBound& b, const Vec3& ci, const Vec3& ni,
                                      const PolygonView& poly) const;

  const partition::FrozenScene& s_;
  double plane_eps_, ray_offset_;
  std::uint64_t budget_bytes_, used_bytes_ = 0, pair_bytes_ = 0;  // pair tables count against the budget
  bool reuse_rays_;
  bool arena_rows_ = true;  // rows within the budget go to the arena (false: leave_rows_to_caller)
  const OccluderSet* shadows_;
  bool occlusion_ = true, occlusion_exact_ = false;
  const std::vector<std::uint8_t>* receivers_ = nullptr;
  std::map<std::uint32_t, std::unique_ptr<PairVisibility>> pairs_;  // by range begin; null: did not fit
  std::vector<std::uint32_t> task_recv_;  // a batch's entries, 256 slots per (row, block) task
  std::vector<double> task_fv_;
  RowArena arena_;          // the stored rows' lists
  std::vector<std::uint8_t> recorded_;  // per patch: its row's answers are in the pair table
  std::map<std::uint32_t, std::vector<BlockBound>> bounds_;  // by range begin
};

}  // namespace cellrad::solver::detail
