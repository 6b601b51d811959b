// The pair form factor F_{receiver→shooter} (pair_form_factor.h): clipping to each other's front,
// the receiver cubature at fixed order or adaptively refined, and the shadow sampling of pairs
// that something may occlude.
#include <cellrad/solver/tolerances.h>
#include <cellrad/solver/pair_form_factor.h>
#include <cellrad/solver/occluded_form_factor.h>
#include <cellrad/solver/shaft.h>
#include <cellrad/solver/visibility.h>

#include "clip.h"
#include "coupling.h"
#include "cubature.h"
#include "cubature_bound.h"
#include "shadow/shadow_tolerances.h"

#include <algorithm>
#include <cmath>

namespace cellrad::solver {
namespace detail {

namespace {

struct PairContext;
/// Exact shadows: the occluded point factor at the rule point q of s.batch (kernel value s.K[q]).
double exact_point(PairContext& c, std::size_t q);

/// Σ_q w_q K(x_q) over each cell's rule: values[c] and rounding bounds round[c]. With `shadowed`
/// (exact shadows), the occluded point factor exact_point instead of K (the rounding bound stays
/// the kernel's).
void eval_cells(Scratch& s, const std::vector<Cell>& cells, int Q, const Vec3& n, std::vector<double>& values,
                std::vector<double>& round, std::uint64_t& evals, PairContext* shadowed = nullptr) {
  s.batch.clear();
  s.w.clear();
  s.pts.clear();
  s.owner.clear();
  for (std::size_t c = 0; c < cells.size(); ++c) {
    const std::size_t before = s.pts.size();
    cell_rule(cells[c], Q, s.pts, s.w);
    for (std::size_t q = before; q < s.pts.size(); ++q) s.owner.push_back(c);
  }
  for (const auto& p : s.pts) s.batch.push(p, n);
  const std::size_t M = s.batch.size();
  s.K.resize(M);
  s.Kabs.resize(M);
  eval_kernel(s.shooter, s.batch, s.K.data(), s.Kabs.data());
  evals += M;
  values.assign(cells.size(), 0.0);
  round.assign(cells.size(), 0.0);
  for (std::size_t q = 0; q < M; ++q) {
    values[s.owner[q]] += s.w[q] * (shadowed ? exact_point(*shadowed, q) : s.K[q]);
    round[s.owner[q]] += s.w[q] * kernel_rounding(s.Kabs[q], s.shooter.m);
  }
}

/// The unoccluded fraction V of the point kernel K at receiver point x: S rays to stratified,
/// area-uniform points z_s of the (clipped) shooter estimate the blocked part
///   B(x) = (1/π) ∫_S cos θ_x cos θ_z / r² (1 − vis) dA ≈ (A_S / (π S)) Σ_s k_s (1 − vis_s),
/// an unbiased estimate that is exactly 0 when every ray is open, and V = 1 − B/K. Sets `var` to
/// the variance of that estimate of B (sample variance; the whole B² for S = 1).
double unoccluded_fraction(Scratch& s, const Vec3& x, const Vec3& nr, const Vec3& ns, double K, int S,
                           std::uint64_t seed, const solver::PairVisibility& vis, std::uint64_t& rays, double& var) {
  stratified(S, seed, s.strata, s.perm);
  const double scale = s.sampler.cum.back() / kPi;
  double sum = 0, sum2 = 0;
  const Vec3 from = x + nr * vis.ray_offset_m;
  for (int k = 0; k < S; ++k) {
    const Vec3 z = s.sampler.at(s.strata[k][0], s.strata[k][1]);
    const bool open = vis.rays->unoccluded(from, z + ns * vis.ray_offset_m);
    ++rays;
    if (open) continue;
    const Vec3 d = z - x;
    const double r2 = dot(d, d);
    const double g = r2 > 0 ? scale * std::max(0.0, dot(nr, d)) * std::max(0.0, -dot(ns, d)) / (r2 * r2) : 0.0;
    sum += g;
    sum2 += g * g;
  }
  const double B = sum / S;
  var = S > 1 ? std::max(0.0, sum2 / S - B * B) / (S - 1) : B * B;
  return K > 0 ? std::clamp(1 - B / K, 0.0, 1.0) : 1.0;
}

double segment_distance2(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 d = b - a;
  const double L2 = dot(d, d);
  const double t = L2 > 0 ? std::clamp(dot(p - a, d) / L2, 0.0, 1.0) : 0.0;
  const Vec3 e = p - (a + d * t);
  return dot(e, e);
}

/// A cell's disagreement between levels measures its error only when the kernel is smooth on it:
/// no shooter edge (off the receiver's plane) within tol::kAreaFFAdmissibleRadii cell radii of
/// its centre. Edges in the receiver's plane (a shared edge) leave the kernel smooth up to them.
bool admissible(const Cell& c, const std::vector<std::array<Vec3, 2>>& edges) {
  const int n = c.quad ? 4 : 3;
  Vec3 m;
  for (int k = 0; k < n; ++k) m += c.c[k];
  m = m / n;
  double r2 = 0;  // squared: no square roots on this per-leaf path
  for (int k = 0; k < n; ++k) r2 = std::max(r2, dot(c.c[k] - m, c.c[k] - m));
  const double limit2 = tol::kAreaFFAdmissibleRadii * tol::kAreaFFAdmissibleRadii * r2;
  for (const auto& e : edges)
    if (segment_distance2(m, e[0], e[1]) < limit2) return false;
  return true;
}

}  // namespace

CornerBall corner_ball(const PolygonView& P) {
  CornerBall b;
  if (P.count == 0) return b;
  for (std::size_t k = 0; k < P.count; ++k) b.c += Vec3{P.x[k], P.y[k], P.z[k]};
  b.c = b.c / static_cast<double>(P.count);
  double r2 = 0;
  for (std::size_t k = 0; k < P.count; ++k) {
    const Vec3 d = Vec3{P.x[k], P.y[k], P.z[k]} - b.c;
    r2 = std::max(r2, dot(d, d));
  }
  b.r = std::sqrt(r2) * (1 + tol::kBoundRoundUpRel);
  return b;
}

int ladder_order(const CornerBall& R, const CornerBall& S, double area_S, const FormFactorOptions& o) {
  if (!(o.tolerance > 0)) return 0;
  const double d = length(R.c - S.c) - R.r - S.r;
  if (!(d > 0)) return 0;
  const double h2 = (R.r / d) * (R.r / d);
  const double F_max = area_S / (kPi * d * d);
  const double allowed = tol::kAreaFFLadderMargin * std::max(o.tolerance, o.absolute_tolerance / F_max);
  double predicted = h2;
  for (int q = 1; q <= o.order && q < kMaxFormFactorOrder; ++q, predicted *= h2)
    if (predicted <= allowed) return q;
  return 0;
}

/// The ladder's rung q: the rule of order q on the cell (coarse) against order q + 1 (fine); the
/// error bound of the fine one as a leaf's (leaf_error), in the leaf's fields.
Scratch::Leaf rung_leaf(const Cell& root, double coarse, double fine, double fine_round,
                        const std::vector<std::array<Vec3, 2>>& edges) {
  Scratch::Leaf L;
  L.cell = root;
  L.coarse = coarse;
  L.fine = fine;
  L.round = fine_round;
  L.err = leaf_error(L, edges);
  return L;
}

bool rung_accepts(const Scratch::Leaf& L, const FormFactorOptions& o, double area) {
  return L.err <= std::max(o.tolerance * std::fabs(L.fine), absolute_floor(o) * area);
}

PairFormFactor rung_result(const Scratch::Leaf& L, int q, double area) {
  PairFormFactor r;
  const double sum_rounding = gamma_n(4.0 * static_cast<double>(rule_size(L.cell, q + 1)) + 8) * std::fabs(L.fine);
  r.F = std::min(1.0, L.fine / area);
  r.error_estimate = (L.err + L.round + sum_rounding) / area;
  r.method.order = q + 1;
  r.method.depth = 0;
  return r;
}

/// A leaf's error bound: its level disagreement where that is trustworthy, else also its area
/// (the kernel lies in [0, 1], so neither rule nor truth can be further apart than that).
double leaf_error(const Scratch::Leaf& L, const std::vector<std::array<Vec3, 2>>& edges) {
  const double d = std::fabs(L.fine - L.coarse);
  return admissible(L.cell, edges) ? d : std::max(d, cell_area(L.cell));
}

namespace {

/// Exact shadows: the candidate occluders of the pair, from one polygon shaft (the hull of R and
/// S, which holds the point shaft of every point of R: polygon_shaft) into s.occluders, ascending.
/// Whether a and b have the same corners in the same cyclic order, either way round (bit for bit).
bool same_polygon(const PolygonView& a, const PolygonView& b) {
  const std::size_t n = a.count;
  if (b.count != n || n == 0) return false;
  auto eq = [&](std::size_t i, std::size_t j) { return a.x[i] == b.x[j] && a.y[i] == b.y[j] && a.z[i] == b.z[j]; };
  for (std::size_t s = 0; s < n; ++s) {
    if (!eq(0, s)) continue;
    bool fwd = true, rev = true;
    for (std::size_t k = 1; k < n && (fwd || rev); ++k) {
      fwd = fwd && eq(k, (s + k) % n);
      rev = rev && eq(k, (s + n - k) % n);
    }
    if (fwd || rev) return true;
  }
  return false;
}

/// The candidates without repeated polygons (same_polygon). True when one of them hides S from all of R (occluder_hides_pair): every point's factor is then
/// exactly 0, and the shadowed integral is 0 without evaluating it.
/// Each kept occluder's penumbra planes for S (penumbra_planes, as the matrix builder's pair
/// test) go to s.pen_planes for the per-point filter (shadowed_sum); none when it has no corner
/// in front of S (then no plane, and the filter keeps it for every point).
bool pair_occluders(const PatchRef& R, const PatchRef& S, const solver::PairVisibility& vis, double eps, Scratch& s) {
  vis.shadows->candidates(polygon_shaft(R.polygon, S.polygon), R.id, S.id, s.occluder_ids);
  s.occluders.clear();
  s.hiders.clear();
  s.pen_planes.clear();
  s.pen_offs.assign(1, 0);
  const Vec3 nS = vis.scene->normal(S.id), cS = vis.scene->centroid(S.id);
  bool hidden = false;
  for (const std::uint32_t k : s.occluder_ids) {
    const PolygonView q = polygon_of(*vis.scene, k);
    // The same polygon twice (the two faces of a double-sided occluder) casts one shadow: the
    // second's cone sides are the first's up to rounding far inside the snapping band, so every
    // piece is already outside them or gone, and only its clipping would be paid for.
    if (std::any_of(s.occluders.begin(), s.occluders.end(), [&](const PolygonView& o) { return same_polygon(o, q); }))
      continue;
    s.occluders.push_back(q);
    s.hiders.emplace_back(S.polygon, q);
    (void)penumbra_planes(S.polygon, nS, cS, q, eps, s.pen_planes);  // false: nothing appended
    s.pen_offs.push_back(static_cast<std::uint32_t>(s.pen_planes.size()));
    hidden = hidden || occluder_hides_pair(R.polygon, S.polygon, q);
  }
  return hidden;
}

/// A plane n·y = d (unit n) at which the combinatorics of a receiver point's visible part of the
/// shooter may change (a visibility event).
struct EventPlane {
  Vec3 n;
  double d = 0;
};

/// Exact shadows, adaptive (shadow_pair): what the receiver's pieces and the leaf bound need.
struct ShadowGeom {
  std::vector<std::vector<Vec3>> pieces;  // the receiver cut at the split events
  Vec3 cS;                                // the clipped shooter's corner ball, area, perimeter, plane
  double rS = 0, area_S = 0, perimeter_S = 0, dS = 0;
  std::vector<CornerBall> occ_ball;       // per occluder: its corner ball and its highest corner
  std::vector<double> occ_height;         //   above S's plane (>= 0)
  double slack = 0;                       // the penumbra test's slack, m
};

/// One pair's state between the steps of integrate_pair.
struct PairContext {
  PairContext(const PatchRef& R_, const PatchRef& S_, const FormFactorOptions& o_, double eps_,
              const solver::PairVisibility& vis_, Scratch& s_, PairFormFactor& out_)
      : R(R_), S(S_), o(o_), eps(eps_), vis(vis_), s(s_), out(out_), nr(R_.normal), ns(S_.normal) {}
  const PatchRef& R;
  const PatchRef& S;
  const FormFactorOptions& o;
  double eps;  // plane-side tolerance, m
  const solver::PairVisibility& vis;
  Scratch& s;
  PairFormFactor& out;
  Vec3 nr, ns;               // receiver and shooter normals
  double dR = 0;             // receiver plane offset nr·(corner 0)
  double smin = 0, rmin = 0;  // lowest corner of S above R's plane, of R above S's (m)
  bool touching = false;     // each reaches the other's plane: adaptive starts one level down
  bool shadow = false;       // visibility is sampled
  std::uint64_t pair_seed = 0;
  double vis_var = 0;        // variance of the shadowed integral from visibility sampling
  bool hidden = false;       // exact shadows: one occluder hides the shooter from all of R
  const ShadowGeom* sg = nullptr;  // exact shadows, adaptive: the shadowed cubature (shadow_pair)
};

/// Step 1: each patch clipped to the other's closed front half-space (the receiver's points behind
/// the shooter see its back, 0; the shooter's part behind the receiver is below its horizon), the
/// shooter's corners into s.shooter and its edges off the receiver's plane into s.near_edges.
/// False when nothing of the pair faces (F = 0).
bool clip_pair(PairContext& c) {
  Scratch& s = c.s;
  const PatchRef &R = c.R, &S = c.S;
  s.tmpS.resize(S.polygon.count);
  for (std::size_t k = 0; k < S.polygon.count; ++k) s.tmpS[k] = {S.polygon.x[k], S.polygon.y[k], S.polygon.z[k]};
  s.tmp.resize(R.polygon.count);
  for (std::size_t k = 0; k < R.polygon.count; ++k) s.tmp[k] = {R.polygon.x[k], R.polygon.y[k], R.polygon.z[k]};
  const double dS = dot(c.ns, s.tmpS[0]);
  c.dR = dot(c.nr, s.tmp[0]);
  double &smin = c.smin, &rmin = c.rmin;
  const Clip cs = clip_to_plane(s.tmpS.data(), s.tmpS.size(), c.nr, c.dR, c.eps, s.S, s.sd, smin);
  if (cs == Clip::nothing) return false;
  const Clip cr = clip_to_plane(s.tmp.data(), s.tmp.size(), c.ns, dS, c.eps, s.R, s.sd, rmin);
  if (cr == Clip::nothing) return false;
  // Touching (or cut by each other's planes): the kernel has corner singularities on the receiver
  // where the shooter meets its plane, and the first level's disagreement is not yet a reliable
  // error measure there, so adaptive mode starts one level down.
  c.touching = smin <= c.eps && rmin <= c.eps;
  c.out.method.clipped = cs == Clip::clipped || cr == Clip::clipped;
  if (s.S.size() < 3 || s.R.size() < 3) return false;
  if (c.out.method.clipped && (polygon_area(s.S) <= 0 || polygon_area(s.R) <= 0)) return false;
  s.shooter.set(s.S.data(), s.S.size());
  s.near_edges.clear();
  for (std::size_t k = 0; k < s.S.size(); ++k) {
    const Vec3& a = s.S[k];
    const Vec3& b = s.S[k + 1 == s.S.size() ? 0 : k + 1];
    if (std::fabs(dot(c.nr, a) - c.dR) <= c.eps && std::fabs(dot(c.nr, b) - c.dR) <= c.eps) continue;
    s.near_edges.push_back({a, b});
  }
  return true;
}

double exact_point(PairContext& c, std::size_t q) {
  Scratch& s = c.s;
  if (!(s.K[q] > 0)) return 0.0;
  const double slack = shadow_tol::kPenumbraSlackRel * c.vis.scene->diagonal;
  const Vec3 x{s.batch.x[q], s.batch.y[q], s.batch.z[q]};
  s.point_occluders.clear();
  for (std::size_t k = 0; k < s.occluders.size(); ++k) {
    const std::span<const SidePlane> planes(s.pen_planes.data() + s.pen_offs[k], s.pen_offs[k + 1] - s.pen_offs[k]);
    if (outside_penumbra(planes, x, slack)) continue;
    if (s.hiders[k].hides(x, c.nr, 0.0)) return 0.0;
    s.point_occluders.push_back(s.occluders[k]);
  }
  return s.point_occluders.empty() ? point_to_polygon(x, c.nr, c.S.polygon)
                                   : occluded_point_to_polygon(x, c.nr, c.S.polygon, s.point_occluders, s.shadow);
}

/// Shadowed value of the rule points in s.batch (weights s.w, kernel values s.K); their jitter
/// streams are numbered from first_point_index.
double shadowed_sum(PairContext& c, std::size_t first_point_index) {
  Scratch& s = c.s;
  double sum = 0;
  if (c.vis.shadows) {  // exact: each point's factor to the part of the shooter it sees
    // The pair's candidates (pair_occluders) hold every point shaft's, so this is
    // occluded_point_to_patch bit for bit (non-candidates clip to nothing), without a shaft query
    // per point; with none it is the kernel at each point. Per point, only the occluders whose
    // penumbra holds it (outside_penumbra with the matrix builder's slack: no segment from x to
    // S meets the others, so their clips cut nothing), as the solver's row builder filters them;
    // a point one of those hides from all of S by the pair test's margin (HideTest:
    // occluder_hides_point) adds exactly 0, as its clip would end Covered.
    for (std::size_t q = 0; q < s.batch.size(); ++q) sum += s.w[q] * exact_point(c, q);
    return sum;
  }
  for (std::size_t q = 0; q < s.batch.size(); ++q) {
    if (!(s.K[q] > 0)) continue;
    double var = 0;
    const Vec3 x{s.batch.x[q], s.batch.y[q], s.batch.z[q]};
    const double V = unoccluded_fraction(s, x, c.nr, c.ns, s.K[q], c.o.vis_samples,
                                         c.pair_seed ^ mix64(first_point_index + q), c.vis, c.out.method.rays, var);
    sum += s.w[q] * s.K[q] * V;
    c.vis_var += s.w[q] * s.w[q] * var;
  }
  return sum;
}

/// Fixed order: the receiver rule of order Q (at least √S per direction when shadowed).
void fixed_order_pair(PairContext& c) {
  Scratch& s = c.s;
  int Q = c.o.order;
  if (c.shadow && !c.vis.shadows) {
    const int qs = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(c.o.vis_samples)) - 1e-9));
    Q = std::min(kMaxFormFactorOrder, std::max(Q, qs));
  }
  c.out.method.order = Q;
  polygon_rule(s.R, Q, s.cells, s.pts, s.w);
  s.batch.clear();
  for (const auto& p : s.pts) s.batch.push(p, c.nr);
  s.K.resize(s.batch.size());
  s.Kabs.resize(s.batch.size());
  eval_kernel(s.shooter, s.batch, s.K.data(), s.Kabs.data());
  c.out.method.evaluations = s.batch.size();
  double sum = 0;
  if (c.hidden) sum = 0;  // every point's exact factor is 0
  else if (c.shadow) sum = shadowed_sum(c, 0);
  else
    for (std::size_t q = 0; q < s.batch.size(); ++q) sum += s.w[q] * s.K[q];
  c.out.F = std::min(1.0, sum / c.R.area);
}

