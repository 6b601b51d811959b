// View-factor matrices between groups of patches (view_factor_matrix.h): every facing patch pair
// through the pair cubature (pair_form_factor.cpp), the pairs that need no clipping and no
// shadow rays batched through the point kernel straight from precomputed receiver rules.
#include <cellrad/solver/tolerances.h>
#include <cellrad/solver/view_factor_matrix.h>
#include <cellrad/solver/occluded_form_factor.h>
#include <cellrad/solver/shaft.h>
#include <cellrad/solver/visibility.h>

#include "cubature.h"
#include "cubature_bound.h"
#include "facing.h"
#include "kernel/dispatch.h"
#include "shadow/shadow_tolerances.h"

#include <tbb/combinable.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <cmath>
#include <optional>
#include <string>
#include <unordered_map>
#include <bit>
#include <array>

namespace cellrad::solver {
namespace {

using detail::Cell;
using detail::PointBatch;
using detail::Scratch;
using detail::ShooterGeom;

// Above this many possible occluders the per-pair culling (O(candidates) per pair) costs more
// than it saves; every facing pair is then sampled. A performance threshold, not a tolerance.
constexpr std::size_t kMaxCulledOccluders = 256;
// Shooters of one row run in parallel in chunks of this many partial columns (memory: chunk ×
// rows doubles per row). A performance setting; the sums are in patch order for any value.
constexpr std::size_t kShooterChunk = 32;
// The mirrored half of a symmetric matrix is copied in tiles of this many rows and columns
// (2 × 64² doubles stay in L2). A performance setting.
constexpr std::size_t kMirrorTile = 64;
// The bounded rule's receivers go through the kernel in chunks of about this many points (memory:
// 7 doubles a point per thread). A performance setting; the sums are per receiver in rule order.
constexpr std::size_t kBoundedChunkPoints = 4096;

struct Box {
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  void add(const Vec3& p) {
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  [[nodiscard]] bool overlaps(const Box& o, double eps) const {
    return lo.x <= o.hi.x + eps && o.lo.x <= hi.x + eps && lo.y <= o.hi.y + eps && o.lo.y <= hi.y + eps &&
           lo.z <= o.hi.z + eps && o.lo.z <= hi.z + eps;
  }
};

struct LocalStats {
  std::uint64_t facing = 0, clipped = 0, shadowed = 0, rays = 0, evals = 0, not_converged = 0;
  int max_depth = 0;
  std::vector<std::uint64_t> depth_hist;
  void depth(int d, std::uint64_t count = 1) {
    if (static_cast<std::size_t>(d) >= depth_hist.size()) depth_hist.resize(d + 1, 0);
    depth_hist[d] += count;
    max_depth = std::max(max_depth, d);
  }
};

using detail::BoundedCandidate;
using detail::BoundedReceiver;

/// Buffers every element of which is written before it is read: growing them (the bounded, five-point
/// and ladder batches take turns at different sizes) zero-filled the new part each shooter, ~4.5 %
/// of the instructions (callgrind, cube 20 x 20).
using RawDoubles = std::vector<double, UninitializedAllocator<double>>;
/// Receiver points as the kernel reads them (PointBatch's layout) in such buffers.
struct RawPoints {
  RawDoubles x, y, z, nx, ny, nz;
  void clear() { for (auto* v : {&x, &y, &z, &nx, &ny, &nz}) v->clear(); }
  [[nodiscard]] std::size_t size() const { return x.size(); }
  [[nodiscard]] PointsView view() const { return {x.data(), y.data(), z.data(), nx.data(), ny.data(), nz.data(), size()}; }
};

/// Per-thread working memory of the matrix.
struct ShooterScratch {
  std::vector<BoundedCandidate> candidates;  // this shooter's receivers that may take the bounded rule
  std::vector<std::uint32_t> unbounded;      // those no order meets
  std::vector<BoundedReceiver> bounded;      // the others, on the bounded rule
  std::vector<BoundedReceiver> bounded22;    // those of them at 2 × 2 (rule22_)
  std::vector<BoundedReceiver> bounded5;     // those of them on the five-point rule (vertex_)
  std::vector<std::uint32_t> vstamp;         // per shared vertex: the shooter call that evaluated it
  std::uint32_t stamp = 0;
  std::vector<std::uint32_t> vlist;          // this shooter's vertices, in first-use order
  std::vector<double> vK, vKabs;             // per shared vertex: K and Σ|terms|/(2π)
  RawPoints bpts;                        // their rules' points, a chunk at a time
  RawDoubles bw;

  Scratch pair;
  std::vector<std::uint8_t> cls;
  std::vector<std::uint32_t> clean;  // receivers taking the batched path
  std::vector<std::vector<std::uint32_t>> clean_at;  // adaptive: those receivers by ladder order
  RawDoubles K, Kabs;  // the kernel's outputs
  std::vector<Vec3> corners;
  ShooterGeom geom;
  // Exact shadows: the shooter's penumbra planes of occluder occluders_[k] are
  // planes[pen[k] .. pen[k + 1]); pen[k] == pen[k + 1] with cannot_block[k]: it cannot block.
  std::vector<SidePlane> planes;
  std::vector<std::uint32_t> pen;
  std::vector<std::uint8_t> cannot_block;
};

/// What the exact-shadow pretests settle for one pair (MatrixBuilder::pair_shadow).
enum class PairShadow : std::uint8_t { none, covered, penumbra };

/// One shooter's output column: acc[I] += A_j F_{j→i}, the error estimates (eacc, a column of
/// scratch: adaptive only) and, when kept, the per-pair methods (ord, dep, ray); null pointers
/// are not kept.
struct Column {
  double* acc = nullptr;
  double* eacc = nullptr;
  std::uint8_t* ord = nullptr;
  std::uint8_t* dep = nullptr;
  std::uint32_t* ray = nullptr;
};

/// The options' and the row map's preconditions.
Status check_inputs(const partition::FrozenScene& scene, std::span<const std::uint32_t> row_of_patch,
                    std::size_t rows, const FormFactorOptions& o) {
  if (o.order < 1 || o.order > kMaxFormFactorOrder)
    return bad_input("", 0, "--ff-order must be in [1, " + std::to_string(kMaxFormFactorOrder) + "]");
  if (!(o.tolerance >= 0) || o.vis_samples < 0) return bad_input("", 0, "--ff-tol and --vis-samples must be >= 0");
  if (row_of_patch.size() != scene.size()) return Error{ErrorKind::SolverFailure, "row map does not match the scene", "", 0};
  for (auto r : row_of_patch)
    if (r >= rows && r != kObstructionOnly) return Error{ErrorKind::SolverFailure, "row index out of range", "", 0};
  return {};
}

/// The matrix computation: the per-patch geometry, rules and occluders prepared once, then one
/// column per row of shooters.
class MatrixBuilder {
 public:
  MatrixBuilder(const partition::FrozenScene& scene, std::span<const std::uint32_t> row_of_patch, std::size_t rows,
                const FormFactorOptions& o)
      : scene_(scene), row_of_patch_(row_of_patch), rows_(rows), o_(o), N_(scene.size()),
        eps_(tol::kPlaneSideRel * o.length_scale_m), adaptive_(o.tolerance > 0) {}

  /// Everything before the columns: bounds, rules, occluders and the ray caster.
  Status prepare(ViewFactorStats& stats);
  /// Column J (the patches of row J as shooters) of m.
  void fill_column(std::size_t J, ViewFactorMatrix& m, bool pair_methods);
  void fill_column_values(std::size_t J, const Column& col);
  /// Column J's exchange areas into acc[0, rows) (symmetric_: only [J + 1, rows) is meaningful),
  /// the row errors as fill_column adds them; no per-entry arrays.
  void fill_sparse_column(std::size_t J, double* acc);
  /// The facing receivers of shooter i over all patches (an upper bound of its non-zero
  /// entries); needs only patch_bounds (bounds_only).
  [[nodiscard]] std::uint64_t facing_receivers(std::size_t i);
  /// What estimate_sparse_view_factors reads: the rows' patches (symmetric()) and patch_bounds.
  void bounds_only() {
    group_rows();
    patch_bounds();
  }
  /// symmetric_: the entries above the diagonal from those below.
  void mirror_upper(ViewFactorMatrix& m) const;
  /// The per-thread statistics into the matrix's.
  void collect_stats(ViewFactorStats& S);
  /// The per-row error sums and maxima into m (adaptive).
  void collect_row_errors(ViewFactorMatrix& m);
  [[nodiscard]] bool symmetric() const { return symmetric_; }
  /// The exchange buffer is freshly allocated (calloc: reads as zeros), so columns need no zero-fill.
  void set_zeroed(bool z) { zeroed_ = z; }

