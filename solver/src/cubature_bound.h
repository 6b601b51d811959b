#pragma once
// Internal: an a-priori error bound of the tensor Gauss–Legendre rule on a receiver parallelogram
// for the pair form factor F_{R→S} (cubature_bound.cpp), so that a far pair evaluates one rule,
// chosen by the bound, and reports the bound as its estimate (pair_form_factor.cpp and the
// matrix's batched path, view_factor_matrix.cpp).
//
// The receiver R is x(u,v) = c + u e1 + v e2, u, v in [-1, 1]; the integrand on it is the point
// factor F(x) = ∫_S k(x,y) dA_y of the UNCLIPPED kernel k = (n_x·(y−x))(n_y·(x−y)) / (π|y−x|⁴),
// which is what the point kernel computes when S is wholly in front of R's plane and R of S's
// (no clipping). For complex x = a + i b with |y − a| > |b| for all y in S, |(y−x)·(y−x)| ≥
// |y−a|² − |b|² and each numerator factor is at most |y−a| + |b|, so |k| ≤ 1/(π(|y−a| − |b|)²):
// F continues analytically there with |F| ≤ A_S / (π (D − β)²), D a lower bound of |y − a| and
// β ≥ |b|. On the Bernstein ellipse E_ρ in u (v real), the real part leaves R by at most
// (a_ρ − 1)|e1| along e1 and |b| ≤ b_ρ|e1| (a_ρ, b_ρ = (ρ ± 1/ρ)/2).
//
// One dimension: f analytic in E_ρ, |f| ≤ M has Chebyshev coefficients |a_k| ≤ 2Mρ^{-k}; the
// q-point Gauss rule G is exact to degree 2q − 1 and odd T_k integrate to 0 both ways; for even
// k, |∫T_k| = 2/(k² − 1) and |G(T_k)| ≤ Σw = 2, so
//   |∫f − G(f)| ≤ Σ_{even k ≥ 2q} 2Mρ^{-k} (2 + 2/(k²−1)) ≤ C_q M ρ^{2−2q} / (ρ² − 1),
//   C_q = 4 + 4/(4q² − 1)  (64/15 for q ≥ 2: Trefethen 2008, SIAM Rev. 50, Thm 4.5, with
//   n + 1 = q points; 16/3 for q = 1).
// Tensor rule q1 × q2 (positive weights): |I − Q| ≤ 2 C_{q1} M_1 ρ1^{2−2q1}/(ρ1² − 1) + the
// same in v (the outer rule on ∫f dv, |∫f dv| ≤ 2M_1; the inner rules' errors weighted by Σw = 2).
// Divided by A_R: the form factor's error. ρ is chosen per grid value of the separation (a
// table, cubature_bound.cpp), which only makes the bound larger, never invalid.
#include "cubature.h"

#include <cstdint>
#include <limits>
#include <span>
#include <vector>