// ---------------------------------------------------------------------------------------------
// Exact shadows, adaptive (adaptive_pair with ShadowGeom): the occluded point factor f(y)
// integrated over the receiver cut at its visibility events, with a proven bound on the leaves
// whose disagreement is not trusted.
//
// f(y) = ∫_{V(y)} k(y, z) dA_z, k = cos θ_y cos θ_z / (π r²), r = |z − y|, over the part V(y) of the
// clipped shooter S' (= s.S, the same for every y of R: R's plane is every receiver point's
// horizon) that no occluder hides from y: V(y) = S' \ ∪_k P_y(O_k), P_y(O) the central projection
// of occluder O from y onto S's plane. Where the combinatorics of V(y) (which corners, edges and
// edge crossings bound it) stay fixed, f is smooth in y. They change only where y crosses
//  * a plane through an edge of an occluder and a corner of S' (a projected edge sweeps over a
//    corner of S'), or through an edge of S' and a corner of an occluder (a projected corner
//    crosses an edge of S'): occluder-shooter events;
//  * an occluder's own plane: where that occluder reaches R's plane (a contact: f jumps there),
//    and where it does not (y sees the occluder edge-on: the hidden part grows like |t|, a kink);
//  * a plane through an edge of one occluder and a corner of another, which then also meets S'
//    (projected corner over projected edge): occluder-occluder events;
//  * a quadric through three edges (two occluders' and one of S', or three occluders'): the
//    crossing of two projected edges passes over a third.
// The first two kinds are split (shadow_events, split_pieces: each event plane that cuts R where
// its event happens, up to tol::kShadowMaxPieces pieces), so the cubature's cells do not straddle
// them and their level disagreement measures a smooth integrand's error, as on unobstructed
// pairs. NOT bounded: the occluder-occluder and quadric events, and the planes past the piece cap.
// Generically f is C¹ across any of these events (the visible area changes like t² with the
// distance t from the event; the split ones alike); it has kinks where edges are parallel (box
// faces have many) and at edge-on planes (split above). The leaves the unsplit events cross keep
// the level disagreement, which is then an estimate, not a bound. (Splitting at occluder-occluder planes, and the bound below on leaves crossed by
// unsplit planes, were measured: with 12 box faces as occluders, pairs then hit the evaluation
// cap; docs/viewfactors.md, "Round 5".) A leaf within kAreaFFAdmissibleRadii cell radii of a
// shooter edge counts the proven bound shadow_bound instead of its whole area:
//
// Lipschitz bound (proof). For y, y' on R write V, V' for their visible parts. Then
//   |f(y) − f(y')| ≤ ∫_{V ∩ V'} |k(y, z) − k(y', z)| + ∫_{V Δ V'} k,
// and along the segment from y to y' (f is continuous when no occluder meets the cell: the
// projections move continuously) the derivative in a direction δ (|δ| = 1, in R's plane) is
//   (a) ∫_V ∂_δ k dA plus (b) ∮ k v_n ds over the moving part of ∂V (Reynolds transport), where
// only projected occluder boundaries move (S''s edges are fixed).
// (a) ∇_y k = [−(n_y c₂ + m c₁) + 4 c₁ c₂ d̂] / (π r³) with c₁ = cos θ_y, c₂ = cos θ_z ∈ [0, 1], so
//     |∇_y k| ≤ 6 / (π r³) and (a) ≤ A_S' · 6 / (π ρ³), ρ a lower bound of r over the cell.
// (b) A point z = o + (o − y)·h_o / (h_y − h_o) of ∂P_y(O) (o on O, heights h above S's plane; put
//     s = h_o / h_y ∈ [0, 1), the fraction of the way from S's plane to y at which the segment
//     meets O) moves, for a fixed o, by dz = −λ·Pδ with λ = s / (1 − s) and P the oblique
//     projection onto S's plane along the line z − y, |P| = 1 / cos φ = r / h_y. At z, k ≤ c₁
//     (h_y / r) / (π r²). So k |v_n| ≤ k |dz| ≤ λ / (π r²) ≤ κ / (π ρ²), κ = s_max / (1 − s_max): the
//     h_y of the grazing projection cancels against cos θ_z. The moving boundary ∂P_y(O) ∩ S' is
//     part of the boundary of the convex P_y(O) ∩ S', no longer than S''s perimeter p_S; only
//     occluders whose penumbra holds part of the cell count (outside it no segment to S' meets O).
//     s_max per occluder: s ≤ h_O / h_y,min (h_O its highest corner over S's plane), and
//     1 − s = |o − y| / |z − y| ≥ dist(O, cell) / r_max.
// So L = 6 A_S' / (π ρ³) + p_S Σ_k κ_k / (π ρ²), and for a rule with positive weights summing to
// the cell's area A_C and the corner mean m_C (every point of the convex cell within its corner
// radius r_C of m_C): |∫_C f − Q_C f| ≤ ∫_C |f − f(m_C)| + Σ_q w_q |f(y_q) − f(m_C)| ≤ 2 L r_C A_C.
// Always, 0 ≤ f ≤ f_max = min(1, A_S' / (π ρ²)), so also |∫_C f − Q_C f| ≤ f_max A_C (both lie in
// [0, f_max A_C]); that is the bound when κ is unbounded (an occluder touching the cell, s → 1)
// or ρ = 0. The leaf's value is its four children's rules: the bound is their sum.