 private:
  void patch_bounds();
  /// patches_of_row_, inv_area_of_row_, identity_rows_ and symmetric_ from row_of_patch_.
  void group_rows();
  void fixed_order_rules();
  void first_level_rules();
  void find_occluders();
  [[nodiscard]] bool may_block(std::size_t k, std::size_t j, std::size_t i, const Box& pair_box) const;
  [[nodiscard]] bool shadowed(std::size_t j, std::size_t i) const;
  void shooter_penumbrae(std::size_t i, ShooterScratch& ss) const;
  [[nodiscard]] PairShadow pair_shadow(std::size_t j, std::size_t i, const ShooterScratch& ss) const;
  [[nodiscard]] bool first_level_candidate(std::size_t j, std::size_t i, double& smin, double& rmin) const;
  [[nodiscard]] PatchRef patch_ref(std::size_t p) const;
  const std::vector<std::array<Vec3, 2>>& near_edges(std::size_t i, std::size_t j, ShooterScratch& ss) const;
  void add_pair(std::size_t j, const PairFormFactor& r, bool shadow, const Column& col, LocalStats& st) const;
  void pair_path(std::size_t j, std::size_t i, bool shadow, const Column& col, ShooterScratch& ss,
                 LocalStats& st) const;
  void run_kernel(const PointBatch& points, const std::vector<std::uint32_t>& offset, std::size_t stride,
                  const std::vector<std::uint32_t>& clean, ShooterScratch& ss) const;
  void first_level(std::size_t i, const std::vector<std::uint32_t>& clean, const Column& col, ShooterScratch& ss,
                   LocalStats& st) const;
  void rung(std::size_t i, int q, const std::vector<std::uint32_t>& clean, const Column& col, ShooterScratch& ss,
            LocalStats& st) const;
  void fixed_order_batch(const Column& col, ShooterScratch& ss, LocalStats& st) const;
  void bounded_batch(std::size_t i, const Column& col, ShooterScratch& ss, LocalStats& st) const;
  void bounded_stored(std::size_t i, const Column& col, ShooterScratch& ss, LocalStats& st) const;
  void bounded_five(std::size_t i, const Column& col, ShooterScratch& ss, LocalStats& st) const;
  void shared_vertices();
  bool settle_bounded(std::size_t i, const BoundedReceiver& br, double I, double round, const Column& col,
                      ShooterScratch& ss, LocalStats& st) const;
  void bounded_chunk(std::size_t i, std::size_t first, std::size_t last, const Column& col, ShooterScratch& ss,
                     LocalStats& st) const;
  void unbounded_clean(std::size_t i, std::size_t j, double area_S, const Column& col, ShooterScratch& ss,
                       LocalStats& st) const;
  void shoot(std::size_t i, const Column& col, std::uint32_t first_row = 0);

  const partition::FrozenScene& scene_;
  std::span<const std::uint32_t> row_of_patch_;
  std::size_t rows_;
  const FormFactorOptions& o_;
  std::size_t N_;
  double eps_;  // plane-side tolerance, m
  bool adaptive_;
  // Adaptive and every row one patch: each unordered pair is integrated once (receiver: the
  // higher row), its exchange area and estimate written to both entries; pair statistics count it
  // twice. Not at a fixed order: there a row sums to 1 to rounding only when all its entries
  // integrate over its own receiver points (the point kernel closes in an enclosure).
  bool symmetric_ = false;
  bool zeroed_ = false;  // set_zeroed
  bool identity_rows_ = false;  // row_of_patch_[p] == p for every patch (no obstruction-only ones)

  std::vector<std::vector<std::uint32_t>> patches_of_row_;
  std::vector<double> inv_area_of_row_;  // 1 / the row's area, 0 for rows of no area
  std::vector<double> plane_d_, radius_;
  std::vector<detail::CornerBall> ball_;  // adaptive: each patch's, for the ladder
  std::vector<detail::AffineCell> affine_;  // adaptive: each patch as a parallelogram (or not ok)
  // Adaptive: every parallelogram's 2 × 2 bounded rule (points 4p .. 4p + 4, weights in m²; zeros
  // for other patches), the order most far pairs take (28 doubles a patch).
  PointBatch rule22_;
  std::vector<double> rule22_w_;
  // Adaptive: the five-point rule's points. Every parallelogram's corners as shared vertices (a
  // corner position with a normal, bitwise: the cells of a grid with one normal share them, so a
  // shooter evaluates each once), vertex_of_[4p + k] its corner k's; centre_ its centre c.
  PointBatch vertex_, centre_;
  std::vector<std::uint32_t> vertex_of_;
  std::array<const double*, kMaxFormFactorOrder + 1> gauss_t_{}, gauss_w_{};  // detail::gauss01's
  std::vector<Box> box_;
  // Fixed order: every receiver's rule once (weights in m²), reused for all its unclipped pairs.
  std::vector<std::uint32_t> rule_offset_;
  PointBatch rules_;
  std::vector<double> rule_w_;
  // Adaptive: rules of triangle and quad receivers, `cells` per patch: rule k of patch p is
  // points[offset[cells·p + k]] .. [offset[cells·p + k + 1]].
  struct Rules {
    std::vector<std::uint32_t> offset;
    PointBatch points;
    std::vector<double> w;
  };
  Rules first_;                // the first level at Q: the rule and its four children's (5 cells)
  std::vector<Rules> rungs_;   // the ladder's rung q: the rules of order q and q + 1 (2 cells)
  std::vector<std::uint32_t> occluders_;
  bool sample_vis_ = false, cull_ = true;
  std::optional<RayCaster> caster_;
  std::optional<ShaftBvh> shadows_;
  PairVisibility vis_;

  /// Per thread: each row's Σ_J and max_J of the F-unit estimates F_error(I, J), the sums in
  /// fixed point (integer addition: the same total in any order, so for any thread count).
  struct RowErrors {
    std::vector<detail::U128> sum;
    std::vector<double> max;
  };
  void add_row_error(RowErrors& r, std::size_t I, double exchange_error) const;
  /// Column J's estimates (errors[I], exchange units) into the per-thread row sums and maxima.
  void add_column_errors(std::size_t J, double* errors);
  double* column_errors(std::size_t J, std::vector<double>& own);
  tbb::enumerable_thread_specific<std::vector<double>> column_errors_;
  tbb::enumerable_thread_specific<RowErrors> row_errors_;
  tbb::enumerable_thread_specific<ShooterScratch> scratch_;
  tbb::combinable<LocalStats> stats_;
};

void MatrixBuilder::patch_bounds() {
  plane_d_.assign(N_, 0.0);
  radius_.assign(N_, 0.0);
  box_.assign(N_, Box{});
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, N_, 256), [&](const auto& rg) {
    for (std::size_t p = rg.begin(); p != rg.end(); ++p) {
      const Vec3 c = scene_.centroid(p);
      plane_d_[p] = dot(scene_.normal(p), c);
      double r2 = 0;
      for (auto k = scene_.corner_offset[p]; k < scene_.corner_offset[p + 1]; ++k) {
        box_[p].add(scene_.corner(k));
        r2 = std::max(r2, dot(scene_.corner(k) - c, scene_.corner(k) - c));
      }
      radius_[p] = std::sqrt(r2) * (1 + tol::kBoundRoundUpRel);  // rounded up: a bound, not an estimate
    }
  });
}

void MatrixBuilder::fixed_order_rules() {
  rule_offset_.assign(N_ + 1, 0);
  std::vector<Vec3> P, pts;
  std::vector<double> w;
  std::vector<Cell> cells;
  for (std::size_t p = 0; p < N_; ++p) {
    P.clear();
    for (auto c = scene_.corner_offset[p]; c < scene_.corner_offset[p + 1]; ++c) P.push_back(scene_.corner(c));
    detail::polygon_rule(P, o_.order, cells, pts, w);
    for (const auto& q : pts) rules_.push(q, scene_.normal(p));
    rule_w_.insert(rule_w_.end(), w.begin(), w.end());
    rule_offset_[p + 1] = static_cast<std::uint32_t>(rules_.size());
  }
}

// Every triangle or quad receiver's first level (its rule and its four children's) and the
// ladder's rungs (its rules of order q and q + 1, q <= Q) once, so far pairs, which these settle,
// go through the batched kernel too. Not for parallelograms: the bounded rule settles their far
// pairs, and the few it does not go through integrate_pair (its ladder, the same sums), which
// saves the rules' memory (7 doubles a point, 38 points a quad at Q = 2).
void MatrixBuilder::first_level_rules() {
  std::vector<Vec3> pts;
  std::vector<double> w;
  // The cells' rules of every patch into r; cells_of(root) lists (cell, order) per rule.
  auto build = [&](Rules& r, std::size_t per_patch, auto cells_of) {
    r.offset.assign(per_patch * N_ + 1, 0);
    for (std::size_t p = 0; p < N_; ++p) {
      const auto nc = scene_.corners(p);
      Cell root;
      root.quad = nc == 4;
      const bool kept = (nc == 3 || nc == 4) && !affine_[p].ok;
      if (kept)
        for (std::size_t k = 0; k < nc; ++k) root.c[k] = scene_.corner(scene_.corner_offset[p] + k);
      const auto list = cells_of(root);
      for (std::size_t c = 0; c < per_patch; ++c) {
        if (kept) {
          pts.clear();
          w.clear();
          detail::cell_rule(list[c].first, list[c].second, pts, w);
          for (const auto& x : pts) r.points.push(x, scene_.normal(p));
          r.w.insert(r.w.end(), w.begin(), w.end());
        }
        r.offset[per_patch * p + c + 1] = static_cast<std::uint32_t>(r.points.size());
      }
    }
  };
  build(first_, 5, [&](const Cell& root) {
    std::array<std::pair<Cell, int>, 5> l;
    l[0] = {root, o_.order};
    const auto ch = detail::children(root);
    for (int c = 0; c < 4; ++c) l[1 + c] = {ch[c], o_.order};
    return l;
  });
  rungs_.assign(static_cast<std::size_t>(o_.order) + 1, Rules{});
  for (int q = 1; q <= o_.order && q < kMaxFormFactorOrder; ++q)
    build(rungs_[q], 2, [&](const Cell& root) { return std::array<std::pair<Cell, int>, 2>{{{root, q}, {root, q + 1}}}; });
}

// The five-point rule's tables: each parallelogram's centre, and its corners as vertices shared
// by every parallelogram with the same corner position and normal (bit for bit).
void MatrixBuilder::shared_vertices() {
  struct Key {
    std::array<std::uint64_t, 6> bits;
    bool operator==(const Key&) const = default;
  };
  struct Hash {
    std::size_t operator()(const Key& k) const {
      std::uint64_t h = 0;
      for (auto b : k.bits) h = mix64(h ^ b);
      return static_cast<std::size_t>(h);
    }
  };
  std::unordered_map<Key, std::uint32_t, Hash> index;
  vertex_.clear();
  centre_.clear();
  vertex_of_.assign(4 * N_, 0);
  for (std::size_t p = 0; p < N_; ++p) {
    const Vec3 n = scene_.normal(p);
    centre_.push(affine_[p].ok ? affine_[p].c : Vec3{}, n);
    if (!affine_[p].ok) continue;
    for (std::size_t k = 0; k < 4; ++k) {
      const Vec3 x = scene_.corner(scene_.corner_offset[p] + k);
      const Key key{{std::bit_cast<std::uint64_t>(x.x), std::bit_cast<std::uint64_t>(x.y), std::bit_cast<std::uint64_t>(x.z),
                     std::bit_cast<std::uint64_t>(n.x), std::bit_cast<std::uint64_t>(n.y), std::bit_cast<std::uint64_t>(n.z)}};
      const auto [it, fresh] = index.try_emplace(key, static_cast<std::uint32_t>(vertex_.size()));
      if (fresh) vertex_.push(x, n);
      vertex_of_[4 * p + k] = it->second;
    }
  }
}

// Possible occluders: patches with some scene point strictly behind their plane. A segment
// between two points on or in front of a patch's plane cannot cross the patch.
void MatrixBuilder::find_occluders() { occluders_ = possible_occluders(scene_, eps_); }

void MatrixBuilder::group_rows() {
  patches_of_row_.assign(rows_, {});
  for (std::size_t p = 0; p < N_; ++p)
    if (row_of_patch_[p] != kObstructionOnly) patches_of_row_[row_of_patch_[p]].push_back(static_cast<std::uint32_t>(p));
  inv_area_of_row_.assign(rows_, 0.0);
  for (std::size_t p = 0; p < N_; ++p)
    if (row_of_patch_[p] != kObstructionOnly) inv_area_of_row_[row_of_patch_[p]] += scene_.area[p];
  for (auto& a : inv_area_of_row_) a = a > 0 ? 1 / a : 0.0;
  identity_rows_ = rows_ == N_;
  for (std::size_t p = 0; p < N_ && identity_rows_; ++p) identity_rows_ = row_of_patch_[p] == p;
  symmetric_ = adaptive_ && std::all_of(patches_of_row_.begin(), patches_of_row_.end(), [](const auto& p) { return p.size() == 1; });
}

Status MatrixBuilder::prepare(ViewFactorStats& stats) {
  group_rows();
  patch_bounds();
  if (adaptive_) {
    for (int q = 1; q <= kMaxFormFactorOrder; ++q) detail::gauss01(q, gauss_t_[q], gauss_w_[q]);
    affine_.resize(N_);
    for (std::size_t p = 0; p < N_; ++p)
      if (scene_.corners(p) == 4) {
        Vec3 c[4];
        for (std::size_t k = 0; k < 4; ++k) c[k] = scene_.corner(scene_.corner_offset[p] + k);
        affine_[p] = detail::affine_cell(c, 4);
      }
    rule22_.clear();
    rule22_w_.assign(4 * N_, 0.0);
    for (std::size_t p = 0; p < N_; ++p) {  // detail::affine_rule's points and weights at 2 × 2
      const auto& A = affine_[p];
      const Vec3 n = scene_.normal(p);
      for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
          rule22_.push(A.ok ? detail::affine_point(A, gauss_t_[2][a], gauss_t_[2][b]) : Vec3{}, n);
          rule22_w_[4 * p + 2 * a + b] = A.ok ? 4 * gauss_w_[2][a] * gauss_w_[2][b] * A.jac : 0.0;
        }
    }
    shared_vertices();
    first_level_rules();  // after affine_: parallelograms keep none
    ball_.resize(N_);
    for (std::size_t p = 0; p < N_; ++p) ball_[p] = detail::corner_ball(patch_ref(p).polygon);
  }
  else fixed_order_rules();
  find_occluders();
  stats.possible_occluders = occluders_.size();
  sample_vis_ = (o_.vis_samples > 0 || o_.exact_shadows) && !occluders_.empty();
  cull_ = occluders_.size() <= kMaxCulledOccluders;
  stats.occluders_culled_per_pair = cull_;
  if (sample_vis_ && o_.exact_shadows) {
    auto b = ShaftBvh::build(scene_, occluders_);  // only patches that can block anything
    if (!b) return b.error();
    shadows_.emplace(std::move(b.value()));
  } else if (sample_vis_) {
    auto rc = RayCaster::build(scene_);
    if (!rc) return rc.error();
    caster_.emplace(std::move(rc.value()));
  }
  vis_ = PairVisibility{caster_ ? &*caster_ : nullptr, tol::kRayOffsetRel * scene_.diagonal, &scene_,
                        shadows_ ? &*shadows_ : nullptr};
  return {};
}

