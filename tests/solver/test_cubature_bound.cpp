// The a-priori Gauss–Legendre bound of the pair form factor (solver/src/cubature_bound.h): it
// holds against an independent reference on random far pairs and on closed forms, and it lets
// far pairs through at a low order.
#include <cellrad/testing/catalog.h>

#include <cellrad/solver/area_form_factor.h>
#include <cellrad/solver/tolerances.h>

#include "cubature_bound.h"

#include <boost/test/unit_test.hpp>

#include <cmath>
#include <random>

using namespace cellrad;
using namespace cellrad::solver;
using cellrad::testing::catalog_parallel;
using cellrad::testing::catalog_perpendicular;
using cellrad::testing::Poly;

namespace {

std::vector<Vec3> corners(const Poly& p) {
  std::vector<Vec3> c;
  for (std::size_t k = 0; k < p.x.size(); ++k) c.push_back({p.x[k], p.y[k], p.z[k]});
  return c;
}

/// The pair's bound inputs exactly as integrate_pair forms them (planes through corner 0).
struct Bounded {
  solver::detail::AffineCell A;
  solver::detail::PairSeparation sep;
};
Bounded bound_inputs(const Poly& R, const Poly& S) {
  const auto rc = corners(R), sc = corners(S);
  Bounded b;
  b.A = solver::detail::affine_cell(rc.data(), rc.size());
  double smin = 1e300, rmin = 1e300;
  for (const auto& y : sc) smin = std::min(smin, dot(R.n, y) - dot(R.n, rc[0]));
  for (const auto& x : rc) rmin = std::min(rmin, dot(S.n, x) - dot(S.n, sc[0]));
  const Vec3 cS = solver::detail::corner_mean(sc.data(), sc.size());
  b.sep = solver::detail::pair_separation(b.A, S.n, cS, solver::detail::corner_radius(sc.data(), sc.size(), cS), smin,
                                          rmin, 0.0);
  return b;
}

/// F by the q1 × q2 rule of the bound, through the public point kernel.
double rule_value(const Poly& R, const Poly& S, const solver::detail::AffineCell& A, int q1, int q2) {
  std::vector<Vec3> pts;
  std::vector<double> w;
  solver::detail::affine_rule(A, q1, q2, pts, w);
  double I = 0;
  for (std::size_t k = 0; k < pts.size(); ++k) I += w[k] * point_to_polygon_unclipped(pts[k], R.n, S.view());
  return I / R.area;
}

/// The reference: order 16 (Gauss 16 × 16) on the receiver, far below every error compared here.
double reference(const Poly& R, const Poly& S) {
  FormFactorOptions o;
  o.order = kMaxFormFactorOrder;
  return area_form_factor(R.ref(), S.ref(), o).F;
}

Vec3 unit_vector(std::mt19937_64& g) {
  std::normal_distribution<double> n;
  const Vec3 v{n(g), n(g), n(g)};
  return v / length(v);
}

/// A random parallelogram receiver and a random convex shooter (parallelogram or triangle), each
/// wholly in front of the other's plane, at distances from touching to far. `elongated`: the
/// receiver's aspect ratio drawn from 10 to 200 instead of at most 10.
std::pair<Poly, Poly> random_pair(std::mt19937_64& g, bool elongated = false) {
  std::uniform_real_distribution<double> u(0, 1);
  for (;;) {
    const Vec3 nR = unit_vector(g);
    Vec3 t1 = cross(nR, unit_vector(g));
    t1 = t1 / length(t1);
    const Vec3 t2 = cross(nR, t1);
    const double a = 0.05 + 0.45 * u(g), shear = u(g) - 0.5;
    double b = 0.05 + 0.45 * u(g);
    if (elongated) b = a / (10 + 190 * u(g));
    const Vec3 e1 = t1 * a, e2 = (t2 + t1 * shear) * b;
    const Vec3 c{u(g), u(g), u(g)};
    const Poly R({c - e1 - e2, c + e1 - e2, c + e1 + e2, c - e1 + e2}, 0);  // normal nR
    // The shooter's centre in front of R, from nearly touching to several sizes away.
    const double dist = 0.02 + 3 * u(g) * u(g);
    const Vec3 cS = c + nR * (dist * (0.1 + u(g))) + t1 * (dist * (u(g) - 0.5)) + t2 * (dist * (u(g) - 0.5));
    Vec3 nS = unit_vector(g);
    if (dot(nS, c - cS) < 0) nS = nS * -1.0;
    Vec3 s1 = cross(nS, unit_vector(g));
    s1 = s1 / length(s1);
    const Vec3 s2 = cross(nS, s1);
    const double sa = 0.05 + 0.4 * u(g), sb = 0.05 + 0.4 * u(g);
    std::vector<Vec3> sc;
    if (u(g) < 0.5) sc = {cS - s1 * sa - s2 * sb, cS + s1 * sa - s2 * sb, cS + s1 * sa + s2 * sb, cS - s1 * sa + s2 * sb};
    else sc = {cS - s1 * sa, cS + s1 * sa - s2 * sb, cS + s2 * sb};
    const Poly S(sc, 1);
    bool front = true;
    for (const auto& y : sc) front = front && dot(nR, y - c) > 0;
    for (const auto& x : corners(R)) front = front && dot(S.n, x - cS) > 0;
    if (front) return {R, S};
  }
}

/// How close a bound comes to the errors above rounding (1e-12 of F): the largest error/bound and
/// how many are within 1000× of their bound.
struct Tightness {
  int tight = 0;
  double worst = 0;
  void add(double err, double bound, double F) {
    if (!(err > 1e-12 * F)) return;
    worst = std::max(worst, err / bound);
    tight += err > 1e-3 * bound;
  }
};

}  // namespace

