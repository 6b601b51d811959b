#pragma once
// View-factor matrices between groups of patches (input faces, OBJ groups), built from the pair
// form factors of pair_form_factor.h, and closure in enclosures (is_enclosure, enforce_closure).
#include <cellrad/core/expected.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/pair_form_factor.h>

#include <cstdint>
#include <cstdlib>
#include <functional>
#include <new>
#include <limits>
#include <memory>
#include <span>
#include <utility>
#include <vector>

namespace cellrad::solver {

/// row_of_patch value of an obstruction-only patch: it blocks (an occluder for sampled and exact
/// shadows) but is no row: neither shooter nor receiver, its area in no row's.
inline constexpr std::uint32_t kObstructionOnly = 0xffffffffu;

struct ViewFactorOptions {
  FormFactorOptions pair;
  /// Keep order, depth and rays per row pair (3 bytes + 4 per entry) and, adaptive, every entry's
  /// error estimate (8 bytes: ViewFactorMatrix::error); without it only the per-row sums and
  /// maxima of the estimates are kept (no N² scratch beyond the exchange matrix).
  bool pair_methods = false;
  /// Progress for a caller's line (the solver prints nothing): called with the columns finished
  /// so far and their total, from whichever worker finished one, one call at a time, at most
  /// every `progress_every_s` seconds. Empty: never. The matrix does not depend on it.
  std::function<void(std::size_t done, std::size_t total, double seconds)> on_progress;
  double progress_every_s = 5;
};

struct ViewFactorStats {
  std::uint64_t patch_pairs = 0;          // ordered patch pairs considered (N·(N−1), N: patches in rows)
  std::uint64_t facing_pairs = 0;         // pairs that face each other (the rest have F = 0)
  std::uint64_t clipped_pairs = 0;
  std::uint64_t shadowed_pairs = 0;       // pairs with a possible occluder (rays cast when S > 0; exact
                                          // shadows: those in some occluder's penumbra, covered ones included)
  std::uint64_t rays = 0;
  std::uint64_t evaluations = 0;
  std::uint64_t not_converged_pairs = 0;
  std::uint64_t possible_occluders = 0;   // patches with some scene point strictly behind them
  bool occluders_culled_per_pair = true;  // false: too many possible occluders, every facing pair sampled
  int max_depth = 0;
  std::vector<std::uint64_t> depth_histogram;  // patch pairs per depth reached
  double seconds = 0;
};

/// An allocator whose value-initialisation does nothing and whose storage comes from calloc: a
/// fresh buffer reads as zeros without a zero-fill (a large one is fresh pages, zeroed by the OS
/// when first touched), so a large matrix's pages are first touched (faulted in) by the threads
/// that fill its columns, in parallel, and written once.
template <class T>
struct UninitializedAllocator {
  using value_type = T;
  UninitializedAllocator() noexcept = default;
  template <class U>
  UninitializedAllocator(const UninitializedAllocator<U>&) noexcept {}  // NOLINT: converting, as std::allocator's
  T* allocate(std::size_t n) {
    if (n == 0) n = 1;
    void* p = std::calloc(n, sizeof(T));
    if (!p) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t) noexcept { std::free(p); }
  template <class U>
  bool operator==(const UninitializedAllocator<U>&) const noexcept { return true; }
  template <class U>
  struct rebind {
    using other = UninitializedAllocator<U>;
  };
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... A>
  void construct(U* p, A&&... a) {
    ::new (static_cast<void*>(p)) U(std::forward<A>(a)...);
  }
};
using MatrixBuffer = std::vector<double, UninitializedAllocator<double>>;

/// Matrices over `rows` rows (row I = the patches p with row_of_patch[p] == I; patches with
/// kObstructionOnly only block).
struct ViewFactorMatrix {
  std::size_t rows = 0;
  std::vector<double> area;      // per row, m²
  /// Column-major exchange areas: exchange[J·rows + I] = A_I·F_IJ (m²). Reciprocity makes it
  /// symmetric; adaptive with every row one patch, it is so exactly: each pair is integrated once (the
  /// higher row's patch the receiver) and written to both entries, as is its estimate. The
  /// column layout is what the computation writes contiguously.
  MatrixBuffer exchange;
  /// Same layout: estimate of |error of A_I·F_IJ| (m²); only with ViewFactorOptions::pair_methods
  /// (adaptive), else empty.
  MatrixBuffer error;
  /// Adaptive: per row I, Σ_J and max_J of the estimates of |error of F_IJ| (the sums accumulated
  /// in fixed point and rounded up: the same bits for any thread count); empty at a fixed order.
  std::vector<double> row_error_sum, row_error_max;
  /// Every pair integrated once and mirrored (adaptive, one patch a row): exchange is exactly
  /// symmetric, so reciprocity holds by construction (row_stats skips its pass).
  bool symmetric = false;
  std::vector<std::uint8_t> order, depth;  // same layout, when pair_methods: max over patch pairs
  std::vector<std::uint32_t> rays;         // same layout, when pair_methods: sum over patch pairs
  ViewFactorStats stats;