// Could patch k block a segment from receiver j to shooter i? (see find_occluders)
bool MatrixBuilder::may_block(std::size_t k, std::size_t j, std::size_t i, const Box& pair_box) const {
  if (k == i || k == j || !box_[k].overlaps(pair_box, eps_)) return false;
  const Vec3 ni = scene_.normal(i), nj = scene_.normal(j), nk = scene_.normal(k);
  bool front_i = false, front_j = false;
  for (auto c = scene_.corner_offset[k]; c < scene_.corner_offset[k + 1]; ++c) {
    front_i = front_i || dot(ni, scene_.corner(c)) - plane_d_[i] > eps_;
    front_j = front_j || dot(nj, scene_.corner(c)) - plane_d_[j] > eps_;
  }
  if (!front_i || !front_j) return false;
  for (std::size_t p : {i, j})
    for (auto c = scene_.corner_offset[p]; c < scene_.corner_offset[p + 1]; ++c)
      if (dot(nk, scene_.corner(c)) - plane_d_[k] < -eps_) return true;
  return false;
}

bool MatrixBuilder::shadowed(std::size_t j, std::size_t i) const {
  if (!sample_vis_) return false;
  if (!cull_) return true;
  Box pb = box_[i];
  pb.add(box_[j].lo);
  pb.add(box_[j].hi);
  for (auto k : occluders_)
    if (may_block(k, j, i, pb)) return true;
  return false;
}

// Exact shadows, per shooter i: each possible occluder's penumbra planes (penumbra_planes), once.
void MatrixBuilder::shooter_penumbrae(std::size_t i, ShooterScratch& ss) const {
  ss.planes.clear();
  ss.pen.assign(1, 0);
  ss.cannot_block.clear();
  const PolygonView S = patch_ref(i).polygon;
  const Vec3 nS = scene_.normal(i), cS = scene_.centroid(i);
  for (auto k : occluders_) {
    const bool blocks = k != i && penumbra_planes(S, nS, cS, patch_ref(k).polygon, eps_, ss.planes);
    ss.cannot_block.push_back(!blocks);
    ss.pen.push_back(static_cast<std::uint32_t>(ss.planes.size()));
  }
}

// Exact shadows, a pair shadowed() keeps: `none` when receiver j's box lies outside the penumbra
// of every occluder that may block (then no segment from j to i meets one: the pair is an
// unobstructed pair, bit for bit), `covered` when one of those hides all of i from all of j
// (occluder_hides_pair: every point's occluded factor is exactly 0), else `penumbra`.
PairShadow MatrixBuilder::pair_shadow(std::size_t j, std::size_t i, const ShooterScratch& ss) const {
  Box pb = box_[i];
  pb.add(box_[j].lo);
  pb.add(box_[j].hi);
  const double slack = shadow_tol::kPenumbraSlackRel * scene_.diagonal;
  bool penumbra = false;
  for (std::size_t t = 0; t < occluders_.size(); ++t) {
    const auto k = occluders_[t];
    if (ss.cannot_block[t] || !may_block(k, j, i, pb)) continue;
    const std::span<const SidePlane> planes{ss.planes.data() + ss.pen[t], ss.pen[t + 1] - ss.pen[t]};
    if (box_outside_penumbra(planes, box_[j].lo, box_[j].hi, slack)) continue;
    if (occluder_hides_pair(patch_ref(j).polygon, patch_ref(i).polygon, patch_ref(k).polygon)) return PairShadow::covered;
    penumbra = true;
  }
  return penumbra ? PairShadow::penumbra : PairShadow::none;
}

// integrate_pair's own decisions for a clean pair, on the same planes (through corner 0): no
// clipping either way, and not touching (which starts one level down).
bool MatrixBuilder::first_level_candidate(std::size_t j, std::size_t i, double& smin, double& rmin) const {
  const Vec3 nr = scene_.normal(j), ns = scene_.normal(i);
  const double dR = dot(nr, scene_.corner(scene_.corner_offset[j])), dS = dot(ns, scene_.corner(scene_.corner_offset[i]));
  smin = 1e300;
  rmin = 1e300;
  for (auto c = scene_.corner_offset[i]; c < scene_.corner_offset[i + 1]; ++c) smin = std::min(smin, dot(nr, scene_.corner(c)) - dR);
  for (auto c = scene_.corner_offset[j]; c < scene_.corner_offset[j + 1]; ++c) rmin = std::min(rmin, dot(ns, scene_.corner(c)) - dS);
  if (smin < -eps_ || rmin < -eps_) return false;  // clipped
  return !(smin <= eps_ && rmin <= eps_);          // touching
}

PatchRef MatrixBuilder::patch_ref(std::size_t p) const {
  const auto b = scene_.corner_offset[p];
  return PatchRef{{scene_.vx.data() + b, scene_.vy.data() + b, scene_.vz.data() + b, scene_.corners(p)},
                  scene_.normal(p), scene_.area[p], static_cast<std::uint32_t>(p)};
}