namespace cellrad::solver::detail {

/// A receiver quad as the parallelogram c + u e1 + v e2 (u, v in [-1, 1]); ok only when the quad
/// is one up to tol::kAffineSkewRel (the rest, |c0 + c2 − c1 − c3|, enters the bound as `skew`).
struct AffineCell {
  Vec3 c, e1, e2;
  double h1 = 0, h2 = 0;  // |e1|, |e2|, m
  double jac = 0;         // |e1 × e2|: the parallelogram's area is 4·jac
  double skew = 0;        // |c0 + c2 − c1 − c3|, m
  double inv_h[2] = {0, 0};  // 1/|e_k|, rounded down (a δ = D/h from it is never above the true one)
  double coef[2] = {0, 0};   // 2·jac / (π |e_k|²): × A_S / A_R, the table value's factor (m⁻² · m²)
  double radius = 0;         // max |±e1 ± e2| + skew, rounded up: every point of the quad is within it of c
  double corner_shift = 0;   // a bound of |quad corner k − (c ± e1 ± e2)| (skew/4 and rounding), m
  bool ok = false;
};
AffineCell affine_cell(const Vec3* corners, std::size_t n);

/// The separation of a pair that the bound uses, m: `dist` a lower bound of the distance between
/// R and S (the Lipschitz form: a point of the grown region is within (a_ρ − 1)h of R), `plane[k]`
/// a lower bound of |y − a| that growing R along e_k does not lower (S's height above R's plane;
/// R's above S's when n_S·e_k = 0), or 0.
struct PairSeparation {
  double dist = 0;
  double plane[2] = {0, 0};
};

/// The mean of n corners (S's centre for pair_separation and centroid_estimate).
Vec3 corner_mean(const Vec3* P, std::size_t n);
/// The largest distance of P's corners from c, rounded up.
double corner_radius(const Vec3* P, std::size_t n, const Vec3& c);
/// From S's corner mean cS and its corner radius rS, S's normal, S's height above R's plane
/// (smin: min over S's corners of n_R·y − d_R) and R's above S's (rmin), less `margin` (m, the
/// plane-side tolerance: rounding of the corners). The distance is the largest of smin, rmin and
/// |cS − c| − rS − R.radius (the two balls').
PairSeparation pair_separation(const AffineCell& R, const Vec3& nS, const Vec3& cS, double rS, double smin,
                               double rmin, double margin);

/// Direction k's term of the tensor bound at q points, a form-factor error (÷ area_R): +inf when
/// no grid separation holds (the pair is too close for the bound).
double direction_bound(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R, int k, int q);

/// The orders whose bound meets `target` (a form factor): q1, q2 the lowest with each direction's
/// bound ≤ target/2 (≤ q_max), and their total with the skew's share; q1 = 0: none.
struct BoundedOrder {
  int q1 = 0, q2 = 0;
  bool five = false;  // q1 = q2 = 2 on the five-point rule (five_point_bound) instead of 2 × 2 Gauss
  double bound = std::numeric_limits<double>::infinity();  // |F_q − F| ≤ this (before rounding)
};
BoundedOrder bounded_order(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R,
                           double target, int q_max);

/// The q1 × q2 Gauss–Legendre rule on R (weights in m², summing to 4·jac), appended; point (a, b)
/// is affine_point(R, t1[a], t2[b]) with weight 4·w1[a]·w2[b]·jac (gauss01's nodes and weights).
void affine_rule(const AffineCell& R, int q1, int q2, std::vector<Vec3>& pts, std::vector<double>& w);
inline Vec3 affine_point(const AffineCell& R, double t1, double t2) {
  return R.c + R.e1 * (2 * t1 - 1) + R.e2 * (2 * t2 - 1);
}

/// The point-to-point estimate of F_{R→S} from R's centre and S's corner mean (for the relative
/// tolerance's target before anything is evaluated; the result is checked against the F found).
double centroid_estimate(const AffineCell& R, const Vec3& nR, const Vec3& cS, const Vec3& nS, double area_S);

/// The five-point rule (centre weight 8/3, corners 1/3 on [−1, 1]², times jac; exact to degree 3)
/// with the points at R's CENTRE c and at the QUAD's own corners (so that the cells of a grid
/// share them): its bound as a form-factor error, +inf when none holds. Proof:
//
// Let M, T be the 1-D midpoint and trapezoid rules on [−1, 1] (M g = 2g(0), T g = g(−1) + g(1))
// and S = (2/3)M + (1/3)T Simpson's. The five-point rule is Q = (2/3) M⊗M + (1/3) T⊗T, and
//   Q = S⊗S + (2/9)(M − T)⊗(M − T)
// (expand: S⊗S = (4/9)MM + (2/9)(MT + TM) + (1/9)TT). So for f(u, v) = F(c + u e1 + v e2),
//   |I f − Q f| ≤ |I f − (S⊗S) f| + (2/9) |(M − T)⊗(M − T) f|.
// 1. S has positive weights summing to 2, is exact to degree 3 and symmetric (odd T_k give 0 both
//    ways), which is all the tensor Gauss bound above uses of the 2-point rule: the same bound,
//    direction_bound(k = 0, q = 2) + direction_bound(k = 1, q = 2), holds for S⊗S.
// 2. (M − T) g = 2g(0) − g(1) − g(−1) = −∫(1 − |t|) g''(t) dt with ∫(1 − |t|) dt = 1, so
//    |(M − T)⊗(M − T) f| ≤ max over [−1, 1]² of |f_uuvv|. Cauchy's estimate on the polydisc
//    |z1 − u0| ≤ r1, |z2 − v0| ≤ r2 gives |f_uuvv| ≤ 2!·2!·M / (r1² r2²), M a bound of |f| there.
//    With r_k = s/h_k, a point x0 + z1 e1 + z2 e2 has real part a within |Re z1| h1 + |Re z2| h2 of
//    x0 and imaginary part b of length ≤ |Im z1| h1 + |Im z2| h2, so |y − a| − |b| ≥ D − 2√2 s (D the
//    pair's distance, the Lipschitz form) and, as a stays in R's plane, ≥ P − 2s (P S's height
//    above that plane: min of sep.plane, which is R's height above S's plane only when both e_k
//    lie in S's plane, i.e. R's plane is parallel to it). With |F| ≤ A_S/(π gap²) there (header):
//    s = D/(3√2) gives max|f_uuvv| ≤ 4·2916 h1²h2² A_S/(π D⁶), s = P/3 gives 4·729 h1²h2² A_S/(π P⁶).
//    Times (2/9) and jac/A_R (the integral is jac ∫∫ f du dv): the mixed term below.
// 3. The points are the quad's corners C_k, not the parallelogram's c ± e1 ± e2: |F(C_k) − F(P_k)|
//    ≤ |∇F| corner_shift with |∇_x k| ≤ 6/(π|y − x|³) (the kernel's gradient: 2 terms from the
//    numerator, 4 from |d|⁻⁴), so (jac/A_R)(4/3)·6 A_S/(π (D − corner_shift)³)·corner_shift.
// 4. The parallelogram is not the quad: skew_error, as for the Gauss rules.
/// The five-point rule's weights in m² for a parallelogram of |e1 × e2| = jac: centre, each corner.
inline double five_centre_weight(double jac) { return 8.0 / 3.0 * jac; }
inline double five_corner_weight(double jac) { return jac / 3.0; }
double five_point_bound(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R);
/// The same from `tensor`, parts 1 and 4 already summed (bounded_order's bound at q1 = q2 = 2).
double five_point_bound(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R, double tensor);

/// The orders for the pair's tolerance, max(EPS·F_est, the absolute floor), up to
/// tol::kAreaFFBoundMaxOrder.
BoundedOrder choose_bounded(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R,
                            double F_est, const FormFactorOptions& o);
/// The same with F_est = centroid_estimate(R, nR, cS, nS, area_S), which is skipped when EPS·F
/// cannot exceed the absolute floor (F ≤ A_S / (π D²)).
BoundedOrder choose_bounded(const AffineCell& R, const PairSeparation& sep, double area_S, double area_R,
                            const Vec3& nR, const Vec3& cS, const Vec3& nS, const FormFactorOptions& o);
/// A receiver the matrix may put on the bounded rule: its index and its heights (smin, rmin as
/// pair_separation takes them).
struct BoundedCandidate {
  std::uint32_t j = 0;
  double smin = 0, rmin = 0;
};
/// A receiver on the bounded rule: its index and orders.
struct BoundedReceiver {
  std::uint32_t j = 0;
  BoundedOrder b;
};
/// One shooter's candidates at once (the matrix's batched path; the same choose_bounded per
/// candidate, in one loop of this file, inlined): receiver c.j is affine[c.j] with area
/// area_R[c.j] and normal (nx, ny, nz)[c.j]; the shooter has corner mean cS, corner radius rS,
/// normal nS and area area_S. Candidates an order meets go to `bounded` (in order), the others'
/// indices to `rest`. A 2 × 2 pair whose five_point_bound also meets the target takes the five-point
/// rule instead (b.five, b.bound its bound).
void choose_bounded_many(std::span<const BoundedCandidate> cand, const AffineCell* affine, const double* area_R,
                         const double* nx, const double* ny, const double* nz, const Vec3& cS, double rS,
                         const Vec3& nS, double area_S, double margin, const FormFactorOptions& o,
                         std::vector<BoundedReceiver>& bounded, std::vector<std::uint32_t>& rest);

/// Whether the bound meets the tolerance for the F found, I / area_R (I = Σ w K, m²).
bool bounded_accepts(const BoundedOrder& b, double I, double area_R, const FormFactorOptions& o);
/// The pair's result: F = I / area_R, estimate = bound + (Σ w·rounding(K) + the sum's rounding) / area_R.
PairFormFactor bounded_result(const BoundedOrder& b, double I, double round, double area_R);

}  // namespace cellrad::solver::detail