BOOST_AUTO_TEST_SUITE(cubature_bound)

BOOST_AUTO_TEST_CASE(bound_holds_on_random_pairs_at_every_order) {
  // 400 random pairs, every q1 × q2 up to 8 × 8 with a finite bound: |F_q − F_ref| <= bound
  // (rounding of a few ulps of F allowed on top: the bound covers the quadrature, not the sums).
  std::mt19937_64 g(20261217);
  int finite = 0, compared = 0;
  Tightness t;
  for (int n = 0; n < 400; ++n) {
    const auto [R, S] = random_pair(g);
    const auto in = bound_inputs(R, S);
    BOOST_REQUIRE(in.A.ok);
    const double Fref = reference(R, S);
    for (int q1 = 1; q1 <= 8; ++q1)
      for (int q2 = 1; q2 <= 8; q2 += 1 + (q1 > 3)) {
        const double bound = solver::detail::direction_bound(in.A, in.sep, S.area, R.area, 0, q1) +
                             solver::detail::direction_bound(in.A, in.sep, S.area, R.area, 1, q2);
        ++compared;
        if (!std::isfinite(bound)) continue;
        ++finite;
        const double err = std::fabs(rule_value(R, S, in.A, q1, q2) - Fref);
        BOOST_TEST_INFO_SCOPE("pair " << n << " q " << q1 << "x" << q2 << " F " << Fref << " dist " << in.sep.dist);
        BOOST_TEST(err <= bound + 1e-14 * Fref + 1e-16);
        t.add(err, bound, Fref);
      }
  }
  BOOST_TEST_MESSAGE(finite << " of " << compared << " rules with a finite bound; largest error/bound "
                            << t.worst << " (errors above rounding); " << t.tight << " within 1000x of it");
  BOOST_TEST(finite > compared / 3);  // the bound is not vacuous: most pairs have one
  BOOST_TEST(t.tight > 0);             // and is not absurdly loose everywhere
}