// The shooter i's edges off the receiver j's plane, as integrate_pair lists them (in ss).
const std::vector<std::array<Vec3, 2>>& MatrixBuilder::near_edges(std::size_t i, std::size_t j,
                                                                  ShooterScratch& ss) const {
  auto& edges = ss.pair.near_edges;
  edges.clear();
  const auto m = static_cast<std::size_t>(scene_.corners(i));
  const Vec3 nr = scene_.normal(j);
  const double dR = dot(nr, scene_.corner(scene_.corner_offset[j]));
  for (std::size_t k = 0; k < m; ++k) {
    const Vec3 a = scene_.corner(scene_.corner_offset[i] + k);
    const Vec3 b = scene_.corner(scene_.corner_offset[i] + (k + 1 == m ? 0 : k + 1));
    if (std::fabs(dot(nr, a) - dR) <= eps_ && std::fabs(dot(nr, b) - dR) <= eps_) continue;
    edges.push_back({a, b});
  }
  return edges;
}

void MatrixBuilder::add_pair(std::size_t j, const PairFormFactor& r, bool shadow, const Column& col,
                             LocalStats& st) const {
  const auto I = row_of_patch_[j];
  col.acc[I] += scene_.area[j] * r.F;
  if (col.eacc) col.eacc[I] += scene_.area[j] * r.error_estimate;
  const std::uint64_t n = symmetric_ ? 2 : 1;  // ordered pairs this computation stands for
  st.clipped += n * r.method.clipped;
  st.shadowed += n * shadow;
  st.rays += r.method.rays;
  st.evals += r.method.evaluations;
  st.not_converged += n * !r.method.converged;
  st.depth(r.method.depth, n);
  if (col.ord) {
    col.ord[I] = std::max(col.ord[I], static_cast<std::uint8_t>(r.method.order));
    col.dep[I] = std::max(col.dep[I], static_cast<std::uint8_t>(r.method.depth));
    col.ray[I] += static_cast<std::uint32_t>(std::min<std::uint64_t>(r.method.rays, 0xffffffffu));
  }
}

// One pair through integrate_pair, added into the column.
void MatrixBuilder::pair_path(std::size_t j, std::size_t i, bool shadow, const Column& col, ShooterScratch& ss,
                              LocalStats& st) const {
  const auto r = detail::integrate_pair(patch_ref(j), patch_ref(i), o_, eps_, shadow ? vis_ : PairVisibility{}, ss.pair);
  add_pair(j, r, shadow, col, st);
}

// The kernel over the clean receivers' points (`stride` offsets per receiver in `offset`), run by
// run of consecutive receivers straight from the rule arrays (no copies), into ss.K and ss.Kabs.
void MatrixBuilder::run_kernel(const PointBatch& points, const std::vector<std::uint32_t>& offset,
                               std::size_t stride, const std::vector<std::uint32_t>& clean,
                               ShooterScratch& ss) const {
  std::size_t M = 0;
  for (auto j : clean) M += offset[stride * (j + 1)] - offset[stride * j];
  ss.K.resize(M);
  ss.Kabs.resize(M);
  std::size_t q = 0;
  for (std::size_t a = 0; a < clean.size();) {
    std::size_t b = a + 1;
    while (b < clean.size() && clean[b] == clean[b - 1] + 1) ++b;
    const auto k0 = offset[stride * clean[a]], k1 = offset[stride * (clean[b - 1] + 1)];
    kernel::active().form_factors_bounded(ss.geom.view(), points.view(k0, k1 - k0), ss.K.data() + q,
                                          ss.Kabs.data() + q);
    q += k1 - k0;
    a = b;
  }
}

// Adaptive, batched: the first level at order q of every candidate receiver whose ladder order is
// q; a pair it settles gets exactly integrate_pair's result (same cells, same sums), the others go
// through integrate_pair.
void MatrixBuilder::first_level(std::size_t i, const std::vector<std::uint32_t>& clean, const Column& col,
                                ShooterScratch& ss, LocalStats& st) const {
  const auto& F1 = first_;
  run_kernel(F1.points, F1.offset, 5, clean, ss);
  std::size_t q = 0;
  const auto m = static_cast<std::size_t>(scene_.corners(i));
  for (auto j : clean) {
    double v[5] = {0, 0, 0, 0, 0}, rnd[5] = {0, 0, 0, 0, 0};
    for (int c = 0; c < 5; ++c)
      for (auto k = F1.offset[5 * j + c]; k < F1.offset[5 * j + c + 1]; ++k, ++q) {
        v[c] += F1.w[k] * ss.K[q];
        rnd[c] += F1.w[k] * detail::kernel_rounding(ss.Kabs[q], m);
      }
    Scratch::Leaf L;
    const auto nc = scene_.corners(j);
    L.cell.quad = nc == 4;
    for (std::size_t k = 0; k < nc; ++k) L.cell.c[k] = scene_.corner(scene_.corner_offset[j] + k);
    L.coarse = v[0];
    for (int c = 0; c < 4; ++c) { L.child[c] = v[1 + c]; L.fine += L.child[c]; L.round += rnd[1 + c]; }
    L.err = detail::leaf_error(L, near_edges(i, j, ss));
    const double A = scene_.area[j];
    if (!(L.err <= std::max(o_.tolerance * std::fabs(L.fine), detail::absolute_floor(o_) * A))) {
      pair_path(j, i, false, col, ss, st);
      continue;
    }
    const double sum_rounding = detail::gamma_n(4.0 * static_cast<double>(detail::rule_size(L.cell, o_.order)) + 8) *
                                std::fabs(L.fine);
    PairFormFactor r;
    r.F = std::min(1.0, L.fine / A);
    r.error_estimate = (L.err + L.round + sum_rounding) / A;
    r.method.order = o_.order;
    r.method.depth = 1;
    r.method.evaluations = F1.offset[5 * j + 5] - F1.offset[5 * j];
    add_pair(j, r, false, col, st);
  }
}

// The ladder's rung q, batched: the rules of order q and q + 1 of every receiver whose ladder
// starts at q; a pair it settles gets exactly integrate_pair's result (same rules, same sums), the
// others go through integrate_pair (which climbs on).
void MatrixBuilder::rung(std::size_t i, int q_order, const std::vector<std::uint32_t>& clean, const Column& col,
                         ShooterScratch& ss, LocalStats& st) const {
  const auto& Rq = rungs_[q_order];
  run_kernel(Rq.points, Rq.offset, 2, clean, ss);
  std::size_t q = 0;
  const auto m = static_cast<std::size_t>(scene_.corners(i));
  for (auto j : clean) {
    double v[2] = {0, 0}, rnd = 0;
    for (int c = 0; c < 2; ++c)
      for (auto k = Rq.offset[2 * j + c]; k < Rq.offset[2 * j + c + 1]; ++k, ++q) {
        v[c] += Rq.w[k] * ss.K[q];
        if (c == 1) rnd += Rq.w[k] * detail::kernel_rounding(ss.Kabs[q], m);
      }
    Cell root;
    const auto nc = scene_.corners(j);
    root.quad = nc == 4;
    for (std::size_t k = 0; k < nc; ++k) root.c[k] = scene_.corner(scene_.corner_offset[j] + k);
    const auto L = detail::rung_leaf(root, v[0], v[1], rnd, near_edges(i, j, ss));
    if (!detail::rung_accepts(L, o_, scene_.area[j])) {
      pair_path(j, i, false, col, ss, st);
      continue;
    }
    auto r = detail::rung_result(L, q_order, scene_.area[j]);
    r.method.evaluations = Rq.offset[2 * j + 2] - Rq.offset[2 * j];
    add_pair(j, r, false, col, st);
  }
}

// The batched fixed-order path: Σ_q w_q K_q per clean receiver in rule order, then / A_j (the sum
// integrate_pair forms).
void MatrixBuilder::fixed_order_batch(const Column& col, ShooterScratch& ss, LocalStats& st) const {
  run_kernel(rules_, rule_offset_, 1, ss.clean, ss);
  st.evals += ss.K.size();
  st.depth(0, (symmetric_ ? 2 : 1) * ss.clean.size());
  std::size_t q = 0;
  for (auto j : ss.clean) {
    double sum = 0;
    for (auto k = rule_offset_[j]; k < rule_offset_[j + 1]; ++k, ++q) sum += rule_w_[k] * ss.K[q];
    const auto I = row_of_patch_[j];
    col.acc[I] += scene_.area[j] * std::min(1.0, sum / scene_.area[j]);
    if (col.ord) col.ord[I] = std::max(col.ord[I], static_cast<std::uint8_t>(o_.order));
  }
}

// The bounded rule, batched (integrate_pair's bounded_pair, the same rule and sums): the receivers'
// points a chunk at a time through the kernel; a pair whose bound misses the tolerance for the F
// found goes through integrate_pair.
void MatrixBuilder::bounded_batch(std::size_t i, const Column& col, ShooterScratch& ss, LocalStats& st) const {
  // 2 × 2 receivers from their stored rules; the others' points built here, a chunk at a time.
  ss.bounded22.clear();
  ss.bounded5.clear();
  std::size_t kept = 0;
  for (const auto& br : ss.bounded)
    if (br.b.five) ss.bounded5.push_back(br);
    else if (br.b.q1 == 2 && br.b.q2 == 2) ss.bounded22.push_back(br);
    else ss.bounded[kept++] = br;
  ss.bounded.resize(kept);
  if (!ss.bounded5.empty()) bounded_five(i, col, ss, st);
  if (!ss.bounded22.empty()) bounded_stored(i, col, ss, st);
  std::size_t first = 0, points = 0;
  for (std::size_t r = 0; r < ss.bounded.size(); ++r) {
    points += static_cast<std::size_t>(ss.bounded[r].b.q1) * static_cast<std::size_t>(ss.bounded[r].b.q2);
    if (points >= kBoundedChunkPoints || r + 1 == ss.bounded.size()) {
      bounded_chunk(i, first, r + 1, col, ss, st);
      first = r + 1;
      points = 0;
    }
  }
}

