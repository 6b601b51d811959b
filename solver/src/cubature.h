#pragma once
// Internal: the pieces of the area-to-area form factor (pair_form_factor.h) shared by the pair
// cubature (pair_form_factor.cpp), the view-factor matrix (view_factor_matrix.cpp) and closure
// (closure.cpp): receiver cells and their rules (cubature_rules.cpp), the batched point kernel,
// deterministic jitter, and one pair's adaptive integration.

#include <cellrad/core/hash.h>
#include <cellrad/solver/occluded_form_factor.h>
#include <cellrad/solver/pair_form_factor.h>
#include <cellrad/solver/shaft.h>
#include <cellrad/solver/tolerances.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <vector>

namespace cellrad::solver::detail {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kUnitRoundoff = std::numeric_limits<double>::epsilon() / 2;

/// pbrt's γ(n) = nu/(1 − nu): the relative error bound of n rounded operations.
constexpr double gamma_n(double n) { return n * kUnitRoundoff / (1 - n * kUnitRoundoff); }

/// Sums of error estimates in fixed point, units of 2^-kFixedPointBits (integer addition is
/// associative: the same total in any order). Each term is rounded up, so the total stays a bound.
__extension__ typedef unsigned __int128 U128;
inline constexpr int kFixedPointBits = 50;  // fixed_point_up's 0x1p50
/// The largest term held exactly: 2^13 · 2^50 = 2^63 still converts to uint64 (a form factor's
/// estimate is at most ~1; larger ones come only from pairs whose bound failed).
inline constexpr double kFixedPointMax = 8192.0;
/// What a term above kFixedPointMax (or NaN) adds: 2^100, so that the total reads as +inf, and
/// up to 2^27 such terms still fit in 128 bits.
inline constexpr U128 kFixedPointUnbounded = static_cast<U128>(1) << 100;
/// e in units of 2^-50, rounded up: 0 for e <= 0, kFixedPointUnbounded above kFixedPointMax
/// or NaN (an estimate is never clamped down: the total stays a bound).
inline U128 fixed_point_up(double e) {
  if (!(e > 0)) return e == e ? 0 : kFixedPointUnbounded;
  if (!(e <= kFixedPointMax)) return kFixedPointUnbounded;
  const double x = std::ceil(e * 0x1p50);  // exact scaling by 2^50
  return static_cast<U128>(static_cast<std::uint64_t>(x));
}
/// The total back as a double, rounded up (+inf once an unbounded term is in it).
inline double from_fixed_point_up(U128 v) {
  if (v >= kFixedPointUnbounded) return std::numeric_limits<double>::infinity();
  return std::ldexp(static_cast<double>(v), -kFixedPointBits) * (1 + 2 * kUnitRoundoff);
}

// ---------------------------------------------------------------------------------------------
// The batched point kernel (kernel/point_kernel.h through the CPU-path table).

/// Corners of a shooter polygon, absolute (recentred) coordinates, as the kernel reads them.
struct ShooterGeom {
  std::vector<double> vx, vy, vz;
  std::size_t m = 0;
  void set(const Vec3* P, std::size_t n) {
    m = n;
    vx.resize(n); vy.resize(n); vz.resize(n);
    for (std::size_t k = 0; k < n; ++k) { vx[k] = P[k].x; vy[k] = P[k].y; vz[k] = P[k].z; }
  }
  [[nodiscard]] PolygonView view() const { return {vx.data(), vy.data(), vz.data(), m}; }
};

/// Receiver points with their normals, structure of arrays.
struct PointBatch {
  std::vector<double> x, y, z, nx, ny, nz;
  void clear() { x.clear(); y.clear(); z.clear(); nx.clear(); ny.clear(); nz.clear(); }
  void push(const Vec3& p, const Vec3& n) {
    x.push_back(p.x); y.push_back(p.y); z.push_back(p.z);
    nx.push_back(n.x); ny.push_back(n.y); nz.push_back(n.z);
  }
  [[nodiscard]] std::size_t size() const { return x.size(); }
  [[nodiscard]] PointsView view(std::size_t first = 0, std::size_t count = ~std::size_t{0}) const {
    count = std::min(count, size() - first);
    return {x.data() + first, y.data() + first, z.data() + first, nx.data() + first, ny.data() + first,
            nz.data() + first, count};
  }
};

/// K and Σ|terms|/(2π) of the point kernel at every point of the batch.
void eval_kernel(const ShooterGeom& s, const PointBatch& b, double* K, double* Kabs);

/// Rounding bound of one kernel value from Σ|terms|/(2π): each term is ~12 rounded operations
/// deep (atan polynomial included), the sum m more.
inline double kernel_rounding(double kabs, std::size_t m) {
  return gamma_n(16.0 + 2.0 * static_cast<double>(m)) * kabs;
}

// ---------------------------------------------------------------------------------------------
// Receiver cells and rules.

struct Cell {
  Vec3 c[4];
  bool quad = false;
  int depth = 0;
};

double tri_area(const Vec3& a, const Vec3& b, const Vec3& c);
double cell_area(const Cell& c);
double polygon_area(const std::vector<Vec3>& P);
/// The q-point Gauss–Legendre rule on [0, 1] (nodes ascending, weights summing to 1).
void gauss01(int q, const double*& nodes, const double*& weights);
/// Order Q on a cell: Q = 1 its area centroid; Q >= 2 Gauss on a quad, on the 3 kites of a triangle.
void cell_rule(const Cell& cell, int Q, std::vector<Vec3>& pts, std::vector<double>& w);
inline std::size_t rule_size(const Cell& cell, int Q) { return Q == 1 ? 1 : (cell.quad ? 1 : 3) * Q * Q; }
/// The four children: a quad by its bilinear map's midlines, a triangle by its edge midpoints.
std::array<Cell, 4> children(const Cell& p);
/// The polygon as root cells: itself if a triangle or quad, else a fan of triangles.
void root_cells(const std::vector<Vec3>& P, std::vector<Cell>& out);
/// The fixed-order rule on a whole polygon (Q = 1: its area centroid, one point).
void polygon_rule(const std::vector<Vec3>& P, int Q, std::vector<Cell>& cells, std::vector<Vec3>& pts,
                  std::vector<double>& w);

// ---------------------------------------------------------------------------------------------
// Deterministic jitter: splitmix64 of the two patch ids, the receiver point and the sample.

using cellrad::mix64;
inline double unit(std::uint64_t& state) { return unit_interval(state); }

/// Area-uniform points on a convex polygon (fan triangles chosen by the first coordinate).
struct PolygonSampler {
  std::vector<Vec3> P;
  std::vector<double> cum;  // cumulative fan-triangle areas
  void set(const std::vector<Vec3>& poly);
  [[nodiscard]] Vec3 at(double u, double v) const;
};

/// S stratified points of [0,1)²: a jittered k×k grid when S = k², else a jittered Latin
/// hypercube (stratified in each coordinate).
void stratified(int S, std::uint64_t seed, std::vector<std::array<double, 2>>& out, std::vector<int>& perm);

// ---------------------------------------------------------------------------------------------
// One pair (pair_form_factor.cpp).

/// Per-thread working memory of integrate_pair.
struct Scratch {
  std::vector<Vec3> R, S, tmp, tmpS;
  std::vector<double> sd;
  ShooterGeom shooter;
  PointBatch batch;
  std::vector<double> K, Kabs, w, V;
  std::vector<Vec3> pts;
  std::vector<Cell> cells, roots;
  std::vector<std::size_t> owner;
  struct Leaf {
    Cell cell;
    double coarse = 0, fine = 0, err = 0, round = 0;
    double child[4] = {0, 0, 0, 0};
  };
  std::vector<Leaf> heap, done;
  std::vector<std::array<Vec3, 2>> near_edges;  // shooter edges off the receiver's plane
  PolygonSampler sampler;
  std::vector<std::array<double, 2>> strata;
  std::vector<int> perm;
  // Exact shadows: the pair's candidate occluders (one polygon-shaft query per pair, shared by
  // every receiver point) and the clipping scratch.
  std::vector<std::uint32_t> occluder_ids;
  std::vector<PolygonView> occluders;
  std::vector<HideTest> hiders;  // per occluder: its umbra test against the pair's shooter
  std::vector<SidePlane> pen_planes;     // per occluder: its penumbra planes for the shooter,
  std::vector<std::uint32_t> pen_offs;   // occluder k's in [pen_offs[k], pen_offs[k + 1])
  std::vector<PolygonView> point_occluders;  // one point's occluders in reach (in its penumbra)
  ShadowScratch shadow;
};

/// A leaf's error bound: its level disagreement where that is trustworthy, else also its area
/// (the kernel lies in [0, 1], so neither rule nor truth can be further apart than that).
double leaf_error(const Scratch::Leaf& L, const std::vector<std::array<Vec3, 2>>& edges);

/// The absolute part of the adaptive stopping rule, a form factor: E <= max(EPS·|F|, this).
inline double absolute_floor(const FormFactorOptions& o) {
  return std::max(tol::kAreaFFAbsFloor, o.absolute_tolerance);
}

/// The ladder: the first receiver order q in [1, o.order] a far pair tries (the rule of order q on
/// the whole receiver against order q + 1), the lowest whose predicted error (r/d)^(2q) is within
/// tol::kAreaFFLadderMargin × max(EPS, A_abs / F_max) (r: the receiver's radius about its corner
/// mean, d: the corner means' distance minus both radii, F_max = A_S/(π d²)); 0: none (fixed
/// order, d <= 0, or no order predicted enough). Geometry only: the same on the pair path and
/// the matrix's batched path (which keeps each patch's corner ball).
struct CornerBall {
  Vec3 c;        // the corner mean
  double r = 0;  // the largest corner distance from it, rounded up (a bound)
};
CornerBall corner_ball(const PolygonView& P);
int ladder_order(const CornerBall& R, const CornerBall& S, double area_S, const FormFactorOptions& o);

/// The ladder's rung q on a root cell: the leaf of the rule of order q (coarse) against q + 1
/// (fine, with its rounding bound), whether it meets the tolerance, and the pair's result.
Scratch::Leaf rung_leaf(const Cell& root, double coarse, double fine, double fine_round,
                        const std::vector<std::array<Vec3, 2>>& edges);
bool rung_accepts(const Scratch::Leaf& L, const FormFactorOptions& o, double area);
PairFormFactor rung_result(const Scratch::Leaf& L, int q, double area);

/// F_{R→S} with the plane-side tolerance eps (m) and the pair's visibility; o.order in range.
PairFormFactor integrate_pair(const PatchRef& R, const PatchRef& S, const FormFactorOptions& o, double eps,
                              const solver::PairVisibility& vis, Scratch& s);

}  // namespace cellrad::solver::detail