BOOST_AUTO_TEST_CASE(closed_forms_through_the_bounded_rule) {
  // Parallel squares a apart (Howell C-11) and perpendicular rectangles with a gap (C-14 by
  // superposition): the pair takes the bounded rule (depth 0, one rule, evaluations q1·q2) and its
  // estimate bounds the error against the closed form and meets the tolerance.
  int bounded = 0, cases = 0;
  for (double eps : {1e-4, 1e-6, 1e-8, 1e-10}) {
    for (double a : {0.05, 0.1, 0.3}) {
      const Poly R({{0, 0, 0}, {a, 0, 0}, {a, a, 0}, {0, a, 0}}, 0);
      const Poly S({{0, 0, 1}, {0, a, 1}, {a, a, 1}, {a, 0, 1}}, 1);
      FormFactorOptions o;
      o.order = 2;
      o.tolerance = eps;
      const auto r = area_form_factor(R.ref(), S.ref(), o);
      const double golden = catalog_parallel(a, a, 1);
      BOOST_TEST_INFO_SCOPE("parallel a=" << a << " eps=" << eps << " F=" << r.F << " evals " << r.method.evaluations);
      BOOST_TEST(r.error_estimate >= std::fabs(r.F - golden));
      BOOST_TEST(r.error_estimate <= eps * r.F * (1 + 1e-9) + 1e-15);
      const bool one_rule = r.method.depth == 0 &&
                            r.method.evaluations <= static_cast<std::uint64_t>(r.method.order * r.method.order);
      bounded += one_rule;
      ++cases;
    }
    // Receiver l × w in z = 0 at y in [gap, gap + w], shooter l × h in y = 0: A_R F = A(g+w) F(g+w) − A(g) F(g).
    for (double gap : {0.1, 0.5}) {
      const double l = 1, w = 0.5, h = 0.7;
      const Poly R({{0, gap, 0}, {l, gap, 0}, {l, gap + w, 0}, {0, gap + w, 0}}, 0);
      const Poly S({{0, 0, 0}, {0, 0, h}, {l, 0, h}, {l, 0, 0}}, 1);
      const double golden = ((gap + w) * catalog_perpendicular(l, gap + w, h) - gap * catalog_perpendicular(l, gap, h)) / w;
      FormFactorOptions o;
      o.order = 2;
      o.tolerance = eps;
      const auto r = area_form_factor(R.ref(), S.ref(), o);
      BOOST_TEST_INFO_SCOPE("perpendicular gap=" << gap << " eps=" << eps << " F=" << r.F << " golden " << golden);
      BOOST_TEST(r.error_estimate >= std::fabs(r.F - golden));
      BOOST_TEST(r.error_estimate <= std::max(eps * r.F * (1 + 1e-9), tol::kAreaFFAbsFloor) + 1e-15);
      bounded += r.method.depth == 0 && r.method.evaluations <= 256;
      ++cases;
    }
  }
  BOOST_TEST_MESSAGE(bounded << " of " << cases << " closed-form pairs on the bounded rule");
  BOOST_TEST(bounded >= 12);
}