void MatrixBuilder::bounded_chunk(std::size_t i, std::size_t first, std::size_t last, const Column& col,
                                  ShooterScratch& ss, LocalStats& st) const {
  auto& P = ss.bpts;
  P.clear();
  ss.bw.clear();
  std::size_t total = 0;
  for (std::size_t r = first; r < last; ++r)
    total += static_cast<std::size_t>(ss.bounded[r].b.q1) * static_cast<std::size_t>(ss.bounded[r].b.q2);
  for (auto* v : {&P.x, &P.y, &P.z, &P.nx, &P.ny, &P.nz, &ss.bw}) v->resize(total);
  std::size_t at = 0;
  for (std::size_t r = first; r < last; ++r) {  // detail::affine_rule's points and weights, in place
    const auto j = ss.bounded[r].j;
    const auto& A = affine_[j];
    const Vec3 n = scene_.normal(j);
    const double *t1 = gauss_t_[ss.bounded[r].b.q1], *w1 = gauss_w_[ss.bounded[r].b.q1];
    const double *t2 = gauss_t_[ss.bounded[r].b.q2], *w2 = gauss_w_[ss.bounded[r].b.q2];
    for (int a = 0; a < ss.bounded[r].b.q1; ++a)
      for (int b = 0; b < ss.bounded[r].b.q2; ++b, ++at) {
        const Vec3 x = detail::affine_point(A, t1[a], t2[b]);
        P.x[at] = x.x; P.y[at] = x.y; P.z[at] = x.z;
        P.nx[at] = n.x; P.ny[at] = n.y; P.nz[at] = n.z;
        ss.bw[at] = 4 * w1[a] * w2[b] * A.jac;
      }
  }
  ss.K.resize(P.size());
  ss.Kabs.resize(P.size());
  kernel::active().form_factors_bounded(ss.geom.view(), P.view(), ss.K.data(), ss.Kabs.data());
  const auto m = static_cast<std::size_t>(scene_.corners(i));
  std::size_t q = 0;
  std::uint64_t accepted = 0, evals = 0;
  for (std::size_t r = first; r < last; ++r) {
    const auto& br = ss.bounded[r];
    const std::size_t n = static_cast<std::size_t>(br.b.q1) * static_cast<std::size_t>(br.b.q2);
    double I = 0, round = 0;
    for (std::size_t k = 0; k < n; ++k, ++q) {
      I += ss.bw[q] * ss.K[q];
      round += ss.bw[q] * detail::kernel_rounding(ss.Kabs[q], m);
    }
    evals += n;  // a pair that fails spent them here; integrate_pair evaluates again
    accepted += settle_bounded(i, br, I, round, col, ss, st);
  }
  st.evals += evals;
  st.depth(0, (symmetric_ ? 2 : 1) * accepted);
}

// The 2 × 2 receivers (ss.bounded22, ascending) through the kernel straight from rule22_, run by
// run of consecutive receivers (no copies); the same points, weights and sums as bounded_chunk.
void MatrixBuilder::bounded_stored(std::size_t i, const Column& col, ShooterScratch& ss, LocalStats& st) const {
  const auto& list = ss.bounded22;
  ss.K.resize(4 * list.size());
  ss.Kabs.resize(4 * list.size());
  std::size_t q = 0;
  for (std::size_t a = 0; a < list.size();) {
    std::size_t b = a + 1;
    while (b < list.size() && list[b].j == list[b - 1].j + 1) ++b;
    const std::size_t k0 = 4 * static_cast<std::size_t>(list[a].j), count = 4 * (b - a);
    kernel::active().form_factors_bounded(ss.geom.view(), rule22_.view(k0, count), ss.K.data() + q,
                                          ss.Kabs.data() + q);
    q += count;
    a = b;
  }
  const auto m = static_cast<std::size_t>(scene_.corners(i));
  std::uint64_t accepted = 0;
  q = 0;
  for (const auto& br : list) {
    const double* w = &rule22_w_[4 * static_cast<std::size_t>(br.j)];
    double I = 0, round = 0;
    for (std::size_t k = 0; k < 4; ++k, ++q) {
      I += w[k] * ss.K[q];
      round += w[k] * detail::kernel_rounding(ss.Kabs[q], m);
    }
    accepted += settle_bounded(i, br, I, round, col, ss, st);
  }
  st.evals += 4 * list.size();
  st.depth(0, (symmetric_ ? 2 : 1) * accepted);
}

// The five-point receivers (ss.bounded5, ascending): the kernel at their centres (runs of
// consecutive receivers straight from centre_) and once at each of their shared corners (gathered
// in first-use order, a fixed order of the geometry), then per receiver
// I = w_c K(c) + w_v (K(C_0) + K(C_1) + K(C_2) + K(C_3)), w_c = (8/3) jac, w_v = jac/3.
void MatrixBuilder::bounded_five(std::size_t i, const Column& col, ShooterScratch& ss, LocalStats& st) const {
  const auto& list = ss.bounded5;
  if (ss.vstamp.size() != vertex_.size()) {
    ss.vstamp.assign(vertex_.size(), 0);
    ss.vK.resize(vertex_.size());
    ss.vKabs.resize(vertex_.size());
    ss.stamp = 0;
  }
  if (++ss.stamp == 0) {  // wrapped: no vertex carries the new stamp
    std::fill(ss.vstamp.begin(), ss.vstamp.end(), 0);
    ss.stamp = 1;
  }
  ss.vlist.clear();
  for (const auto& br : list)
    for (std::size_t k = 0; k < 4; ++k) {
      const auto v = vertex_of_[4 * static_cast<std::size_t>(br.j) + k];
      if (ss.vstamp[v] != ss.stamp) {
        ss.vstamp[v] = ss.stamp;
        ss.vlist.push_back(v);
      }
    }
  auto& P = ss.bpts;
  const std::size_t nv = ss.vlist.size();
  for (auto* v : {&P.x, &P.y, &P.z, &P.nx, &P.ny, &P.nz}) v->resize(nv);
  for (std::size_t t = 0; t < nv; ++t) {
    const auto v = ss.vlist[t];
    P.x[t] = vertex_.x[v]; P.y[t] = vertex_.y[v]; P.z[t] = vertex_.z[v];
    P.nx[t] = vertex_.nx[v]; P.ny[t] = vertex_.ny[v]; P.nz[t] = vertex_.nz[v];
  }
  ss.K.resize(std::max(nv, list.size()));
  ss.Kabs.resize(ss.K.size());
  kernel::active().form_factors_bounded(ss.geom.view(), P.view(), ss.K.data(), ss.Kabs.data());
  for (std::size_t t = 0; t < nv; ++t) {
    ss.vK[ss.vlist[t]] = ss.K[t];
    ss.vKabs[ss.vlist[t]] = ss.Kabs[t];
  }
  std::size_t q = 0;
  for (std::size_t a = 0; a < list.size();) {  // the centres, run by run (after the vertices' K)
    std::size_t b = a + 1;
    while (b < list.size() && list[b].j == list[b - 1].j + 1) ++b;
    kernel::active().form_factors_bounded(ss.geom.view(), centre_.view(list[a].j, b - a), ss.K.data() + q,
                                          ss.Kabs.data() + q);
    q += b - a;
    a = b;
  }
  // kernel_rounding(kabs, m) = γ(16 + 2m)·kabs: the factor once, on the weighted sums of kabs.
  const double rf = detail::kernel_rounding(1.0, static_cast<std::size_t>(scene_.corners(i)));
  std::uint64_t accepted = 0;
  for (std::size_t r = 0; r < list.size(); ++r) {
    const auto& br = list[r];
    const double jac = affine_[br.j].jac, wc = detail::five_centre_weight(jac), wv = detail::five_corner_weight(jac);
    const std::uint32_t* v = &vertex_of_[4 * static_cast<std::size_t>(br.j)];
    const double I = wc * ss.K[r] + wv * ((ss.vK[v[0]] + ss.vK[v[1]]) + (ss.vK[v[2]] + ss.vK[v[3]]));
    const double round =
        rf * (wc * ss.Kabs[r] + wv * ((ss.vKabs[v[0]] + ss.vKabs[v[1]]) + (ss.vKabs[v[2]] + ss.vKabs[v[3]])));
    accepted += settle_bounded(i, br, I, round * (1 + 8 * detail::kUnitRoundoff), col, ss, st);
  }
  st.evals += nv + list.size();
  st.depth(0, (symmetric_ ? 2 : 1) * accepted);
}

// A bounded pair's sums: accepted, add_pair's sums for a depth-0, unclipped, unshadowed,
// converged pair without rays (the caller counts its depth); else integrate_pair takes it.
bool MatrixBuilder::settle_bounded(std::size_t i, const BoundedReceiver& br, double I, double round,
                                   const Column& col, ShooterScratch& ss, LocalStats& st) const {
  const double A = scene_.area[br.j];
  if (!detail::bounded_accepts(br.b, I, A, o_)) {
    pair_path(br.j, i, false, col, ss, st);
    return false;
  }
  const auto res = detail::bounded_result(br.b, I, round, A);
  const auto row = row_of_patch_[br.j];
  col.acc[row] += A * res.F;
  if (col.eacc) col.eacc[row] += A * res.error_estimate;
  if (col.ord) col.ord[row] = std::max(col.ord[row], static_cast<std::uint8_t>(res.method.order));
  return true;
}