/// Where an event happens inside its plane: the points y = o + α e1 + β e2 with α, β >= 0 and
/// α + β >= t_min (the cone from o spanned by e1, e2, beyond t_min), or, `two_sided`, also with
/// α, β <= 0 (the opposite cone).
struct EventWedge {
  Vec3 o, e1, e2;
  double t_min = 0;
  bool two_sided = false;
};

/// Whether the segment [p, q] of the wedge's plane meets the wedge (grown by a relative margin,
/// so a rounding never drops an event).
bool segment_meets_wedge(const Vec3& p, const Vec3& q, const EventWedge& w) {
  // α, β of a point of the plane: the Gram system of e1, e2.
  const double g11 = dot(w.e1, w.e1), g12 = dot(w.e1, w.e2), g22 = dot(w.e2, w.e2);
  const double det = g11 * g22 - g12 * g12;
  if (!(det > 1e-24 * g11 * g22)) return true;  // degenerate: keep the event
  auto ab = [&](const Vec3& y, double& a, double& b) {
    const double r1 = dot(y - w.o, w.e1), r2 = dot(y - w.o, w.e2);
    a = (g22 * r1 - g12 * r2) / det;
    b = (g11 * r2 - g12 * r1) / det;
  };
  double a0, b0, a1, b1;
  ab(p, a0, b0);
  ab(q, a1, b1);
  const double margin = 1e-9 * (1 + std::max({std::fabs(a0), std::fabs(b0), std::fabs(a1), std::fabs(b1)}));
  // The segment (a, b)(t), t in [0, 1], against the half-planes f(t) = c0 + c1 t >= 0.
  auto meets = [&](double sgn) {
    double lo = 0, hi = 1;
    auto clip = [&](double f0, double f1) {
      f0 += margin;
      f1 += margin;
      if (f0 < 0 && f1 < 0) hi = -1;
      else if (f0 < 0) lo = std::max(lo, f0 / (f0 - f1));
      else if (f1 < 0) hi = std::min(hi, f0 / (f0 - f1));
    };
    clip(sgn * a0, sgn * a1);
    clip(sgn * b0, sgn * b1);
    if (sgn > 0) clip(a0 + b0 - w.t_min, a1 + b1 - w.t_min);
    return lo <= hi;
  };
  return meets(1) || (w.two_sided && meets(-1));
}