  [[nodiscard]] double F(std::size_t I, std::size_t J) const {
    return area[I] > 0 ? exchange[J * rows + I] / area[I] : 0.0;
  }
  /// Whether the matrix carries error estimates (adaptive): per row always, per entry with
  /// pair_methods.
  [[nodiscard]] bool estimated() const { return !error.empty() || !row_error_sum.empty(); }
  /// The entry's estimate; NaN when not kept (fixed order, or adaptive without pair_methods).
  [[nodiscard]] double F_error(std::size_t I, std::size_t J) const {
    return error.empty() ? std::numeric_limits<double>::quiet_NaN()
                         : (area[I] > 0 ? error[J * rows + I] / area[I] : 0.0);
  }
};

/// All F_IJ between the rows, in parallel over TBB (results identical for any thread count);
/// adaptive with rows of one patch each: every pair once, mirrored (ViewFactorMatrix::exchange).
/// Rays are cast only for pairs that some patch could occlude (a patch with scene points behind
/// its plane, in front of both, overlapping the pair's bounding box). Obstruction-only patches
/// (row_of_patch[p] == kObstructionOnly) are occluders and nothing else. `reuse`: a previous matrix
/// whose buffers are taken over (no new allocation when the size matches).
[[nodiscard]] Expected<ViewFactorMatrix> view_factor_matrix(const partition::FrozenScene& scene,
                                                            std::span<const std::uint32_t> row_of_patch,
                                                            std::size_t rows, const ViewFactorOptions& options,
                                                            ViewFactorMatrix* reuse = nullptr);

/// The same matrix without an N² buffer: the non-zero exchange areas A_I·F_IJ in compressed rows
/// (CSR, columns ascending), each bit for bit the dense matrix's exchange[J·rows + I]. Computed
/// in blocks of columns (kSparseBlockColumns columns of scratch, each column one task as in the
/// dense build); a symmetric matrix keeps only the entries below the diagonal (the ones it
/// integrates) until the rows are assembled, so the peak is about 18 bytes a stored entry (12 of
/// the rows, 6 of the lower half), 24 when not symmetric (the columns, then their transpose).
struct SparseViewFactorMatrix {
  std::size_t rows = 0;
  std::vector<double> area;               // per row, m²
  std::vector<std::uint64_t> row_start;   // rows + 1: row I's entries are [row_start[I], row_start[I + 1])
  // calloc'd (UninitializedAllocator): sized without a zero-fill pass, each entry written once.
  std::vector<std::uint32_t, UninitializedAllocator<std::uint32_t>> column;  // J of each entry, ascending within a row
  MatrixBuffer exchange;                  // A_I·F_IJ of each entry (m²), never 0
  std::vector<double> row_error_sum, row_error_max;  // as ViewFactorMatrix's (adaptive), else empty
  bool symmetric = false;
  ViewFactorStats stats;

  [[nodiscard]] std::size_t entries() const { return column.size(); }
  /// F_IJ of entry k of row I, as ViewFactorMatrix::F computes it.
  [[nodiscard]] double F(std::size_t I, std::size_t k) const { return area[I] > 0 ? exchange[k] / area[I] : 0.0; }
  [[nodiscard]] bool estimated() const { return !row_error_sum.empty(); }
};

/// The sparse build's memory before it runs: the facing patch pairs (an upper bound of the
/// entries: a pair that does not face has F = 0) counted for up to `sampled` shooters spread over
/// the patches, scaled to all of them, and the bytes that many entries take (18 or 24 an entry,
/// SparseViewFactorMatrix) plus the block scratch.
struct SparseEstimate {
  double entries = 0;
  double bytes = 0;
  std::size_t sampled = 0;  // shooters classified
  double bytes_per_entry = 0;
};
[[nodiscard]] Expected<SparseEstimate> estimate_sparse_view_factors(const partition::FrozenScene& scene,
                                                                     std::span<const std::uint32_t> row_of_patch,
                                                                     std::size_t rows, const ViewFactorOptions& options);

/// view_factor_matrix's entries, sparse (SparseViewFactorMatrix); options.pair_methods is refused
/// (the pair report needs the dense matrix's per-entry arrays).
[[nodiscard]] Expected<SparseViewFactorMatrix> sparse_view_factor_matrix(const partition::FrozenScene& scene,
                                                                         std::span<const std::uint32_t> row_of_patch,
                                                                         std::size_t rows,
                                                                         const ViewFactorOptions& options);

/// True when the patches form closed surfaces facing inwards: every edge (split at T-junctions)
/// is matched by the reverse edge of another patch, and the signed volume is negative. Then the
/// view factors of every row sum to 1.
[[nodiscard]] bool is_enclosure(const partition::FrozenScene& scene);

struct ClosureAdjustment {
  int iterations = 0;
  double max_abs_change = 0;     // largest |F'_IJ − F_IJ|
  double row_sum_error_before = 0, row_sum_error_after = 0;  // max |Σ_J F_IJ − 1|
  bool converged = false;
};

/// --enforce-closure: symmetrise the exchange matrix (A_I F_IJ + A_J F_JI)/2, then scale it
/// symmetrically, D·G·D (Sinkhorn), until every row sums to its area. Keeps reciprocity exact and
/// F >= 0; reports the largest change it made. Rows of zero area are left alone.
[[nodiscard]] ClosureAdjustment enforce_closure(ViewFactorMatrix& m);

}  // namespace cellrad::solver