// A clean pair the bounded rule does not take: integrate_pair when there are no batched rules,
// else the ladder's first rung (adaptive; 0: none, the first level at Q) or the fixed order's batch.
void MatrixBuilder::unbounded_clean(std::size_t i, std::size_t j, double area_S, const Column& col,
                                    ShooterScratch& ss, LocalStats& st) const {
  if (adaptive_ && first_.offset[5 * j + 5] == first_.offset[5 * j]) {  // no batched rules
    pair_path(j, i, false, col, ss, st);
    return;
  }
  const int q = adaptive_ ? detail::ladder_order(ball_[j], ball_[i], area_S, o_) : 0;
  (q == 0 ? ss.clean : ss.clean_at[q]).push_back(static_cast<std::uint32_t>(j));
}

// Adds A_j·F_{j→i} for every receiver j into the column; the order of the additions depends on
// the geometry only.
// Receivers in rows below first_row are skipped (symmetric_: their entries are mirrored).
void MatrixBuilder::shoot(std::size_t i, const Column& col, std::uint32_t first_row) {
  auto& ss = scratch_.local();
  auto& st = stats_.local();
  ss.cls.resize(N_);
  // Rows in patch order: receivers below first_row are all skipped, so only [base, N) is
  // classified (the symmetric matrix's later columns: half the pairs).
  const std::size_t base = identity_rows_ ? std::min<std::size_t>(i, first_row) : 0;
  const detail::PatchPlanes planes{scene_.cx.data() + base, scene_.cy.data() + base, scene_.cz.data() + base,
                                   scene_.nx.data() + base, scene_.ny.data() + base, scene_.nz.data() + base,
                                   plane_d_.data() + base, radius_.data() + base, N_ - base};
  detail::classify_patch_pairs(planes, i - base, eps_, ss.cls.data() + base);
  ss.corners.clear();
  for (auto c = scene_.corner_offset[i]; c < scene_.corner_offset[i + 1]; ++c) ss.corners.push_back(scene_.corner(c));
  ss.geom.set(ss.corners.data(), ss.corners.size());
  ss.clean.clear();
  ss.candidates.clear();
  ss.unbounded.clear();
  ss.bounded.clear();
  ss.clean_at.resize(adaptive_ ? rungs_.size() : 0);
  for (auto& l : ss.clean_at) l.clear();
  const PatchRef shooter = patch_ref(i);
  const Vec3 cS = detail::corner_mean(ss.corners.data(), ss.corners.size());
  const double rS = detail::corner_radius(ss.corners.data(), ss.corners.size(), cS);
  std::uint64_t facing = 0;
  const bool pretest = shadows_ && cull_;
  if (pretest) shooter_penumbrae(i, ss);
  for (std::size_t j = identity_rows_ ? first_row : 0; j < N_; ++j) {
    std::uint8_t c = ss.cls[j];
    if (c == detail::kPairZero || row_of_patch_[j] == kObstructionOnly || row_of_patch_[j] < first_row) continue;
    if (c == detail::kPairExact) {
      c = detail::classify_patch_pair(scene_, plane_d_.data(), j, i, eps_);
      if (c == detail::kPairZero) continue;
    }
    ++facing;
    bool shadow = shadowed(j, i);
    if (shadow && pretest) {
      const PairShadow ps = pair_shadow(j, i, ss);
      if (ps == PairShadow::covered) {  // exactly 0, no point evaluated
        PairFormFactor r;
        r.error_estimate = adaptive_ ? 0.0 : r.error_estimate;
        r.method.order = o_.order;
        r.method.shadowed = true;
        add_pair(j, r, true, col, st);
        continue;
      }
      shadow = ps == PairShadow::penumbra;
    }
    double smin = 0, rmin = 0;
    const bool candidate = c == detail::kPairClean && !shadow && (!adaptive_ || first_level_candidate(j, i, smin, rmin));
    if (candidate && adaptive_ && affine_[j].ok) {  // the bounded rule first (integrate_pair's order), below
      ss.candidates.push_back({static_cast<std::uint32_t>(j), smin, rmin});
      continue;
    }
    if (!candidate) {
      pair_path(j, i, shadow, col, ss, st);
      continue;
    }
    unbounded_clean(i, j, shooter.area, col, ss, st);
  }
  // Deterministic for any thread count: a column's additions follow the receivers' fixed order, the
  // bounded pairs after the loop. (When a row groups several patches, several receivers add into one
  // entry, so deferring the bounded pairs changed the last bits against the order before it.)
  if (!ss.candidates.empty()) {
    detail::choose_bounded_many(ss.candidates, affine_.data(), scene_.area.data(), scene_.nx.data(), scene_.ny.data(),
                                scene_.nz.data(), cS, rS, scene_.normal(i), shooter.area, eps_, o_, ss.bounded,
                                ss.unbounded);
    for (auto j : ss.unbounded) unbounded_clean(i, j, shooter.area, col, ss, st);
  }
  st.facing += (symmetric_ ? 2 : 1) * facing;
  if (!adaptive_) {
    if (!ss.clean.empty()) fixed_order_batch(col, ss, st);
    return;
  }
  if (!ss.bounded.empty()) bounded_batch(i, col, ss, st);
  for (int q = 1; q < static_cast<int>(ss.clean_at.size()); ++q)
    if (!ss.clean_at[q].empty()) rung(i, q, ss.clean_at[q], col, ss, st);
  if (!ss.clean.empty()) first_level(i, ss.clean, col, ss, st);
}

void MatrixBuilder::add_row_error(RowErrors& r, std::size_t I, double exchange_error) const {
  if (r.sum.empty()) {
    r.sum.assign(rows_, 0);
    r.max.assign(rows_, 0.0);
  }
  if (!(exchange_error > 0) || !(inv_area_of_row_[I] > 0)) return;
  const double e = exchange_error * inv_area_of_row_[I] * (1 + 2 * detail::kUnitRoundoff);  // >= error / A
  r.max[I] = std::max(r.max[I], e);
  r.sum[I] += detail::fixed_point_up(e);
}

// Each column is written by one task in a fixed order: identical for any thread count. A row of
// several patches runs its shooters in parallel into partial columns summed in patch order.
// Adaptive: the column's estimates go into a scratch column, then into the rows' sums and maxima
// (and into m.error when every entry's estimate is kept).
void MatrixBuilder::fill_column(std::size_t J, ViewFactorMatrix& m, bool pair_methods) {
  const std::size_t rows = rows_;
  std::vector<double> own;
  double* errors = adaptive_ ? column_errors(J, own) : nullptr;
  Column col{&m.exchange[J * rows], errors,
             pair_methods ? &m.order[J * rows] : nullptr, pair_methods ? &m.depth[J * rows] : nullptr,
             pair_methods ? &m.rays[J * rows] : nullptr};
  fill_column_values(J, col);
  if (!adaptive_) return;
  // Symmetric: column J holds rows > J; each such entry also stands for its mirror (J, I).
  const std::size_t first = symmetric_ ? J + 1 : 0;
  if (!m.error.empty()) std::copy(errors + first, errors + rows, m.error.begin() + J * rows + first);
  add_column_errors(J, errors);
  if (symmetric_ && !m.error.empty()) m.error[J * rows + J] = 0.0;
}

// Column J's scratch of estimates, all zeros: the thread's own buffer when one shooter fills the
// column (kept zero between columns: add_column_errors clears what it reads; a 43 kB allocation
// and zero-fill a column before), else `own` (a row's shooters run as nested tasks, and a thread
// waiting for them may run another column meanwhile).
double* MatrixBuilder::column_errors(std::size_t J, std::vector<double>& own) {
  if (patches_of_row_[J].size() != 1) {
    own.assign(rows_, 0.0);
    return own.data();
  }
  auto& b = column_errors_.local();
  if (b.size() != rows_) b.assign(rows_, 0.0);
  return b.data();
}

// Reads column J's estimates into the rows' sums and maxima and clears them. Symmetric: each also
// stands for its mirror (J, I), whose row J is summed here and added once (integer sums: the
// same total in any order).
void MatrixBuilder::add_column_errors(std::size_t J, double* errors) {
  auto& re = row_errors_.local();
  if (re.sum.empty()) {
    re.sum.assign(rows_, 0);
    re.max.assign(rows_, 0.0);
  }
  detail::U128 sum_J = 0;
  double max_J = 0;
  const double inv_J = inv_area_of_row_[J];
  for (std::size_t I = symmetric_ ? J + 1 : 0; I < rows_; ++I) {
    const double e = errors[I];
    errors[I] = 0;
    add_row_error(re, I, e);
    if (symmetric_ && e > 0 && inv_J > 0) {
      const double f = e * inv_J * (1 + 2 * detail::kUnitRoundoff);  // add_row_error's term for row J
      max_J = std::max(max_J, f);
      sum_J += detail::fixed_point_up(f);
    }
  }
  re.max[J] = std::max(re.max[J], max_J);
  re.sum[J] += sum_J;
}

void MatrixBuilder::fill_sparse_column(std::size_t J, double* acc) {
  std::vector<double> own;
  double* errors = adaptive_ ? column_errors(J, own) : nullptr;
  fill_column_values(J, Column{acc, errors});
  if (adaptive_) add_column_errors(J, errors);
}