/// The plane through p with normal m, if it cuts the receiver piece polygon R (corners more than
/// eps on both sides) where the event happens (the wedge), appended to out (unit normal).
/// `need_S`: only if it also meets S'.
void event_plane(Vec3 m, const Vec3& p, double eps, const std::vector<Vec3>& R, const std::vector<Vec3>* need_S,
                 const EventWedge& wedge, std::vector<EventPlane>& out) {
  const double l = length(m);
  if (!(l > 0)) return;
  m = m / l;
  const double d = dot(m, p);
  auto cuts = [&](const std::vector<Vec3>& P, bool strict) {
    bool above = false, below = false;
    for (const Vec3& q : P) {
      const double f = dot(m, q) - d;
      above = above || (strict ? f > eps : f >= -eps);
      below = below || (strict ? f < -eps : f <= eps);
    }
    return above && below;
  };
  if (!cuts(R, true)) return;
  if (need_S && !cuts(*need_S, false)) return;
  // The segment where the plane crosses R (convex: two crossings of its edges).
  Vec3 ends[2];
  int found = 0;
  for (std::size_t k = 0; k < R.size() && found < 2; ++k) {
    const Vec3& a = R[k];
    const Vec3& b = R[k + 1 == R.size() ? 0 : k + 1];
    const double fa = dot(m, a) - d, fb = dot(m, b) - d;
    if ((fa > 0) != (fb > 0)) ends[found++] = a + (b - a) * (fa / (fa - fb));
  }
  if (found == 2 && !segment_meets_wedge(ends[0], ends[1], wedge)) return;
  out.push_back({m, d});
}