BOOST_AUTO_TEST_CASE(far_pairs_take_a_low_order) {
  // Cube-like patches: 1/30-wide squares, opposite (1 apart) and perpendicular (0.5 apart): at
  // an absolute 1e-7 the bound admits 2 × 2 and at most 3 × 3 points (counted, not timed); at
  // 1e-7 relative, more; the nearer the pair, the higher the order.
  const double h = 1.0 / 30;
  const Poly R({{0.5, 0.5, 0}, {0.5 + h, 0.5, 0}, {0.5 + h, 0.5 + h, 0}, {0.5, 0.5 + h, 0}}, 0);
  const Poly opposite({{0.5, 0.5, 1}, {0.5, 0.5 + h, 1}, {0.5 + h, 0.5 + h, 1}, {0.5 + h, 0.5, 1}}, 1);
  const Poly side({{0, 0.5, 0.5}, {0, 0.5 + h, 0.5}, {0, 0.5 + h, 0.5 + h}, {0, 0.5, 0.5 + h}}, 2);  // x = 0, facing +x
  const Poly near({{0, 0.5, 2 * h}, {0, 0.5 + h, 2 * h}, {0, 0.5 + h, 3 * h}, {0, 0.5, 3 * h}}, 3);
  BOOST_REQUIRE(dot(side.n, Vec3{1, 0, 0}) > 0.99);
  FormFactorOptions o;
  o.order = 2;
  o.tolerance = 1e-6;
  o.absolute_tolerance = 1e-7;
  int last = 0;
  for (const Poly* S : {&opposite, &side, &near}) {
    const auto in = bound_inputs(R, *S);
    const auto b = solver::detail::choose_bounded(in.A, in.sep, S->area, R.area, 0.0, o);
    BOOST_TEST_INFO_SCOPE("shooter " << S->id << " q " << b.q1 << "x" << b.q2 << " bound " << b.bound);
    BOOST_TEST(b.q1 > 0);
    BOOST_TEST(b.bound <= 1e-7);
    BOOST_TEST(b.q1 * b.q2 >= last);
    last = b.q1 * b.q2;
    if (S != &near) BOOST_TEST(b.q1 * b.q2 <= 9);
    const double err = std::fabs(rule_value(R, *S, in.A, b.q1, b.q2) - reference(R, *S));
    BOOST_TEST(err <= b.bound);
  }
  BOOST_TEST(solver::detail::choose_bounded(bound_inputs(R, opposite).A, bound_inputs(R, opposite).sep, opposite.area, R.area,
                                    0.0, o).q1 <= 2);
}

/// The five-point rule on R (centre c, the quad's own corners), through the public point kernel.
double five_point_value(const Poly& R, const Poly& S, const solver::detail::AffineCell& A) {
  const auto rc = corners(R);
  using solver::detail::five_centre_weight;
  using solver::detail::five_corner_weight;
  double I = five_centre_weight(A.jac) * point_to_polygon_unclipped(A.c, R.n, S.view());
  for (const auto& x : rc) I += five_corner_weight(A.jac) * point_to_polygon_unclipped(x, R.n, S.view());
  return I / R.area;
}

BOOST_AUTO_TEST_CASE(five_point_rule_integrates_cubics_exactly) {
  // The matrix's weights (five_centre_weight, five_corner_weight) on random parallelograms:
  // every monomial of degree <= 3 in (x, y, z) integrates exactly (the 2 × 2 Gauss rule as the
  // reference, exact to degree 3 in each of u, v), and x²y² on an axis-aligned square does not
  // (the rule gives 4/3 h⁴·jac for the exact 4/9 h⁴·jac: the mixed term of the bound is real).
  using solver::detail::five_centre_weight;
  using solver::detail::five_corner_weight;
  std::mt19937_64 g(5);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int n = 0; n < 50; ++n) {
    const Vec3 c{u(g), u(g), u(g)}, e1{u(g), u(g), u(g)}, e2{u(g), u(g), u(g)};
    const Vec3 C[4] = {c - e1 - e2, c + e1 - e2, c + e1 + e2, c - e1 + e2};
    const auto A = solver::detail::affine_cell(C, 4);
    BOOST_REQUIRE(A.ok);
    std::vector<Vec3> gp;
    std::vector<double> gw;
    solver::detail::affine_rule(A, 2, 2, gp, gw);
    for (int a = 0; a <= 3; ++a)
      for (int b = 0; a + b <= 3; ++b)
        for (int d = 0; a + b + d <= 3; ++d) {
          auto f = [&](const Vec3& x) { return std::pow(x.x, a) * std::pow(x.y, b) * std::pow(x.z, d); };
          double exact = 0, five = five_centre_weight(A.jac) * f(A.c), scale = 0;
          for (std::size_t k = 0; k < gp.size(); ++k) { exact += gw[k] * f(gp[k]); scale += gw[k] * std::fabs(f(gp[k])); }
          for (const auto& x : C) five += five_corner_weight(A.jac) * f(x);
          BOOST_TEST_INFO_SCOPE("n " << n << " monomial " << a << b << d);
          BOOST_TEST(std::fabs(five - exact) <= 1e-13 * (scale + 4 * A.jac));
        }
  }
  const double h = 0.25;
  const Vec3 C[4] = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}};
  const auto A = solver::detail::affine_cell(C, 4);
  double five = 0;
  for (const auto& x : C) five += five_corner_weight(A.jac) * x.x * x.x * x.y * x.y;  // the centre gives 0
  BOOST_TEST(std::fabs(five - 4.0 / 3.0 * std::pow(h, 4) * A.jac) <= 1e-15);
  BOOST_TEST(std::fabs(five - 4.0 / 9.0 * std::pow(h, 4) * A.jac) > 1e-4);
}