std::uint64_t MatrixBuilder::facing_receivers(std::size_t i) {
  auto& cls = scratch_.local().cls;
  cls.resize(N_);
  const detail::PatchPlanes planes{scene_.cx.data(), scene_.cy.data(), scene_.cz.data(), scene_.nx.data(),
                                   scene_.ny.data(), scene_.nz.data(), plane_d_.data(), radius_.data(), N_};
  detail::classify_patch_pairs(planes, i, eps_, cls.data());
  std::uint64_t n = 0;
  for (std::size_t j = 0; j < N_; ++j) n += cls[j] != detail::kPairZero && row_of_patch_[j] != kObstructionOnly;
  return n;
}

void MatrixBuilder::fill_column_values(std::size_t J, const Column& col) {
  const std::size_t rows = rows_;
  const auto& shooters = patches_of_row_[J];
  if (symmetric_) {
    // Column J's rows >= J only: entries (I, J) with I > J are integrated here (receiver I);
    // mirror_upper copies them to (J, I) once every column is done.
    if (!zeroed_) std::fill(col.acc + J, col.acc + rows, 0.0);
    shoot(shooters[0], col, static_cast<std::uint32_t>(J + 1));
    return;  // the entries above the diagonal: mirror_upper, after every column
  }
  if (!zeroed_) std::fill(col.acc, col.acc + rows, 0.0);
  if (shooters.size() == 1) {
    shoot(shooters[0], col);
    return;
  }
  for (std::size_t c0 = 0; c0 < shooters.size(); c0 += kShooterChunk) {
    const std::size_t c1 = std::min(shooters.size(), c0 + kShooterChunk), n = c1 - c0;
    std::vector<double> part(n * rows, 0.0), epart(col.eacc ? n * rows : 0, 0.0);
    std::vector<std::uint8_t> opart(col.ord ? n * rows : 0, 0), dpart(col.ord ? n * rows : 0, 0);
    std::vector<std::uint32_t> rpart(col.ord ? n * rows : 0, 0);
    tbb::parallel_for(std::size_t{0}, n, [&](std::size_t t) {
      shoot(shooters[c0 + t], Column{&part[t * rows], col.eacc ? &epart[t * rows] : nullptr,
                                     col.ord ? &opart[t * rows] : nullptr, col.ord ? &dpart[t * rows] : nullptr,
                                     col.ord ? &rpart[t * rows] : nullptr});
    });
    for (std::size_t t = 0; t < n; ++t) {
      for (std::size_t I = 0; I < rows; ++I) col.acc[I] += part[t * rows + I];
      if (col.eacc)
        for (std::size_t I = 0; I < rows; ++I) col.eacc[I] += epart[t * rows + I];
      if (col.ord)
        for (std::size_t I = 0; I < rows; ++I) {
          col.ord[I] = std::max(col.ord[I], opart[t * rows + I]);
          col.dep[I] = std::max(col.dep[I], dpart[t * rows + I]);
          col.ray[I] += rpart[t * rows + I];
        }
    }
  }
}

// symmetric_: entry (J, I) = (I, J) for I > J, in tiles (both reads and writes stay in cache),
// in parallel; every entry written once, so for any thread count the same.
void MatrixBuilder::mirror_upper(ViewFactorMatrix& m) const {
  if (!symmetric_) return;
  const std::size_t n = rows_, T = kMirrorTile, tiles = (n + T - 1) / T;
  tbb::parallel_for(std::size_t{0}, tiles, [&](std::size_t tc) {  // tile column: the written columns
    for (std::size_t tr = 0; tr <= tc; ++tr)
      for (std::size_t c = tc * T; c < std::min(n, (tc + 1) * T); ++c)
        for (std::size_t r = tr * T; r < std::min(c, (tr + 1) * T); ++r) {  // (r, c) above the diagonal
          m.exchange[c * n + r] = m.exchange[r * n + c];
          if (!m.error.empty()) m.error[c * n + r] = m.error[r * n + c];
          if (!m.order.empty()) {
            m.order[c * n + r] = m.order[r * n + c];
            m.depth[c * n + r] = m.depth[r * n + c];
            m.rays[c * n + r] = m.rays[r * n + c];
          }
        }
  });
}

void MatrixBuilder::collect_row_errors(ViewFactorMatrix& m) {
  if (!adaptive_) return;
  std::vector<detail::U128> sum(rows_, 0);
  m.row_error_max.assign(rows_, 0.0);
  row_errors_.combine_each([&](const RowErrors& r) {
    for (std::size_t I = 0; I < r.sum.size(); ++I) {
      sum[I] += r.sum[I];
      m.row_error_max[I] = std::max(m.row_error_max[I], r.max[I]);
    }
  });
  m.row_error_sum.resize(rows_);
  for (std::size_t I = 0; I < rows_; ++I) m.row_error_sum[I] = detail::from_fixed_point_up(sum[I]);
}

void MatrixBuilder::collect_stats(ViewFactorStats& S) {
  const auto n = static_cast<std::uint64_t>(
      std::count_if(row_of_patch_.begin(), row_of_patch_.end(), [](std::uint32_t r) { return r != kObstructionOnly; }));
  S.patch_pairs = n > 0 ? n * (n - 1) : 0;
  stats_.combine_each([&](const LocalStats& l) {
    S.facing_pairs += l.facing;
    S.clipped_pairs += l.clipped;
    S.shadowed_pairs += l.shadowed;
    S.rays += l.rays;
    S.evaluations += l.evals;
    S.not_converged_pairs += l.not_converged;
    S.max_depth = std::max(S.max_depth, l.max_depth);
    if (S.depth_histogram.size() < l.depth_hist.size()) S.depth_histogram.resize(l.depth_hist.size(), 0);
    for (std::size_t d = 0; d < l.depth_hist.size(); ++d) S.depth_histogram[d] += l.depth_hist[d];
  });
}

/// Asks for transparent huge pages over a large buffer not yet touched (Linux, THP in madvise
/// mode): a 222 MiB matrix then faults in 2 MiB pages, not 57 k pages of 4 KiB (the faults were
/// ~17 % of a 20 × 20 cube's run, perf); then prefaults it in one call (MADV_POPULATE_WRITE,
/// Linux 5.14) rather than a fault at a time as the columns first touch it. Measured on the
/// 30 × 30 cube (`--ff-abs-tol 3e-7`, one thread, alternating, load 4-7, noisy): sys 0.53 / 0.62 /
/// 0.58 / 0.53 s without, 0.36 / 0.56 / 0.50 / 0.33 s with; the kernel still zeroes every page.
/// Advice only: nothing changes if either is refused (the pages read as zeros either way).
void advise_huge_pages([[maybe_unused]] void* data, [[maybe_unused]] std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr std::uintptr_t kHuge = std::uintptr_t{1} << 21;
  const auto begin = (reinterpret_cast<std::uintptr_t>(data) + kHuge - 1) & ~(kHuge - 1);
  const auto end = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(kHuge - 1);
  if (end > begin) (void)madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#if defined(MADV_POPULATE_WRITE)  // Linux >= 5.14 headers; compiled out (pages fault lazily) without
  if (end > begin) (void)madvise(reinterpret_cast<void*>(begin), end - begin, MADV_POPULATE_WRITE);
#endif
#endif
}

/// The per-row areas of a matrix over `rows` rows.
std::vector<double> row_areas(const partition::FrozenScene& scene, std::span<const std::uint32_t> row_of_patch,
                              std::size_t rows) {
  std::vector<double> area(rows, 0.0);
  for (std::size_t p = 0; p < scene.size(); ++p)
    if (row_of_patch[p] != kObstructionOnly) area[row_of_patch[p]] += scene.area[p];
  return area;
}

/// The sparse build's columns of scratch per block: about kSparseBlockBytes of them, at least
/// kSparseBlockMin (parallelism within the block), at most kSparseBlockMax. Performance settings;
/// the entries do not depend on them (each column is one task, as in the dense build).
constexpr double kSparseBlockBytes = 64.0 * (1 << 20);
constexpr std::size_t kSparseBlockMin = 8, kSparseBlockMax = 256;
std::size_t sparse_block_columns(std::size_t rows) {
  const double fit = kSparseBlockBytes / (8.0 * static_cast<double>(std::max<std::size_t>(rows, 1)));
  return std::min(std::max(rows, std::size_t{1}),
                  std::clamp(static_cast<std::size_t>(fit), kSparseBlockMin, kSparseBlockMax));
}
/// Shooters the estimate classifies (spread evenly over the patches). A cost/accuracy setting:
/// each costs one pass over the patches.
constexpr std::size_t kSparseEstimateShooters = 256;

/// ViewFactorOptions::on_progress, called from the worker that finished a column, one at a time,
/// at most every progress_every_s.
class ColumnProgress {
 public:
  ColumnProgress(const ViewFactorOptions& o, std::size_t total, std::chrono::steady_clock::time_point t0)
      : o_(o), total_(total), t0_(t0), next_s_(o.progress_every_s) {}
  void column_done() {
    const std::size_t d = done_.fetch_add(1, std::memory_order_relaxed) + 1;
    if (!o_.on_progress || !mutex_.try_lock()) return;  // a column costs far more than this
    const std::lock_guard<std::mutex> held(mutex_, std::adopt_lock);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    if (s >= next_s_) {
      next_s_ = s + o_.progress_every_s;
      o_.on_progress(d, total_, s);
    }
  }

 private:
  const ViewFactorOptions& o_;
  std::size_t total_;
  std::chrono::steady_clock::time_point t0_;
  double next_s_;
  std::atomic<std::size_t> done_{0};
  std::mutex mutex_;
};

/// One block of columns, compressed: column J0 + t's entries are [start[t], start[t + 1]).
struct SparseColumns {
  std::vector<std::uint64_t> start;
  std::vector<std::uint32_t, UninitializedAllocator<std::uint32_t>> row;  // calloc'd: no zero-fill pass
  MatrixBuffer value;
};