Vec3 corner(const PolygonView& P, std::size_t k) { return {P.x[k], P.y[k], P.z[k]}; }

/// The pair's planar visibility events that cut the clipped receiver s.R (see above).
void shadow_events(const PairContext& c, std::vector<EventPlane>& out) {
  const Scratch& s = c.s;
  out.clear();
  const std::vector<Vec3>& R = s.R;
  const std::vector<Vec3>& S = s.S;
  for (std::size_t k = 0; k < s.occluders.size(); ++k) {
    const PolygonView& O = s.occluders[k];
    for (std::size_t a = 0; a < O.count; ++a) {
      const Vec3 oa = corner(O, a), ob = corner(O, a + 1 == O.count ? 0 : a + 1);
      // y = v + t (w − v), w on [oa, ob], t >= 1.
      for (const Vec3& v : S) event_plane(cross(ob - oa, v - oa), oa, c.eps, R, nullptr, {v, oa - v, ob - v, 1.0, false}, out);
    }
    for (std::size_t e = 0; e < S.size(); ++e) {
      const Vec3& pa = S[e];
      const Vec3& pb = S[e + 1 == S.size() ? 0 : e + 1];
      for (std::size_t a = 0; a < O.count; ++a) {  // y = o + t (o − z), z on [pa, pb], t >= 0
        const Vec3 o = corner(O, a);
        event_plane(cross(pb - pa, o - pa), pa, c.eps, R, nullptr, {o, o - pa, o - pb, 0.0, false}, out);
      }
    }
    // Its own plane, wherever it cuts R: a contact where O reaches R's plane (f jumps), and
    // otherwise the points that see O edge-on (the part of S that O hides grows like |t| with the
    // distance t from that plane: a kink; a review measured errors 1.6-2.1x the estimate with a
    // vertical occluder 0.02-0.15 above the receiver before this plane was cut there).
    if (O.count >= 3) {
      Vec3 N;
      for (std::size_t a = 1; a + 1 < O.count; ++a) N += cross(corner(O, a) - corner(O, 0), corner(O, a + 1) - corner(O, 0));
      event_plane(N, corner(O, 0), c.eps, R, nullptr, {corner(O, 0), {}, {}, 0.0, false}, out);  // degenerate: kept
    }
  }
}

/// s.R cut at the events into g.pieces (at most tol::kShadowMaxPieces: the planes after the cap
/// is reached are not applied).
void split_pieces(const PairContext& c, const std::vector<EventPlane>& events, ShadowGeom& g) {
  g.pieces.assign(1, c.s.R);
  std::vector<double> sd;
  std::vector<Vec3> front, back;
  for (const EventPlane& e : events) {
    const std::size_t n = g.pieces.size();
    for (std::size_t p = 0; p < n; ++p) {
      const std::vector<Vec3>& P = g.pieces[p];
      sd.resize(P.size());
      for (std::size_t k = 0; k < P.size(); ++k) sd[k] = dot(e.n, P[k]) - e.d;
      if (clip_case(sd.data(), sd.size(), c.eps) != Clip::clipped) continue;  // corners on both sides
      if (g.pieces.size() >= static_cast<std::size_t>(tol::kShadowMaxPieces)) break;  // the rest unsplit
      front.resize(2 * P.size());
      back.resize(2 * P.size());
      const std::size_t mf = clip_crossing(P.data(), sd.data(), P.size(), c.eps, front.data());
      for (double& v : sd) v = -v;
      const std::size_t mb = clip_crossing(P.data(), sd.data(), P.size(), c.eps, back.data());
      front.resize(mf);
      back.resize(mb);
      g.pieces[p] = front;
      g.pieces.push_back(back);
    }
  }
  std::erase_if(g.pieces, [](const std::vector<Vec3>& P) { return P.size() < 3 || !(polygon_area(P) > 0); });
  if (g.pieces.empty()) g.pieces.assign(1, c.s.R);  // every piece degenerate: the uncut receiver
}