BOOST_AUTO_TEST_CASE(five_point_bound_holds_on_random_pairs) {
  // 1500 random pairs (parallelogram receiver, parallelogram or triangle shooter, touching to
  // far; every third receiver elongated to aspect 10-200, where a review found the bound
  // tightest): |F_5 − F_ref| <= five_point_bound wherever it is finite, and it is not vacuous.
  std::mt19937_64 g(20261218);
  int finite = 0, pairs = 0;
  Tightness t;
  for (int n = 0; n < 1500; ++n) {
    const auto [R, S] = random_pair(g, n % 3 == 0);
    const auto in = bound_inputs(R, S);
    BOOST_REQUIRE(in.A.ok);
    ++pairs;
    const double bound = solver::detail::five_point_bound(in.A, in.sep, S.area, R.area);
    if (!std::isfinite(bound)) continue;
    ++finite;
    const double Fref = reference(R, S);
    const double err = std::fabs(five_point_value(R, S, in.A) - Fref);
    BOOST_TEST_INFO_SCOPE("pair " << n << " F " << Fref << " dist " << in.sep.dist << " err " << err << " bound " << bound);
    BOOST_TEST(err <= bound + 1e-14 * Fref + 1e-16);
    t.add(err, bound, Fref);
  }
  BOOST_TEST_MESSAGE("five-point bound finite on " << finite << " of " << pairs << " pairs; largest error/bound "
                                                   << t.worst << "; " << t.tight << " within 1000x of it");
  BOOST_TEST(finite >= 1000);
  BOOST_TEST(t.tight > 0);
}

BOOST_AUTO_TEST_CASE(row_error_sums_never_clamp_down) {
  // The fixed-point row sums of estimates: a term above 2^13 or NaN makes the total +inf (it was
  // clamped to 8192 before, which under-reported); ordinary terms round up; negatives add 0.
  using solver::detail::fixed_point_up;
  using solver::detail::from_fixed_point_up;
  BOOST_TEST(from_fixed_point_up(fixed_point_up(1e-7) + fixed_point_up(2e-7)) >= 3e-7);
  BOOST_TEST(from_fixed_point_up(fixed_point_up(1e-7) + fixed_point_up(2e-7)) <= 3e-7 * (1 + 1e-15) + 0x1p-49);  // a unit each
  BOOST_TEST(from_fixed_point_up(fixed_point_up(-1.0)) == 0.0);
  BOOST_TEST(from_fixed_point_up(fixed_point_up(8192.0)) == 8192.0 * (1 + 2 * solver::detail::kUnitRoundoff));
  BOOST_TEST(std::isinf(from_fixed_point_up(fixed_point_up(1e-7) + fixed_point_up(1e4))));
  BOOST_TEST(std::isinf(from_fixed_point_up(fixed_point_up(std::nan("")))));
  BOOST_TEST(std::isinf(from_fixed_point_up(fixed_point_up(std::numeric_limits<double>::infinity()))));
}

BOOST_AUTO_TEST_SUITE_END()