/// The matrix's buffers sized for `rows` (a reused matrix's taken over); the exchange and error
/// buffers not initialised here: a fresh exchange buffer reads as zeros (calloc, `zeroed`; on
/// Linux advise_huge_pages prefaults it in one call, on the calling thread, before the columns'
/// tasks: one node's memory on a NUMA machine, measured on one socket only), a reused one is
/// zeroed by each column's task.
ViewFactorMatrix allocate(const partition::FrozenScene& scene, std::span<const std::uint32_t> row_of_patch,
                          std::size_t rows, bool adaptive, bool pair_methods, ViewFactorMatrix* reuse,
                          bool& zeroed) {
  ViewFactorMatrix m;
  if (reuse) {  // keep the big buffers (and their faulted-in pages)
    m.exchange = std::move(reuse->exchange);
    m.error = std::move(reuse->error);
  }
  zeroed = m.exchange.capacity() == 0;  // the resize below allocates fresh storage
  m.rows = rows;
  m.area = row_areas(scene, row_of_patch, rows);
  m.exchange.resize(rows * rows);
  advise_huge_pages(m.exchange.data(), m.exchange.size() * sizeof(double));
  if (adaptive && pair_methods) {  // every entry's estimate, for the pair report
    m.error.resize(rows * rows);
    advise_huge_pages(m.error.data(), m.error.size() * sizeof(double));
  } else {
    m.error.clear();
  }
  if (pair_methods) {
    m.order.assign(rows * rows, 0);
    m.depth.assign(rows * rows, 0);
    m.rays.assign(rows * rows, 0);
  } else {
    m.order.clear();
    m.depth.clear();
    m.rays.clear();
  }
  return m;
}

}  // namespace

Expected<ViewFactorMatrix> view_factor_matrix(const partition::FrozenScene& scene,
                                              std::span<const std::uint32_t> row_of_patch, std::size_t rows,
                                              const ViewFactorOptions& options, ViewFactorMatrix* reuse) {
  const auto t0 = std::chrono::steady_clock::now();
  FormFactorOptions o = options.pair;
  if (auto st = check_inputs(scene, row_of_patch, rows, o); !st) return st.error();
  if (!(o.length_scale_m > 0)) o.length_scale_m = scene.diagonal;
  bool zeroed = false;
  ViewFactorMatrix m = allocate(scene, row_of_patch, rows, o.tolerance > 0, options.pair_methods, reuse, zeroed);
  MatrixBuilder builder(scene, row_of_patch, rows, o);
  builder.set_zeroed(zeroed);
  if (auto st = builder.prepare(m.stats); !st) return st.error();
  ColumnProgress progress(options, rows, t0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows, 1), [&](const auto& range) {
    for (std::size_t J = range.begin(); J != range.end(); ++J) {
      builder.fill_column(J, m, options.pair_methods);
      progress.column_done();
    }
  });
  builder.mirror_upper(m);
  builder.collect_stats(m.stats);
  builder.collect_row_errors(m);
  m.symmetric = builder.symmetric();
  m.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

Expected<SparseEstimate> estimate_sparse_view_factors(const partition::FrozenScene& scene,
                                                      std::span<const std::uint32_t> row_of_patch, std::size_t rows,
                                                      const ViewFactorOptions& options) {
  FormFactorOptions o = options.pair;
  if (auto st = check_inputs(scene, row_of_patch, rows, o); !st) return st.error();
  if (!(o.length_scale_m > 0)) o.length_scale_m = scene.diagonal;
  MatrixBuilder builder(scene, row_of_patch, rows, o);
  builder.bounds_only();
  std::vector<std::uint32_t> shooters;
  for (std::size_t p = 0; p < scene.size(); ++p)
    if (row_of_patch[p] != kObstructionOnly) shooters.push_back(static_cast<std::uint32_t>(p));
  SparseEstimate e;
  const std::size_t n = std::min(shooters.size(), kSparseEstimateShooters);
  std::vector<std::uint64_t> facing(n, 0);
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t k) {
    facing[k] = builder.facing_receivers(shooters[k * shooters.size() / n]);
  });
  double sum = 0;
  for (auto f : facing) sum += static_cast<double>(f);
  e.sampled = n;
  const double r = static_cast<double>(rows);
  e.entries = n > 0 ? std::min(r * r, sum / static_cast<double>(n) * static_cast<double>(shooters.size())) : 0.0;
  // Symmetric (adaptive, one patch a row): the rows (12 bytes an entry) and the lower half (6);
  // otherwise the columns and their transpose (12 + 12).
  e.bytes_per_entry = builder.symmetric() ? 18.0 : 24.0;
  e.bytes = e.entries * e.bytes_per_entry + 8.0 * r * static_cast<double>(sparse_block_columns(rows)) + 40.0 * r;
  return e;
}

// Blocks of columns in parallel (each column one task, as in the dense build: the same entries
// bit for bit, for any thread count), each block compressed to its non-zero entries; then the rows
// assembled from the columns. Symmetric: column J holds rows I > J only (L, below the diagonal),
// and row I is L's row I (columns J < I, from the columns before it) then L's column I (columns
// J > I), the entries the dense build mirrors.
Expected<SparseViewFactorMatrix> sparse_view_factor_matrix(const partition::FrozenScene& scene,
                                                           std::span<const std::uint32_t> row_of_patch,
                                                           std::size_t rows, const ViewFactorOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  if (options.pair_methods)
    return Error{ErrorKind::SolverFailure, "the sparse matrix keeps no per-pair methods (pair report)", "", 0};
  FormFactorOptions o = options.pair;
  if (auto st = check_inputs(scene, row_of_patch, rows, o); !st) return st.error();
  if (!(o.length_scale_m > 0)) o.length_scale_m = scene.diagonal;
  SparseViewFactorMatrix m;
  m.rows = rows;
  m.area = row_areas(scene, row_of_patch, rows);
  MatrixBuilder builder(scene, row_of_patch, rows, o);
  if (auto st = builder.prepare(m.stats); !st) return st.error();
  const bool sym = builder.symmetric();
  const std::size_t B = sparse_block_columns(rows);
  std::vector<double> block(B * rows);
  std::vector<SparseColumns> blocks;
  ColumnProgress progress(options, rows, t0);
  for (std::size_t J0 = 0; J0 < rows; J0 += B) {
    const std::size_t n = std::min(B, rows - J0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1), [&](const auto& range) {
      for (std::size_t t = range.begin(); t != range.end(); ++t) {
        builder.fill_sparse_column(J0 + t, &block[t * rows]);
        progress.column_done();
      }
    });
    SparseColumns c;
    c.start.assign(n + 1, 0);
    for (std::size_t t = 0; t < n; ++t) {
      const double* col = &block[t * rows];
      std::uint64_t k = 0;
      for (std::size_t I = sym ? J0 + t + 1 : 0; I < rows; ++I) k += col[I] != 0;
      c.start[t + 1] = c.start[t] + k;
    }
    c.row.resize(c.start[n]);
    c.value.resize(c.start[n]);
    tbb::parallel_for(std::size_t{0}, n, [&](std::size_t t) {
      const double* col = &block[t * rows];
      std::uint64_t k = c.start[t];
      for (std::size_t I = sym ? J0 + t + 1 : 0; I < rows; ++I)
        if (col[I] != 0) {
          c.row[k] = static_cast<std::uint32_t>(I);
          c.value[k++] = col[I];
        }
    });
    blocks.push_back(std::move(c));
  }
  std::vector<double>().swap(block);
  // Entries per row: from every column's rows; symmetric, also row I's own column (its mirror).
  std::vector<std::uint64_t> count(rows + 1, 0);
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const auto& c = blocks[b];
    for (const auto I : c.row) ++count[I];
    if (sym)
      for (std::size_t t = 0; t + 1 < c.start.size(); ++t) count[b * B + t] += c.start[t + 1] - c.start[t];
  }
  m.row_start.assign(rows + 1, 0);
  for (std::size_t I = 0; I < rows; ++I) m.row_start[I + 1] = m.row_start[I] + count[I];
  m.column.resize(m.row_start[rows]);
  m.exchange.resize(m.row_start[rows]);
  std::vector<std::uint64_t> cursor(m.row_start.begin(), m.row_start.end() - 1);
  for (std::size_t b = 0; b < blocks.size(); ++b) {  // columns in order: each row's columns ascend
    const auto& c = blocks[b];
    for (std::size_t t = 0; t + 1 < c.start.size(); ++t)
      for (std::uint64_t k = c.start[t]; k < c.start[t + 1]; ++k) {
        const std::uint64_t at = cursor[c.row[k]]++;
        m.column[at] = static_cast<std::uint32_t>(b * B + t);
        m.exchange[at] = c.value[k];
      }
  }
  if (sym)  // row I after its columns J < I: its own column's entries (J > I), ascending
    tbb::parallel_for(std::size_t{0}, blocks.size(), [&](std::size_t b) {
      const auto& c = blocks[b];
      for (std::size_t t = 0; t + 1 < c.start.size(); ++t) {
        std::uint64_t at = cursor[b * B + t];
        for (std::uint64_t k = c.start[t]; k < c.start[t + 1]; ++k, ++at) {
          m.column[at] = c.row[k];
          m.exchange[at] = c.value[k];
        }
      }
    });
  blocks.clear();
  builder.collect_stats(m.stats);
  ViewFactorMatrix errors;  // collect_row_errors' target: only its per-row vectors
  builder.collect_row_errors(errors);
  m.row_error_sum = std::move(errors.row_error_sum);
  m.row_error_max = std::move(errors.row_error_max);
  m.symmetric = sym;
  m.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

}  // namespace cellrad::solver