/// The proven bound of a leaf's error (the proof above): min(Σ_children 2 L r_C A_C, f_max A).
double shadow_bound(const PairContext& c, const Cell& cell) {
  const ShadowGeom& g = *c.sg;
  const Scratch& s = c.s;
  const int n = cell.quad ? 4 : 3;
  Vec3 m;
  for (int k = 0; k < n; ++k) m += cell.c[k];
  m = m / n;
  double r = 0, hy = 1e300;
  for (int k = 0; k < n; ++k) {
    r = std::max(r, length(cell.c[k] - m));
    hy = std::min(hy, dot(c.ns, cell.c[k]) - g.dS);
  }
  r *= 1 + tol::kBoundRoundUpRel;
  const double A = cell_area(cell);
  const double dist = length(m - g.cS);
  const double rho = std::max({dist - r - g.rS, hy, c.smin, 0.0});
  if (!(rho > 0)) return A;
  const double rmax = dist + r + g.rS;
  const double f_max = std::min(1.0, g.area_S / (kPi * rho * rho));
  double kappa = 0;
  for (std::size_t k = 0; k < s.occluders.size(); ++k) {
    const std::span<const SidePlane> planes(s.pen_planes.data() + s.pen_offs[k], s.pen_offs[k + 1] - s.pen_offs[k]);
    bool outside = false;  // the whole (convex) cell beyond one of its penumbra planes
    for (const SidePlane& p : planes) {
      bool all = true;
      for (int q = 0; q < n && all; ++q) all = dot(p.m, cell.c[q]) - p.d > g.slack;
      outside = outside || all;
    }
    if (outside) continue;
    const double s1 = hy > 0 ? g.occ_height[k] / hy : 1.0;
    const double gap = length(m - g.occ_ball[k].c) - r - g.occ_ball[k].r;
    const double s2 = gap > 0 ? 1 - gap / rmax : 1.0;
    const double smax = std::min(s1, s2);
    if (!(smax < 1)) return f_max * A;
    kappa += smax / (1 - smax);
  }
  const double L = 6 * g.area_S / (kPi * rho * rho * rho) + g.perimeter_S * kappa / (kPi * rho * rho);
  double sum = 0;
  for (const Cell& ch : children(cell)) {
    const int nc = ch.quad ? 4 : 3;
    Vec3 mc;
    for (int k = 0; k < nc; ++k) mc += ch.c[k];
    mc = mc / nc;
    double rc = 0;
    for (int k = 0; k < nc; ++k) rc = std::max(rc, length(ch.c[k] - mc));
    sum += 2 * L * rc * cell_area(ch);
  }
  return std::min(sum, f_max * A) * (1 + tol::kBoundRoundUpRel);
}

/// A leaf's error: leaf_error, or for exact shadows its disagreement where it is admissible, else
/// also shadow_bound (which replaces the area there: a proven bound).
double pair_leaf_error(const PairContext& c, const Scratch::Leaf& L) {
  if (!c.sg) return leaf_error(L, c.s.near_edges);
  const double d = std::fabs(L.fine - L.coarse);
  return admissible(L.cell, c.s.near_edges) ? d : std::max(d, shadow_bound(c, L.cell));
}

/// The pieces, the shooter's and the occluders' measures for shadow_bound.
void shadow_geom(const PairContext& c, ShadowGeom& g) {
  const Scratch& s = c.s;
  std::vector<EventPlane> events;
  shadow_events(c, events);
  split_pieces(c, events, g);
  g.cS = corner_mean(s.S.data(), s.S.size());
  g.rS = corner_radius(s.S.data(), s.S.size(), g.cS) * (1 + tol::kBoundRoundUpRel);
  g.area_S = polygon_area(s.S);
  g.perimeter_S = 0;
  for (std::size_t k = 0; k < s.S.size(); ++k) g.perimeter_S += length(s.S[k + 1 == s.S.size() ? 0 : k + 1] - s.S[k]);
  g.perimeter_S *= 1 + tol::kBoundRoundUpRel;
  g.dS = dot(c.ns, s.tmpS[0]);
  g.occ_ball.clear();
  g.occ_height.clear();
  for (const PolygonView& O : s.occluders) {
    g.occ_ball.push_back(corner_ball(O));
    double h = 0;
    for (std::size_t k = 0; k < O.count; ++k) h = std::max(h, dot(c.ns, corner(O, k)) - g.dS);
    g.occ_height.push_back(h);
  }
  g.slack = shadow_tol::kPenumbraSlackRel * c.vis.scene->diagonal;
}

bool by_err(const Scratch::Leaf& a, const Scratch::Leaf& b) { return a.err < b.err; }

/// The exact compensated totals of the leaves' values I and error bounds E.
void leaf_totals(const Scratch& s, double& I, double& E) {
  detail::CompensatedSum si, se;
  for (const auto& L : s.heap) { si.add(L.fine); se.add(L.err); }
  for (const auto& L : s.done) { si.add(L.fine); se.add(L.err); }
  I = si.value();
  E = se.value();
}

/// Adaptive step 1: the root cells (one level down when touching), each with its rule and its four
/// children's, as the heap of leaves ordered by error.
void first_leaves(PairContext& c, std::uint64_t& evals) {
  Scratch& s = c.s;
  const int Q = c.o.order;
  if (c.sg) {  // exact shadows: the pieces' roots
    s.roots.clear();
    for (const auto& piece : c.sg->pieces) {
      root_cells(piece, s.cells);
      s.roots.insert(s.roots.end(), s.cells.begin(), s.cells.end());
    }
  } else {
    root_cells(s.R, s.roots);
  }
  if (c.touching) {
    s.cells = s.roots;
    s.roots.clear();
    for (const auto& r : s.cells)
      for (const auto& ch : children(r)) s.roots.push_back(ch);
  }
  s.heap.clear();
  s.done.clear();
  std::vector<double> vals, rnds;
  s.cells.clear();
  for (const auto& r : s.roots) {
    s.cells.push_back(r);
    for (const auto& ch : children(r)) s.cells.push_back(ch);
  }
  eval_cells(s, s.cells, Q, c.nr, vals, rnds, evals, c.sg ? &c : nullptr);
  for (std::size_t r = 0; r < s.roots.size(); ++r) {
    Scratch::Leaf L;
    L.cell = s.roots[r];
    L.coarse = vals[5 * r];
    for (int k = 0; k < 4; ++k) { L.child[k] = vals[5 * r + 1 + k]; L.fine += L.child[k]; L.round += rnds[5 * r + 1 + k]; }
    L.err = pair_leaf_error(c, L);
    s.heap.push_back(L);
  }
  std::make_heap(s.heap.begin(), s.heap.end(), by_err);
}

/// Splits leaf L into its four children (each with its own four children's rules) onto the heap,
/// updating the running totals.
void split_leaf(PairContext& c, const Scratch::Leaf& L, std::uint64_t& evals, detail::CompensatedSum& runI,
                detail::CompensatedSum& runE, int& depth) {
  Scratch& s = c.s;
  std::vector<double> vals, rnds;
  const auto ch = children(L.cell);
  s.cells.clear();
  for (const auto& k : ch)
    for (const auto& g : children(k)) s.cells.push_back(g);
  eval_cells(s, s.cells, c.o.order, c.nr, vals, rnds, evals, c.sg ? &c : nullptr);
  runI.add(-L.fine);
  runE.add(-L.err);
  for (int k = 0; k < 4; ++k) {
    Scratch::Leaf N;
    N.cell = ch[k];
    N.coarse = L.child[k];
    for (int g = 0; g < 4; ++g) { N.child[g] = vals[4 * k + g]; N.fine += N.child[g]; N.round += rnds[4 * k + g]; }
    N.err = pair_leaf_error(c, N);
    runI.add(N.fine);
    runE.add(N.err);
    s.heap.push_back(N);
    std::push_heap(s.heap.begin(), s.heap.end(), by_err);
  }
  depth = std::max(depth, ch[0].depth + 1);
}

/// Adaptive step 2: global refinement of the leaf whose own rule and its children's disagree most,
/// until the summed disagreement meets max(EPS·|I|, floor) or a cap is hit. I and E: the totals.
void refine(PairContext& c, std::uint64_t& evals, double& I, double& E) {
  Scratch& s = c.s;
  const FormFactorOptions& o = c.o;
  leaf_totals(s, I, E);
  // Running compensated sums of the leaves' values and disagreements, re-added exactly before
  // the loop may stop.
  detail::CompensatedSum runI, runE;
  runI.add(I);
  runE.add(E);
  int depth = s.roots[0].depth + 1;
  const double floor_int = absolute_floor(o) * c.R.area;
  const long long step_cost = static_cast<long long>(16 * rule_size(s.roots[0], o.order));
  bool converged = true;
  while (true) {
    I = runI.value();
    E = runE.value();
    if (E <= std::max(o.tolerance * std::fabs(I), floor_int)) {
      leaf_totals(s, I, E);
      if (E <= std::max(o.tolerance * std::fabs(I), floor_int)) break;
      runI = {};
      runE = {};
      runI.add(I);
      runE.add(E);
    }
    if (s.heap.empty() || static_cast<long long>(evals) + step_cost > o.max_evaluations) { converged = false; break; }
    std::pop_heap(s.heap.begin(), s.heap.end(), by_err);
    const Scratch::Leaf L = s.heap.back();
    s.heap.pop_back();
    if (L.cell.depth + 1 >= o.max_depth) {  // cannot split further: its error stays in the total
      s.done.push_back(L);
      continue;
    }
    split_leaf(c, L, evals, runI, runE, depth);
  }
  leaf_totals(s, I, E);
  c.out.method.depth = depth;
  c.out.method.converged = converged;
  c.out.method.evaluations += evals;  // after the ladder's try, if any
}

/// Adaptive step 3 (sampled shadows): visibility at every leaf's fine points (the leaves the
/// unshadowed kernel chose); returns the shadowed integral.
double shadowed_leaves(PairContext& c) {
  Scratch& s = c.s;
  double value = 0;
  std::size_t index = 0;
  for (const auto* list : {&s.heap, &s.done})
    for (const auto& L : *list) {
      s.cells.clear();
      for (const auto& ch : children(L.cell)) s.cells.push_back(ch);
      s.batch.clear();
      s.w.clear();
      s.pts.clear();
      for (const auto& ch : s.cells) cell_rule(ch, c.o.order, s.pts, s.w);
      for (const auto& p : s.pts) s.batch.push(p, c.nr);
      s.K.resize(s.batch.size());
      s.Kabs.resize(s.batch.size());
      eval_kernel(s.shooter, s.batch, s.K.data(), s.Kabs.data());
      c.out.method.evaluations += s.batch.size();
      const double fine = shadowed_sum(c, index);
      value += fine;
      index += s.batch.size();
    }
  return value;
}

/// The ladder for a far pair (ladder_order): rungs q, q + 1, ... up to Q, each the rule of order q
/// on the receiver against order q + 1, until one meets the tolerance (the matrix's batched path
/// forms the first rung's sums the same way). False: the pair is subdivided at Q.
bool ladder_pair(PairContext& c) {
  Scratch& s = c.s;
  if (c.touching || c.shadow || c.out.method.clipped || (s.R.size() != 3 && s.R.size() != 4)) return false;
  const int q0 = ladder_order(corner_ball(c.R.polygon), corner_ball(c.S.polygon), c.S.area, c.o);
  if (q0 == 0) return false;
  Cell root;
  root.quad = s.R.size() == 4;
  for (std::size_t k = 0; k < s.R.size(); ++k) root.c[k] = s.R[k];
  s.cells.assign(1, root);
  std::vector<double> vals, rnds;
  std::uint64_t evals = 0;
  eval_cells(s, s.cells, q0, c.nr, vals, rnds, evals);
  double coarse = vals[0];
  for (int q = q0; q <= c.o.order && q < kMaxFormFactorOrder; ++q) {
    eval_cells(s, s.cells, q + 1, c.nr, vals, rnds, evals);
    const Scratch::Leaf L = rung_leaf(root, coarse, vals[0], rnds[0], s.near_edges);
    if (rung_accepts(L, c.o, c.R.area)) {
      const std::uint64_t spent = c.out.method.evaluations + evals;
      c.out = rung_result(L, q, c.R.area);
      c.out.method.evaluations = spent;
      return true;
    }
    coarse = vals[0];
  }
  c.out.method.evaluations += evals;
  return false;
}

/// A far pair by the a-priori bound (cubature_bound.h): an unclipped, untouching, unshadowed pair
/// with a parallelogram receiver evaluates the one q1 × q2 rule whose bound meets the tolerance
/// (for the centroid estimate of F, then once more for the F found if that was too high) and
/// reports the bound. False: no order meets it (the ladder and the subdivision take the pair).
/// The matrix's batched path forms the same sums (view_factor_matrix.cpp).
bool bounded_pair(PairContext& c) {
  Scratch& s = c.s;
  if (c.touching || c.shadow || c.out.method.clipped || s.R.size() != 4) return false;
  const AffineCell A = affine_cell(s.R.data(), 4);
  if (!A.ok) return false;
  const Vec3 cS = corner_mean(s.S.data(), s.S.size());
  const PairSeparation sep =
      pair_separation(A, c.ns, cS, corner_radius(s.S.data(), s.S.size(), cS), c.smin, c.rmin, c.eps);
  BoundedOrder b = choose_bounded(A, sep, c.S.area, c.R.area, c.nr, cS, c.ns, c.o);
  std::uint64_t evals = 0;
  for (int attempt = 0; attempt < 2 && b.q1 > 0; ++attempt) {
    s.pts.clear();
    s.w.clear();
    affine_rule(A, b.q1, b.q2, s.pts, s.w);
    s.batch.clear();
    for (const auto& p : s.pts) s.batch.push(p, c.nr);
    s.K.resize(s.batch.size());
    s.Kabs.resize(s.batch.size());
    eval_kernel(s.shooter, s.batch, s.K.data(), s.Kabs.data());
    evals += s.batch.size();
    double I = 0, round = 0;
    for (std::size_t q = 0; q < s.batch.size(); ++q) {
      I += s.w[q] * s.K[q];
      round += s.w[q] * kernel_rounding(s.Kabs[q], s.shooter.m);
    }
    if (bounded_accepts(b, I, c.R.area, c.o)) {
      const std::uint64_t spent = c.out.method.evaluations + evals;
      c.out = bounded_result(b, I, round, c.R.area);
      c.out.method.evaluations = spent;
      return true;
    }
    b = choose_bounded(A, sep, c.S.area, c.R.area, std::fabs(I) / c.R.area, c.o);
  }
  c.out.method.evaluations += evals;
  return false;
}

/// Adaptive: refine, then shadow, then F and its error bound.
void adaptive_pair(PairContext& c) {
  Scratch& s = c.s;
  ShadowGeom g;
  if (c.shadow && c.vis.shadows) {
    // Exact shadows: the shadowed integrand refined itself, on the receiver cut at its events.
    if (c.hidden) {  // every point's factor is exactly 0
      c.out.F = 0;
      c.out.error_estimate = 0;
      return;
    }
    shadow_geom(c, g);
    c.sg = &g;
  }
  std::uint64_t evals = 0;
  first_leaves(c, evals);
  double I = 0, E = 0;
  refine(c, evals, I, E);
  double round = 0;
  for (const auto& L : s.heap) round += L.round;
  for (const auto& L : s.done) round += L.round;
  // Hidden (exact shadows): every leaf's shadowed sums are exactly 0, so are their differences.
  const double value = c.sg ? I : c.shadow ? shadowed_leaves(c) : I;
  // Rounding: each kernel value's (`round`), each leaf's sum of 4 rules (compensated across
  // leaves), and the visibility sampling's twice standard error.
  const double sum_rounding = gamma_n(4.0 * static_cast<double>(rule_size(s.roots[0], c.o.order)) + 8) * std::fabs(value);
  const double err = E + round + sum_rounding + (c.shadow && !c.sg ? 2 * std::sqrt(c.vis_var) : 0.0);
  c.out.F = std::min(1.0, value / c.R.area);
  c.out.error_estimate = err / c.R.area;
}

}  // namespace

PairFormFactor integrate_pair(const PatchRef& R, const PatchRef& S, const FormFactorOptions& o, double eps,
                              const solver::PairVisibility& vis, Scratch& s) {
  PairFormFactor out;
  out.method.order = o.order;
  const bool adaptive = o.tolerance > 0;
  if (!adaptive) out.error_estimate = std::numeric_limits<double>::quiet_NaN();
  else out.error_estimate = 0;
  if (R.polygon.count < 3 || S.polygon.count < 3 || !(R.area > 0)) return out;
  PairContext c(R, S, o, eps, vis, s, out);
  if (!clip_pair(c)) return out;
  c.shadow = (vis.rays != nullptr && o.vis_samples > 0) || vis.shadows != nullptr;
  out.method.shadowed = c.shadow;
  if (c.shadow && !vis.shadows) s.sampler.set(s.S);
  if (vis.shadows) c.hidden = pair_occluders(R, S, vis, eps, s);
  c.pair_seed = mix64((static_cast<std::uint64_t>(R.id) << 32) ^ S.id);
  if (adaptive) {
    if (!bounded_pair(c) && !ladder_pair(c)) adaptive_pair(c);
  } else {
    fixed_order_pair(c);
  }
  return out;
}

namespace {

double plane_eps(const FormFactorOptions& o, const PatchRef& a, const PatchRef& b) {
  double L = o.length_scale_m;
  if (!(L > 0)) {
    Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
    for (const PatchRef* p : {&a, &b})
      for (std::size_t k = 0; k < p->polygon.count; ++k) {
        lo = {std::min(lo.x, p->polygon.x[k]), std::min(lo.y, p->polygon.y[k]), std::min(lo.z, p->polygon.z[k])};
        hi = {std::max(hi.x, p->polygon.x[k]), std::max(hi.y, p->polygon.y[k]), std::max(hi.z, p->polygon.z[k])};
      }
    L = length(hi - lo);
  }
  return tol::kPlaneSideRel * L;
}

}  // namespace
}  // namespace detail

using detail::Cell;
using detail::PointBatch;
using detail::ShooterGeom;

PairFormFactor area_form_factor(const PatchRef& receiver, const PatchRef& shooter, const FormFactorOptions& options,
                                const PairVisibility& vis) {
  detail::Scratch s;
  FormFactorOptions o = options;
  o.order = std::clamp(o.order, 1, kMaxFormFactorOrder);
  return detail::integrate_pair(receiver, shooter, o, detail::plane_eps(o, receiver, shooter), vis, s);
}

QuadratureRule receiver_rule(const PolygonView& polygon, int order) {
  QuadratureRule r;
  std::vector<Vec3> P(polygon.count);
  for (std::size_t k = 0; k < polygon.count; ++k) P[k] = {polygon.x[k], polygon.y[k], polygon.z[k]};
  if (P.size() < 3) return r;
  std::vector<Cell> cells;
  detail::polygon_rule(P, std::clamp(order, 1, kMaxFormFactorOrder), cells, r.points, r.weights);
  return r;
}

double point_to_polygon_unclipped(const Vec3& p, const Vec3& n, const PolygonView& polygon) {
  if (polygon.count < 3) return 0.0;
  std::vector<Vec3> P(polygon.count);
  for (std::size_t k = 0; k < polygon.count; ++k) P[k] = {polygon.x[k], polygon.y[k], polygon.z[k]};
  ShooterGeom g;
  g.set(P.data(), P.size());
  PointBatch b;
  b.push(p, n);
  double K = 0, A = 0;
  detail::eval_kernel(g, b, &K, &A);
  return K;
}

}  // namespace cellrad::solver
