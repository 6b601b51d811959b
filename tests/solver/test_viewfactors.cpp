// Area-to-area form factors, the accuracy ladder and view-factor matrices (issue 3). Golden
// values come from the catalog formulas (Howell C-11, C-14), evaluated here in long double.
// Part of the test_solver module (BOOST_TEST_MODULE is defined in test_solver.cpp).
#include <cellrad/testing/scene.h>
#include <cellrad/testing/catalog.h>

#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/area_form_factor.h>
#include <cellrad/solver/form_factor.h>
#include <cellrad/solver/visibility.h>
#include <cellrad/solver/tolerances.h>
#include <cellrad/solver/view_factor_stats.h>

#include <tbb/global_control.h>

#include <cmath>
#include <cstring>
#include <sstream>
#include <numbers>
#include <random>

using namespace cellrad;
using namespace cellrad::solver;
using cellrad::testing::data;
using cellrad::testing::write_file;

namespace {

using cellrad::testing::catalog_parallel;
using cellrad::testing::catalog_perpendicular;
using cellrad::testing::ld;
using cellrad::testing::piL;
using cellrad::testing::Poly;

/// a×b at z = 0 facing +z, and a×b at z = c facing −z, directly opposed.
std::pair<Poly, Poly> parallel_pair(double a, double b, double c) {
  return {Poly{{0, 0, 0}, {a, 0, 0}, {a, b, 0}, {0, b, 0}}, Poly({{0, 0, c}, {0, b, c}, {a, b, c}, {a, 0, c}}, 1)};
}

/// Receiver l×w in z = 0 (y in [0, w]) facing +z; shooter l×h in y = 0 (z in [0, h]) facing +y.
std::pair<Poly, Poly> perpendicular_pair(double l, double w, double h) {
  return {Poly{{0, 0, 0}, {l, 0, 0}, {l, w, 0}, {0, w, 0}}, Poly({{0, 0, 0}, {0, 0, h}, {l, 0, h}, {l, 0, 0}}, 1)};
}

PairFormFactor ff(const Poly& r, const Poly& s, int Q, double eps) {
  FormFactorOptions o;
  o.order = Q;
  o.tolerance = eps;
  return area_form_factor(r.ref(), s.ref(), o);
}

struct Golden {
  const char* name;
  std::pair<Poly, Poly> pair;
  double F;
};

std::vector<Golden> golden_cases() {
  std::vector<Golden> g;
  for (auto [a, b, c] : {std::array<double, 3>{1, 1, 1}, {2, 1, 0.5}, {0.3, 3, 1}})
    g.push_back({"parallel", parallel_pair(a, b, c), catalog_parallel(a, b, c)});
  for (auto [l, w, h] : {std::array<double, 3>{1, 1, 1}, {1, 2, 0.5}, {2, 0.4, 1.5}})
    g.push_back({"perpendicular", perpendicular_pair(l, w, h), catalog_perpendicular(l, w, h)});
  return g;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(viewfactors)

BOOST_AUTO_TEST_CASE(catalog_formulas_give_the_textbook_values) {
  BOOST_TEST(std::fabs(catalog_parallel(1, 1, 1) - 0.1998249) < 5e-8);
  BOOST_TEST(std::fabs(catalog_perpendicular(1, 1, 1) - 0.2000438) < 5e-8);
}

BOOST_AUTO_TEST_CASE(receiver_rules_are_exact_for_polynomials) {
  // Unit square and the reference triangle: ∫ x^a y^b exactly up to degree 2Q − 2 (Q = 1: 1).
  const Poly sq{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  const Poly tri{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  auto fact = [](int n) { double f = 1; for (int k = 2; k <= n; ++k) f *= k; return f; };
  for (int Q = 1; Q <= 8; ++Q) {
    const int deg = Q == 1 ? 1 : 2 * Q - 2;
    for (const Poly* p : {&sq, &tri}) {
      const auto r = receiver_rule(p->view(), Q);
      const bool is_sq = p == &sq;
      BOOST_TEST(r.points.size() == (Q == 1 ? 1u : static_cast<std::size_t>((is_sq ? 1 : 3) * Q * Q)));
      for (int a = 0; a <= deg; ++a)
        for (int b = 0; a + b <= deg; ++b) {
          double s = 0;
          for (std::size_t q = 0; q < r.points.size(); ++q)
            s += r.weights[q] * std::pow(r.points[q].x, a) * std::pow(r.points[q].y, b);
          const double exact = is_sq ? 1.0 / ((a + 1) * (b + 1)) : fact(a) * fact(b) / fact(a + b + 2);
          BOOST_TEST_INFO_SCOPE("Q=" << Q << (is_sq ? " square" : " triangle") << " x^" << a << " y^" << b);
          BOOST_TEST(std::fabs(s - exact) <= 1e-14);
        }
    }
  }
  // A trapezoid (not a parallelogram) and a hexagon (fan): weights sum to the area, the
  // first moments give the area centroid; Q = 1 is that centroid.
  const Poly trap{{0, 0, 0}, {2, 0, 0}, {1.5, 1, 0}, {0.5, 1, 0}};
  std::vector<Vec3> hex;
  for (int k = 0; k < 6; ++k) hex.push_back({std::cos(k * std::numbers::pi / 3), std::sin(k * std::numbers::pi / 3), 0.3});
  const Poly hx(hex, 0);
  for (const Poly* p : {&trap, &hx})
    for (int Q : {1, 2, 5}) {
      const auto r = receiver_rule(p->view(), Q);
      double A = 0, mx = 0;
      for (std::size_t q = 0; q < r.points.size(); ++q) { A += r.weights[q]; mx += r.weights[q] * r.points[q].x; }
      BOOST_TEST(std::fabs(A - p->area) <= 1e-14);
      const double cx = p == &trap ? 1.0 : 0.0;  // both symmetric about their centre line
      BOOST_TEST(std::fabs(mx / A - cx) <= 1e-14);
    }
}

BOOST_AUTO_TEST_CASE(vector_kernel_matches_the_scalar_kernel) {
  // Random unclipped configurations: convex polygons facing the point, every corner strictly in
  // front of its tangent plane (where the two kernels are the same function).
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1), h(0.01, 2);
  double worst = 0;
  int tested = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const double z = h(rng);
    const int m = 3 + trial % 10;
    std::vector<Vec3> pts;
    const double r = 0.05 + 2 * (u(rng) + 1), cx = u(rng), cy = u(rng);
    for (int k = 0; k < m; ++k) {
      const double t = 2 * std::numbers::pi * k / m;
      pts.push_back({cx + r * std::cos(t), cy - r * std::sin(t), z});
    }
    const Poly P(pts, 0);
    const Vec3 n = normalize(Vec3{0.5 * u(rng), 0.5 * u(rng), 1});
    const Vec3 p{u(rng) * 0.5, u(rng) * 0.5, -0.5 * z};
    bool front = true;
    for (const auto& v : pts) front = front && dot(n, v - p) > 0;
    if (!front) continue;
    ++tested;
    const double Fs = point_to_polygon(p, n, P.view()), Fv = point_to_polygon_unclipped(p, n, P.view());
    worst = std::max(worst, std::fabs(Fs - Fv));
  }
  BOOST_TEST(tested > 1000);
  BOOST_TEST_MESSAGE("vector vs scalar kernel, worst difference " << worst);
  BOOST_TEST(worst <= 1e-14);
  // Every term's γ in (0, π) exercises the atan2 folding: a polygon surrounding the point's axis.
  const Poly big{{-3, -3, 0.01}, {-3, 3, 0.01}, {3, 3, 0.01}, {3, -3, 0.01}};
  BOOST_TEST(std::fabs(point_to_polygon({0.2, -0.1, 0}, {0, 0, 1}, big.view()) -
                       point_to_polygon_unclipped({0.2, -0.1, 0}, {0, 0, 1}, big.view())) <= 1e-15);
}

BOOST_AUTO_TEST_CASE(point_kernel_is_stable_on_hard_configurations) {
  // Near an edge line, in a rotated frame (no axis-aligned exact zeros): finite, in [0, 1], and
  // continuous across the line to the order of the distance.
  const double ang = 0.7;
  auto rot = [&](Vec3 v) { return Vec3{std::cos(ang) * v.x - std::sin(ang) * v.y, std::sin(ang) * v.x + std::cos(ang) * v.y, v.z}; };
  const Poly wall({rot({1, 0, 0}), rot({1, 0, 1}), rot({1, 1, 1}), rot({1, 1, 0})}, 0);
  const Vec3 n{0, 0, 1};
  for (double d : {1e-3, 1e-6, 1e-9, 1e-12, 1e-15, 0.0}) {
    for (double s : {-1.0, 1.0}) {
      // beside the edge line, on the segment's extension, and under the segment
      for (double y : {0.5, 1.5, -0.2}) {
        const double F = point_to_polygon(rot({1 - s * d, y, 0}), n, wall.view());
        BOOST_TEST_INFO_SCOPE("d=" << d << " side=" << s << " y=" << y);
        BOOST_TEST((std::isfinite(F) && F >= 0 && F <= 0.5 + 1e-12));
      }
    }
  }
  // Approaching the foot of the wall from the floor: F rises to 1/2, never above.
  double prev = 0;
  for (double d : {1e-2, 1e-4, 1e-6, 1e-8, 1e-10}) {
    const double F = point_to_polygon(rot({1 - d, 0.5, 0}), n, wall.view());
    BOOST_TEST((F > prev && F <= 0.5));
    prev = F;
  }
  BOOST_TEST(std::fabs(prev - 0.5) < 1e-8);

  // Almost in the polygon's plane: a point h below the centre of a unit square facing it sees
  // F = 4·F_corner(0.5, 0.5, h) -> 1 as h -> 0, never above 1.
  const Poly sq{{-0.5, -0.5, 0}, {-0.5, 0.5, 0}, {0.5, 0.5, 0}, {0.5, -0.5, 0}};
  for (double hh : {1e-3, 1e-6, 1e-9, 1e-12, 1e-15}) {
    const ld X = 0.5L / hh, sx = std::sqrt(1 + X * X);
    const double exact = static_cast<double>(4 * (2 * X / sx * std::atan(X / sx)) / (2 * piL));
    const double F = point_to_polygon({0.1, 0.2, -hh}, {0, 0, 1}, sq.view());
    const double Fc = point_to_polygon({0, 0, -hh}, {0, 0, 1}, sq.view());
    BOOST_TEST_INFO_SCOPE("h=" << hh);
    BOOST_TEST((std::isfinite(F) && F <= 1.0 && F > 1 - 1e-2));
    BOOST_TEST(std::fabs(Fc - exact) <= 1e-13);
  }
  // Sideways, almost in the plane: F ~ h, finite and tiny, not noise of order 1.
  const double Fside = point_to_polygon({1, 0, -1e-12}, normalize(Vec3{-1, 0, 1e-9}), sq.view());
  BOOST_TEST((std::isfinite(Fside) && Fside >= 0 && Fside < 1e-8));

  // Many vertices: a regular 2000-gon of radius r at height h above the point on its axis
  // approaches the disc, F = r²/(r² + h²), from below by the inscribed polygon's deficit.
  const double r = 0.7, hz = 0.4;
  std::vector<Vec3> ring;
  const int N = 2000;
  for (int k = 0; k < N; ++k) ring.push_back({r * std::cos(2 * std::numbers::pi * k / N), -r * std::sin(2 * std::numbers::pi * k / N), hz});
  const Poly disc(ring, 0);
  const double Fd = point_to_polygon({0, 0, 0}, {0, 0, 1}, disc.view());
  const double exact = r * r / (r * r + hz * hz);
  BOOST_TEST_MESSAGE("2000-gon vs disc: " << Fd - exact);
  BOOST_TEST((Fd < exact && exact - Fd < 1e-5));
  BOOST_TEST(std::fabs(point_to_polygon_unclipped({0, 0, 0}, {0, 0, 1}, disc.view()) - Fd) <= 1e-14);
}

BOOST_AUTO_TEST_CASE(golden_pairs_within_1e_6_at_tolerance_1e_8) {
  for (const auto& g : golden_cases()) {
    const auto r = ff(g.pair.first, g.pair.second, 2, 1e-8);
    const double err = std::fabs(r.F - g.F);
    BOOST_TEST_MESSAGE(g.name << " F=" << r.F << " golden=" << g.F << " err=" << err << " estimate="
                              << r.error_estimate << " depth=" << r.method.depth << " evals=" << r.method.evaluations);
    BOOST_TEST_INFO_SCOPE(g.name << " golden " << g.F);
    BOOST_TEST(err <= 1e-6);
    BOOST_TEST(r.method.converged);
    BOOST_TEST(r.error_estimate >= err);
  }
}

BOOST_AUTO_TEST_CASE(error_falls_as_the_order_rises) {
  for (const auto& g : golden_cases()) {
    double prev = 1;
    for (int Q : {1, 2, 4, 8}) {
      const auto r = ff(g.pair.first, g.pair.second, Q, 0);
      const double err = std::fabs(r.F - g.F);
      BOOST_TEST_MESSAGE(g.name << " Q=" << Q << " err=" << err);
      BOOST_TEST_INFO_SCOPE(g.name << " Q=" << Q);
      BOOST_TEST(err < prev);
      BOOST_TEST(std::isnan(r.error_estimate));  // fixed order: not estimated
      prev = err;
    }
  }
}

BOOST_AUTO_TEST_CASE(error_estimate_bounds_the_true_error_over_the_ladder) {
  // Every golden pair, every order and tolerance of the ladder (Q = 1 is second order only, so it
  // stops at 1e-4): the estimate is never below the true error, and a converged pair's estimate
  // meets the tolerance it was asked for.
  for (const auto& g : golden_cases())
    for (int Q : {1, 2, 3, 4})
      for (double eps : {1e-2, 1e-4, 1e-6, 1e-8, 1e-10}) {
        if (Q == 1 && eps < 1e-4) continue;
        const auto r = ff(g.pair.first, g.pair.second, Q, eps);
        const double err = std::fabs(r.F - g.F);
        BOOST_TEST_INFO_SCOPE(g.name << " golden " << g.F << " Q=" << Q << " EPS=" << eps << " F=" << r.F);
        BOOST_TEST(r.error_estimate >= err);
        BOOST_TEST(r.method.converged);
        // the estimate adds the kernel's rounding bound to the tolerance the quadrature met
        BOOST_TEST(r.error_estimate <= std::max(eps * r.F, tol::kAreaFFAbsFloor) + 1e-13);
      }
}

BOOST_AUTO_TEST_CASE(far_pairs_take_a_lower_order_and_the_estimate_still_bounds_the_error) {
  // Small squares 1 apart (the ladder's far pairs): the rule over the whole receiver at the order
  // the separation predicts, against the next order. Over orders, relative and absolute
  // tolerances, the estimate is never below the true error and meets the tolerance; most pairs
  // are settled on the ladder (depth 0, no subdivision), and an absolute tolerance above EPS·F
  // lets a pair stop with fewer kernel evaluations than the relative one alone.
  int ladder = 0, cases = 0;
  for (double a : {0.05, 0.1, 0.2})
    for (int Q : {2, 3, 4})
      for (double eps : {1e-3, 1e-4, 1e-6, 1e-8})
        for (double abs_tol : {0.0, 1e-7, 1e-9}) {
          const auto [R, S] = parallel_pair(a, a, 1);
          const double golden = catalog_parallel(a, a, 1);
          FormFactorOptions o;
          o.order = Q;
          o.tolerance = eps;
          o.absolute_tolerance = abs_tol;
          const auto r = area_form_factor(R.ref(), S.ref(), o);
          const double err = std::fabs(r.F - golden);
          BOOST_TEST_INFO_SCOPE("a=" << a << " Q=" << Q << " EPS=" << eps << " abs=" << abs_tol << " F=" << r.F
                                     << " order " << r.method.order << " evals " << r.method.evaluations);
          BOOST_TEST(r.error_estimate >= err);
          BOOST_TEST(r.method.converged);
          BOOST_TEST(r.error_estimate <= std::max({eps * r.F, abs_tol, tol::kAreaFFAbsFloor}) + 1e-13);
          ladder += r.method.depth == 0;
          ++cases;
          if (abs_tol > 0) {
            o.absolute_tolerance = 0;
            const auto rel = area_form_factor(R.ref(), S.ref(), o);
            BOOST_TEST(r.method.evaluations <= rel.method.evaluations);
            if (a == 0.05 && Q == 3 && eps == 1e-8 && abs_tol == 1e-7)  // order 2 against 3, not 3 against 4
              BOOST_TEST(r.method.evaluations < rel.method.evaluations);
          }
        }
  BOOST_TEST_MESSAGE(ladder << " of " << cases << " far pairs settled on the ladder");
  BOOST_TEST(2 * ladder > cases);
}

BOOST_AUTO_TEST_SUITE_END()

// ---------------------------------------------------------------------------------------------
namespace {

/// A wedge: two rectangles sharing the edge x ∈ [0, l] on the x axis, the second rotated about
/// it by `deg` degrees out of the first's plane; both fronts face into the wedge.
std::pair<Poly, Poly> wedge(double l, double w, double h, double deg) {
  const double a = deg * std::numbers::pi / 180;
  const Vec3 d{0, std::cos(a), std::sin(a)};  // the second plate's direction away from the edge
  return {Poly{{0, 0, 0}, {l, 0, 0}, {l, w, 0}, {0, w, 0}},
          Poly({{0, 0, 0}, d * h, Vec3{l, 0, 0} + d * h, {l, 0, 0}}, 1)};
}

pipeline::PreparedScene prepare_obj(const std::string& name, const std::string& obj, double L = 0) {
  const auto path = write_file(name, obj);
  auto p = pipeline::prepare(path, {.patch_size = L, .partitions = 1, .grid = "", .require_emitter = false});
  BOOST_REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().to_string()));
  return std::move(p.value());
}

std::vector<std::uint32_t> by_face(const partition::FrozenScene& s) {
  return {s.source_face.begin(), s.source_face.end()};
}

ViewFactorMatrix matrix(const partition::FrozenScene& s, std::size_t rows, ViewFactorOptions o) {
  const auto rows_of = by_face(s);
  auto m = view_factor_matrix(s, rows_of, rows, o);
  BOOST_REQUIRE_MESSAGE(m.ok(), (m.ok() ? std::string() : m.error().to_string()));
  return std::move(m.value());
}

// Two unit squares 1 apart with an opaque 0.5 × 0.5 square half way, off-centre.
const char* kObstructed =
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
    "v 0 0 1\nv 0 1 1\nv 1 1 1\nv 1 0 1\n"
    "v 0.1 0.1 0.5\nv 0.1 0.6 0.5\nv 0.6 0.6 0.5\nv 0.6 0.1 0.5\n"
    "f 1 2 3 4\nf 5 6 7 8\nf 9 10 11 12\n";

}  // namespace

BOOST_AUTO_TEST_SUITE(viewfactors)

BOOST_AUTO_TEST_CASE(shared_edge_pairs_converge_monotonically_over_the_ladder) {
  // Perpendicular squares (catalog), and wedges of 30°, 60°, 120° and 170° whose reference is the
  // ladder's own limit (EPS 1e-12, order 3).
  struct Case { std::pair<Poly, Poly> p; double ref; const char* name; };
  std::vector<Case> cases;
  cases.push_back({perpendicular_pair(1, 1, 1), catalog_perpendicular(1, 1, 1), "90° (catalog)"});
  for (double deg : {30.0, 60.0, 120.0, 170.0}) {
    auto p = wedge(1, 0.7, 1.3, deg);
    const double ref = ff(p.first, p.second, 3, 1e-12).F;
    cases.push_back({std::move(p), ref, "wedge"});
  }
  // Converging monotonically (order 3): the guaranteed bound (the error estimate) shrinks at every step
  // of the ladder and always covers the true error, so the error's envelope shrinks with it.
  auto ladder = [](const Poly& a, const Poly& b, double ref, const std::string& name) {
    double prev_est = 1;
    std::vector<double> errs;
    for (double eps : {1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10}) {
      const auto r = ff(a, b, 3, eps);
      const double err = std::fabs(r.F - ref);
      BOOST_TEST_INFO_SCOPE(name << " EPS=" << eps << " F=" << r.F << " ref=" << ref << " err=" << err << " est="
                                 << r.error_estimate << " depth=" << r.method.depth << " evals=" << r.method.evaluations);
      BOOST_TEST((std::isfinite(r.F) && r.F > 0 && r.F <= 1));
      BOOST_TEST(r.method.converged);
      BOOST_TEST(r.error_estimate >= err);
      BOOST_TEST(r.error_estimate <= prev_est);
      BOOST_TEST(err <= eps * ref);
      prev_est = r.error_estimate;
      errs.push_back(err);
    }
    BOOST_TEST(errs.back() <= 1e-4 * errs.front() + 1e-13);
  };
  for (const auto& c : cases) ladder(c.p.first, c.p.second, c.ref, c.name);
  // Triangles sharing an edge, folded at 90°.
  const Poly t1{{0, 0, 0}, {1, 0, 0}, {0.3, 0.8, 0}}, t2({{0, 0, 0}, {0.6, 0, 0.9}, {1, 0, 0}}, 1);
  ladder(t1, t2, ff(t1, t2, 3, 1e-12).F, "triangles");
}

BOOST_AUTO_TEST_CASE(squares_1e_6_apart_see_each_other_almost_entirely) {
  const auto [r, s] = parallel_pair(1, 1, 1e-6);
  const double golden = catalog_parallel(1, 1, 1e-6);  // 1 − O(gap): ~ 1 − 2.5e-6
  BOOST_TEST(golden < 1.0);
  for (int Q : {1, 2, 4, 8}) {
    const auto f = ff(r, s, Q, 0);
    BOOST_TEST_INFO_SCOPE("fixed Q=" << Q << " F=" << f.F);
    BOOST_TEST((f.F <= 1.0 && std::fabs(f.F - 1) <= 1e-4));
  }
  for (double eps : {1e-4, 1e-6, 1e-8}) {
    const auto f = ff(r, s, 2, eps);
    BOOST_TEST_MESSAGE("gap 1e-6, EPS=" << eps << ": F=" << f.F << " golden " << golden << " est "
                                        << f.error_estimate << " evals " << f.method.evaluations);
    BOOST_TEST((f.F <= 1.0 && std::fabs(f.F - 1) <= 1e-4));
    BOOST_TEST(f.error_estimate >= std::fabs(f.F - golden));
  }
}

BOOST_AUTO_TEST_CASE(closed_unit_cube_rows_sum_to_one) {
  const auto p = prepare_obj("vf_cube.obj",
                             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                             "f 1 2 3 4\nf 5 8 7 6\nf 1 5 6 2\nf 4 3 7 8\nf 1 4 8 5\nf 2 6 7 3\n");
  BOOST_TEST(is_enclosure(p.scene));
  ViewFactorOptions o;
  o.pair.order = 2;
  o.pair.tolerance = 1e-8;
  o.pair_methods = true;  // every entry's estimate
  auto m = matrix(p.scene, 6, o);
  const double Fopp = catalog_parallel(1, 1, 1), Fadj = catalog_perpendicular(1, 1, 1);
  // The per-row sums and maxima (kept without pair_methods too) are those of the entries' estimates,
  // the sums rounded up.
  o.pair_methods = false;
  const auto rows_only = matrix(p.scene, 6, o);
  BOOST_TEST(rows_only.error.empty());
  BOOST_TEST((rows_only.exchange == m.exchange));
  for (std::size_t I = 0; I < 6; ++I) {
    double sum = 0, mx = 0;
    for (std::size_t J = 0; J < 6; ++J) {
      sum += m.F_error(I, J);
      mx = std::max(mx, m.F_error(I, J));
    }
    BOOST_TEST(rows_only.row_error_sum[I] >= sum);
    BOOST_TEST(rows_only.row_error_sum[I] <= sum * (1 + 1e-12) + 6e-15);
    BOOST_TEST(rows_only.row_error_max[I] >= mx);  // F units by 1/A rounded up: a few ulps above
    BOOST_TEST(rows_only.row_error_max[I] <= mx * (1 + 1e-15));
  }
  for (std::size_t I = 0; I < 6; ++I) {
    double sum = 0;
    for (std::size_t J = 0; J < 6; ++J) {
      sum += m.F(I, J);
      const bool opposite = (I / 2 == J / 2);  // faces come in opposite pairs in this file
      BOOST_TEST_INFO_SCOPE("F(" << I << "," << J << ")");
      if (I == J) BOOST_TEST(m.F(I, J) == 0.0);
      else BOOST_TEST(std::fabs(m.F(I, J) - (opposite ? Fopp : Fadj)) <= 1e-6);
      BOOST_TEST(std::fabs(m.area[I] * m.F(I, J) - m.area[J] * m.F(J, I)) <= 1e-9);
      if (I != J) BOOST_TEST(m.F_error(I, J) >= std::fabs(m.F(I, J) - (opposite ? Fopp : Fadj)));
    }
    BOOST_TEST(std::fabs(sum - 1) <= 1e-6);
  }
  // The patch matrix at the centroid rule: every row sums to 1 to rounding (the point kernel
  // closes exactly from any point of a closed enclosure), whatever the subdivision.
  const auto fine = prepare_obj("vf_cube_fine.obj",
                                "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                                "f 1 2 3 4\nf 5 8 7 6\nf 1 5 6 2\nf 4 3 7 8\nf 1 4 8 5\nf 2 6 7 3\n", 0.2);
  std::vector<std::uint32_t> self(fine.scene.size());
  for (std::size_t k = 0; k < self.size(); ++k) self[k] = static_cast<std::uint32_t>(k);
  auto q1 = view_factor_matrix(fine.scene, self, self.size(), {});
  BOOST_REQUIRE(q1.ok());
  for (std::size_t I = 0; I < self.size(); ++I) {
    double sum = 0;
    for (std::size_t J = 0; J < self.size(); ++J) sum += q1->F(I, J);
    BOOST_TEST(std::fabs(sum - 1) <= 1e-13);
  }
  // --enforce-closure on the adaptive 6x6: reciprocity and closure both to rounding.
  const auto adj = enforce_closure(m);
  BOOST_TEST(adj.converged);
  BOOST_TEST(adj.max_abs_change <= 1e-7);
  for (std::size_t I = 0; I < 6; ++I) {
    double sum = 0;
    for (std::size_t J = 0; J < 6; ++J) {
      sum += m.F(I, J);
      BOOST_TEST(std::fabs(m.area[I] * m.F(I, J) - m.area[J] * m.F(J, I)) <= 1e-16);
    }
    BOOST_TEST(std::fabs(sum - 1) <= 1e-14);
  }
}

BOOST_AUTO_TEST_CASE(enclosure_detection) {
  const std::string cube = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n";
  BOOST_TEST(is_enclosure(prepare_obj("enc_a.obj", cube + "f 1 2 3 4\nf 5 8 7 6\nf 1 5 6 2\nf 4 3 7 8\nf 1 4 8 5\nf 2 6 7 3\n").scene));
  // One face missing: open.
  BOOST_TEST(!is_enclosure(prepare_obj("enc_b.obj", cube + "f 1 2 3 4\nf 5 8 7 6\nf 1 5 6 2\nf 4 3 7 8\nf 1 4 8 5\n").scene));
  // Closed but facing outwards (a solid seen from outside): not an enclosure.
  BOOST_TEST(!is_enclosure(prepare_obj("enc_c.obj", cube + "f 4 3 2 1\nf 6 7 8 5\nf 2 6 5 1\nf 8 7 3 4\nf 5 8 4 1\nf 3 7 6 2\n").scene));
  // The floor split in two halves (T-junctions at the walls' bottom edges), separate vertices
  // per face: still closed.
  BOOST_TEST(is_enclosure(prepare_obj("enc_d.obj", cube + "v 0.5 0 0\nv 0.5 1 0\n"
                                                   "f 1 9 10 4\nf 9 2 3 10\nf 5 8 7 6\nf 1 5 6 2\nf 4 3 7 8\nf 1 4 8 5\nf 2 6 7 3\n").scene));
  // Two squares facing each other: open.
  BOOST_TEST(!is_enclosure(prepare_obj("enc_e.obj", kObstructed).scene));
}

BOOST_AUTO_TEST_CASE(obstructed_pair_agrees_with_seeded_monte_carlo) {
  // Brute force: x uniform on the bottom square, y on the top one, F = E[cos cos/(π r²) V] A_top,
  // V = 1 unless the segment crosses the occluder at z = 0.5.
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> u(0, 1);
  const std::size_t n = 1'000'000;
  double sum = 0, sum2 = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const Vec3 x{u(rng), u(rng), 0}, y{u(rng), u(rng), 1};
    const Vec3 d = y - x, mid = x + d * 0.5;
    const bool blocked = mid.x > 0.1 && mid.x < 0.6 && mid.y > 0.1 && mid.y < 0.6;
    const double r2 = dot(d, d), g = blocked ? 0.0 : d.z * d.z / (std::numbers::pi * r2 * r2);
    sum += g;
    sum2 += g * g;
  }
  const double mc = sum / n, se = std::sqrt((sum2 / n - mc * mc) / n);
  const auto p = prepare_obj("vf_obstructed.obj", kObstructed);
  ViewFactorOptions o;
  o.pair.order = 3;
  o.pair.tolerance = 1e-6;
  o.pair.vis_samples = 256;
  o.pair_methods = true;
  const auto m = matrix(p.scene, 3, o);
  const double F = m.F(0, 1);
  BOOST_TEST_MESSAGE("obstructed: F=" << F << " Monte Carlo " << mc << " ± " << se << " (diff " << (F - mc) / se
                                      << " SE), estimate " << m.F_error(0, 1) << ", rays " << m.stats.rays);
  BOOST_TEST(std::fabs(F - mc) <= 4 * se);
  BOOST_TEST(F < catalog_parallel(1, 1, 1) - 0.05);  // the occluder matters
  BOOST_TEST(m.rays[1 * 3 + 0] > 0u);                 // rays were cast for that pair
  BOOST_TEST(m.stats.possible_occluders >= 1u);
  // Reciprocity holds to the sampling noise (within the two reported estimates), the estimate
  // covers the difference to the Monte Carlo, and the pair's method is reported.
  BOOST_TEST(std::fabs(m.area[0] * m.F(0, 1) - m.area[1] * m.F(1, 0)) <= m.F_error(0, 1) + m.F_error(1, 0));
  BOOST_TEST(m.F_error(0, 1) + 4 * se >= std::fabs(F - mc));
  BOOST_TEST(m.depth[1 * 3 + 0] >= 1u);
  BOOST_TEST(m.order[1 * 3 + 0] == 3u);
  // Without rays (S = 0) the occluder is ignored: the unobstructed catalog value.
  o.pair.vis_samples = 0;
  BOOST_TEST(std::fabs(matrix(p.scene, 3, o).F(0, 1) - catalog_parallel(1, 1, 1)) <= 1e-5);
}

BOOST_AUTO_TEST_CASE(matrices_do_not_depend_on_thread_count) {
  const auto p = prepare_obj("vf_threads.obj", kObstructed, 0.25);
  std::vector<std::uint32_t> self(p.scene.size());
  for (std::size_t k = 0; k < self.size(); ++k) self[k] = static_cast<std::uint32_t>(k);
  for (double eps : {0.0, 1e-5, 1e-3}) {
    ViewFactorOptions o;
    o.pair.order = 3;
    o.pair.tolerance = eps;
    o.pair.absolute_tolerance = eps == 1e-3 ? 1e-6 : 0.0;  // the ladder's lower orders taken often
    o.pair.vis_samples = 9;
    for (bool per_entry : {false, true}) {  // pair_methods: every entry's estimate kept too
      o.pair_methods = per_entry;
      std::vector<MatrixBuffer> runs, errors;
      std::vector<std::vector<double>> row_sums, row_maxima;
      for (int t : {1, 2}) {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, t);
        auto m = view_factor_matrix(p.scene, self, self.size(), o);
        BOOST_REQUIRE(m.ok());
        runs.push_back(m->exchange);
        errors.push_back(m->error);
        row_sums.push_back(m->row_error_sum);
        row_maxima.push_back(m->row_error_max);
        BOOST_TEST(m->error.empty() == (!per_entry || eps == 0));
        BOOST_TEST(m->row_error_sum.empty() == (eps == 0));
      }
      BOOST_TEST((runs[0] == runs[1]));  // bitwise
      BOOST_TEST((errors[0] == errors[1]));
      BOOST_TEST((row_sums[0] == row_sums[1]));
      BOOST_TEST((row_maxima[0] == row_maxima[1]));
    }
  }
}


/// The unit cube with inward normals, each face split n × n (bench/run_view3d.sh's cube).
std::string split_cube(int n) {
  const int faces[6][3][3] = {{{0, 0, 0}, {0, 1, 0}, {1, 0, 0}}, {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}},
                              {{0, 0, 0}, {1, 0, 0}, {0, 0, 1}}, {{0, 1, 0}, {0, 0, 1}, {1, 0, 0}},
                              {{0, 0, 0}, {0, 0, 1}, {0, 1, 0}}, {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  std::ostringstream o;
  o.precision(17);
  int v = 0;
  for (const auto& f : faces)
    for (int a = 0; a < n; ++a)
      for (int b = 0; b < n; ++b) {
        for (const auto& [da, db] : {std::pair{0, 0}, {1, 0}, {1, 1}, {0, 1}}) {
          const double s = double(a + da) / n, t = double(b + db) / n;
          o << "v";
          for (int k = 0; k < 3; ++k) o << " " << f[0][k] + s * f[2][k] + t * f[1][k];
          o << "\n";
        }
        o << "f " << v + 1 << " " << v + 2 << " " << v + 3 << " " << v + 4 << "\n";
        v += 4;
      }
  return o.str();
}

/// Every entry of the sparse build bit for bit the dense build's (absent ones exactly 0), its
/// per-row estimates and counters the same.
void check_sparse_equals_dense(const partition::FrozenScene& s, std::span<const std::uint32_t> rows_of,
                               std::size_t rows, const ViewFactorOptions& o, const std::string& what) {
  auto d = view_factor_matrix(s, rows_of, rows, o);
  BOOST_REQUIRE(d.ok());
  for (int t : {1, 2}) {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, t);
    auto m = sparse_view_factor_matrix(s, rows_of, rows, o);
    BOOST_REQUIRE_MESSAGE(m.ok(), (m.ok() ? std::string() : m.error().to_string()));
    BOOST_TEST_CONTEXT(what << ", " << t << " thread(s)") {
      BOOST_TEST(m->symmetric == d->symmetric);
      BOOST_REQUIRE(m->row_start.size() == rows + 1);
      std::size_t mismatches = 0, nonzero = 0;
      for (std::size_t I = 0; I < rows; ++I) {
        std::size_t k = m->row_start[I];
        for (std::size_t J = 0; J < rows; ++J) {
          const double want = d->exchange[J * rows + I];
          nonzero += want != 0;
          const bool here = k < m->row_start[I + 1] && m->column[k] == J;
          const double got = here ? m->exchange[k++] : 0.0;
          mismatches += std::memcmp(&want, &got, sizeof got) != 0 && !(want == 0 && got == 0);
        }
        mismatches += k != m->row_start[I + 1];  // entries left over: unsorted or duplicated
      }
      BOOST_TEST(mismatches == 0u);
      BOOST_TEST(m->entries() == nonzero);
      BOOST_TEST(nonzero > 0u);
      BOOST_TEST((m->row_error_sum == d->row_error_sum));
      BOOST_TEST((m->row_error_max == d->row_error_max));
      BOOST_TEST(m->stats.evaluations == d->stats.evaluations);
      BOOST_TEST(m->stats.facing_pairs == d->stats.facing_pairs);
      const auto rs = row_stats(*m), rd = row_stats(*d);
      BOOST_TEST((rs.row_sum.size() == rd.row_sum.size()));
      for (std::size_t I = 0; I < rows; ++I) {
        BOOST_TEST(std::memcmp(&rs.row_sum[I], &rd.row_sum[I], sizeof(double)) == 0);
        BOOST_TEST(std::memcmp(&rs.reciprocity[I], &rd.reciprocity[I], sizeof(double)) == 0);
      }
      BOOST_TEST(rs.pairs_nonzero == rd.pairs_nonzero);
    }
  }
  // The estimate counts facing pairs: at least the entries, at most every pair.
  auto e = estimate_sparse_view_factors(s, rows_of, rows, o);
  BOOST_REQUIRE(e.ok());
  BOOST_TEST(e->entries <= double(rows) * double(rows));
  BOOST_TEST_MESSAGE(what << ": estimate " << e->entries << " entries, " << e->bytes << " bytes; stored "
                          << row_stats(*d).pairs_nonzero);
}

BOOST_AUTO_TEST_CASE(sparse_matrix_equals_the_dense_one_entry_by_entry) {
  const auto cube = prepare_obj("vf_sparse_cube.obj", split_cube(10));
  const auto self = by_face(cube.scene);
  ViewFactorOptions o;  // adaptive 1e-6: symmetric, 600 rows in several blocks
  check_sparse_equals_dense(cube.scene, self, self.size(), o, "cube 10 x 10 adaptive");
  o.pair.tolerance = 0;  // fixed order: not symmetric (columns transposed)
  o.pair.order = 2;
  check_sparse_equals_dense(cube.scene, self, self.size(), o, "cube 10 x 10 fixed order 2");
  // The obstructed plates: patches grouped into their faces' rows (not symmetric), and one row a
  // patch (symmetric); sampled and exact shadows.
  const auto plates = prepare_obj("vf_sparse_plates.obj", kObstructed, 0.25);
  std::vector<std::uint32_t> patch_rows(plates.scene.size());
  for (std::size_t k = 0; k < patch_rows.size(); ++k) patch_rows[k] = static_cast<std::uint32_t>(k);
  for (const bool exact : {false, true}) {
    ViewFactorOptions po;
    po.pair.vis_samples = 9;
    po.pair.exact_shadows = exact;
    const std::string how = exact ? "exact" : "sampled";
    check_sparse_equals_dense(plates.scene, by_face(plates.scene), 3, po, "plates by face, " + how);
    check_sparse_equals_dense(plates.scene, patch_rows, patch_rows.size(), po, "plates by patch, " + how);
  }
  // The estimate bounds the entries from above when every row is sampled (36 rows < 256).
  auto e = estimate_sparse_view_factors(plates.scene, patch_rows, patch_rows.size(), {});
  BOOST_REQUIRE(e.ok());
  BOOST_TEST(e->sampled == patch_rows.size());
  auto m = sparse_view_factor_matrix(plates.scene, patch_rows, patch_rows.size(), {});
  BOOST_REQUIRE(m.ok());
  BOOST_TEST(e->entries >= double(m->entries()));
  ViewFactorOptions bad;
  bad.pair_methods = true;
  BOOST_TEST(!sparse_view_factor_matrix(plates.scene, patch_rows, patch_rows.size(), bad).ok());
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(viewfactors)

BOOST_AUTO_TEST_CASE(matrix_entries_are_the_pair_form_factors) {
  // The matrix batches far pairs through precomputed rules; every entry must still be exactly
  // what area_form_factor gives for that pair (fixed and adaptive, occluded or not), except on the
  // matrix's own five-point rule (far_grid_pairs_take_the_five_point_rule_within_their_estimates),
  // which no pair of these 0.3 m patches meets the tolerances with. Adaptive
  // with rows of one patch: each pair integrated once with the higher row as receiver, the other
  // entry its mirror (bit for bit), so the matrix is exactly symmetric.
  const auto p = prepare_obj("vf_same.obj", kObstructed, 0.3);
  const auto& s = p.scene;
  std::vector<std::uint32_t> self(s.size());
  for (std::size_t k = 0; k < self.size(); ++k) self[k] = static_cast<std::uint32_t>(k);
  auto caster = RayCaster::build(s);
  BOOST_REQUIRE(caster.ok());
  for (double eps : {0.0, 1e-4, 1e-2}) {
    ViewFactorOptions o;
    o.pair.order = 2;
    o.pair.tolerance = eps;
    o.pair.absolute_tolerance = eps == 1e-2 ? 1e-4 : 0.0;  // far pairs at the ladder's order 1
    o.pair.vis_samples = 4;
    auto mm = view_factor_matrix(s, self, self.size(), o);
    BOOST_REQUIRE(mm.ok());
    BOOST_TEST(mm->symmetric == (eps > 0));  // mirrored: row_stats' reciprocity is 0 by construction
    FormFactorOptions fo = o.pair;
    fo.length_scale_m = s.diagonal;
    std::size_t checked = 0, shadowed = 0;
    for (std::size_t j = 0; j < s.size(); ++j)
      for (std::size_t i = 0; i < s.size(); ++i) {
        if (i == j) continue;
        auto ref = [&](std::size_t k) {
          const auto b = s.corner_offset[k];
          return PatchRef{{s.vx.data() + b, s.vy.data() + b, s.vz.data() + b, s.corners(k)}, s.normal(k), s.area[k],
                          static_cast<std::uint32_t>(k)};
        };
        const auto f0 = area_form_factor(ref(j), ref(i), fo);
        const auto f1 = area_form_factor(ref(j), ref(i), fo, {&*caster, tol::kRayOffsetRel * s.diagonal});
        BOOST_TEST_INFO_SCOPE("eps=" << eps << " j=" << j << " i=" << i);
        if (eps > 0) {  // adaptive: (i, j) the mirror of (j, i)
          BOOST_TEST(mm->exchange[i * s.size() + j] == mm->exchange[j * s.size() + i]);
          if (j < i) continue;
        }
        const double got = mm->exchange[i * s.size() + j] / s.area[j];
        BOOST_TEST((got == s.area[j] * f0.F / s.area[j] || got == s.area[j] * f1.F / s.area[j]));
        shadowed += got == s.area[j] * f1.F / s.area[j] && f1.F != f0.F;
        ++checked;
      }
    BOOST_TEST(checked > 50u);
    BOOST_TEST(shadowed > 0u);
  }
}

BOOST_AUTO_TEST_CASE(far_grid_pairs_take_the_five_point_rule_within_their_estimates) {
  // Two 0.5 m squares 1 m apart, 8 × 8 patches each, at an absolute 3e-7: the far pairs take the
  // five-point rule (the cells of a plate share their corners: fewer than 3 kernel evaluations a
  // pair, 2 × 2 Gauss takes 4), and every entry is within its estimate of an order-16 reference.
  const auto p = prepare_obj("vf_five.obj",
                             "v 0 0 0\nv 0.5 0 0\nv 0.5 0.5 0\nv 0 0.5 0\n"
                             "v 0 0 1\nv 0 0.5 1\nv 0.5 0.5 1\nv 0.5 0 1\nf 1 2 3 4\nf 5 6 7 8\n",
                             0.0625);
  const auto& s = p.scene;
  BOOST_REQUIRE(s.size() == 128u);
  std::vector<std::uint32_t> self(s.size());
  for (std::size_t k = 0; k < self.size(); ++k) self[k] = static_cast<std::uint32_t>(k);
  ViewFactorOptions o;
  o.pair.order = 3;
  o.pair.tolerance = 1e-6;
  o.pair.absolute_tolerance = 3e-7;
  o.pair_methods = true;
  auto m = view_factor_matrix(s, self, self.size(), o);
  BOOST_REQUIRE(m.ok());
  const std::uint64_t pairs = 64u * 64u;  // integrated once each (symmetric)
  BOOST_TEST(m->stats.facing_pairs == 2 * pairs);
  BOOST_TEST(m->stats.evaluations < 3 * pairs);
  FormFactorOptions ref;
  ref.order = kMaxFormFactorOrder;
  auto patch = [&](std::size_t k) {
    const auto b = s.corner_offset[k];
    return PatchRef{{s.vx.data() + b, s.vy.data() + b, s.vz.data() + b, s.corners(k)}, s.normal(k), s.area[k],
                    static_cast<std::uint32_t>(k)};
  };
  double worst = 0;
  for (std::size_t I = 0; I < s.size(); ++I)
    for (std::size_t J = 0; J < s.size(); ++J) {
      if ((I < 64) == (J < 64)) continue;
      const double F = area_form_factor(patch(I), patch(J), ref).F;
      BOOST_TEST_INFO_SCOPE("I " << I << " J " << J << " F " << F);
      BOOST_TEST(std::fabs(m->F(I, J) - F) <= m->F_error(I, J));
      BOOST_TEST(m->F_error(I, J) <= 3e-7 * (1 + 1e-12));
      worst = std::max(worst, std::fabs(m->F(I, J) - F) / m->F_error(I, J));
    }
  BOOST_TEST_MESSAGE("five-point plates: " << m->stats.evaluations << " evaluations for " << pairs
                                          << " pairs; largest error/estimate " << worst);
}

BOOST_AUTO_TEST_SUITE_END()

namespace {

/// Two unit squares 1 apart, each split n × n (lower facing up, upper facing down), and a
/// double-sided 0.5 × 0.5 occluder at z = 0.43 turned 0.35 rad about z and off-centre: its shadow
/// edges (the visibility events) run obliquely through the receivers, not along their edges.
std::string turned_occluder_plates(int n) {
  std::ostringstream o;
  o.precision(17);
  int v = 0;
  auto quad = [&](const std::array<Vec3, 4>& q) {
    for (const Vec3& p : q) o << "v " << p.x << " " << p.y << " " << p.z << "\n";
    o << "f " << v + 1 << " " << v + 2 << " " << v + 3 << " " << v + 4 << "\n";
    v += 4;
  };
  for (const double z : {0.0, 1.0})
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const double x0 = double(i) / n, y0 = double(j) / n, x1 = double(i + 1) / n, y1 = double(j + 1) / n;
        if (z == 0.0) quad({Vec3{x0, y0, z}, Vec3{x1, y0, z}, Vec3{x1, y1, z}, Vec3{x0, y1, z}});
        else quad({Vec3{x0, y1, z}, Vec3{x1, y1, z}, Vec3{x1, y0, z}, Vec3{x0, y0, z}});
      }
  const double a = 0.25, c = std::cos(0.35), s = std::sin(0.35);
  std::array<Vec3, 4> q;
  const double xy[4][2] = {{-a, -a}, {a, -a}, {a, a}, {-a, a}};
  for (int k = 0; k < 4; ++k) q[k] = {0.47 + c * xy[k][0] - s * xy[k][1], 0.52 + s * xy[k][0] + c * xy[k][1], 0.43};
  quad(q);
  quad({q[3], q[2], q[1], q[0]});
  return o.str();
}

/// Every patch its own row, exact shadows, adaptive order 3 at `tol`, each entry's estimate kept.
ViewFactorMatrix exact_shadow_matrix(const partition::FrozenScene& s, double tol) {
  ViewFactorOptions o;
  o.pair = {.order = 3, .tolerance = tol, .vis_samples = 0, .exact_shadows = true};
  o.pair_methods = true;
  return matrix(s, s.size(), o);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(viewfactors)

BOOST_AUTO_TEST_CASE(exact_shadow_estimates_bound_the_error_where_shadow_edges_cross_receivers) {
  // The penumbra pairs' receivers are cut at the planes of their visibility events (an occluder
  // edge and a shooter corner, a shooter edge and an occluder corner), so no cubature cell
  // straddles a shadow kink and its level disagreement measures a smooth integrand's error. Every
  // entry at 1e-6 must lie within its estimate (plus the reference's) of the same at 1e-10. Before
  // (refinement on the unshadowed kernel, the shadow evaluated at the leaves it chose), 24 entries
  // failed this check (32 of 526 in the CLI comparison of bench/results/shadow_bound.txt), some
  // pairs reported 0 ± 0 where a 1.5e-8 sliver of the shooter was visible.
  const auto p = prepare_obj("vf_turned_occluder.obj", turned_occluder_plates(4));
  const auto& s = p.scene;
  const std::size_t N = s.size();
  BOOST_REQUIRE(N == 34u);
  const auto m = exact_shadow_matrix(s, 1e-6), ref = exact_shadow_matrix(s, 1e-10);
  std::size_t entries = 0, shadowed = 0, missed = 0;
  double worst = 0;  // the largest error / estimate
  for (std::size_t J = 0; J < N; ++J)
    for (std::size_t I = 0; I < N; ++I) {
      const std::size_t e = J * N + I;
      const double err = std::fabs(m.exchange[e] - ref.exchange[e]);
      const double bound = m.error[e] + ref.error[e];
      ++entries;
      missed += err > bound;
      if (I < 16 && J >= 16 && J < 32 && m.exchange[e] > 0) {
        ++shadowed;
        worst = std::max(worst, err / m.error[e]);
      }
    }
  BOOST_TEST_MESSAGE("largest error / estimate over the plate pairs: " << worst);
  BOOST_TEST(missed == 0u);
  BOOST_TEST(shadowed > 200u);
  BOOST_TEST(worst > 0.0);  // errors exist: the comparison can fail
}

BOOST_AUTO_TEST_CASE(exact_shadow_estimates_bound_the_error_of_an_occluder_seen_edge_on) {
  // A unit floor and ceiling 1 apart (one patch each) and a vertical, double-sided 0.6 × 0.4
  // occluder turned 0.4 rad, its lower edge `gap` above the floor: the floor's points on the
  // occluder's plane see it edge-on, and the part of the ceiling it hides grows like |t| with the
  // distance t from that plane (a kink across the floor). Without that plane among the cut events
  // (it was cut only where the occluder reaches the floor), the error was 1.6-2.1 × the estimate
  // (a review's runs); cut, both entries lie within their estimates of the same at 1e-10.
  for (const double gap : {0.02, 0.15}) {
    std::ostringstream o;
    o.precision(17);
    o << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 1 1\nv 1 1 1\nv 1 0 1\nv 0 0 1\n";
    const double c = std::cos(0.4), s = std::sin(0.4);
    const double x0 = 0.5 - 0.3 * c, y0 = 0.5 - 0.3 * s, x1 = 0.5 + 0.3 * c, y1 = 0.5 + 0.3 * s;
    const double z[4] = {gap, gap, 0.4, 0.4};
    const double xs[4] = {x0, x1, x1, x0}, ys[4] = {y0, y1, y1, y0};
    for (int k = 0; k < 4; ++k) o << "v " << xs[k] << " " << ys[k] << " " << z[k] << "\n";
    o << "f 1 2 3 4\nf 5 6 7 8\nf 9 10 11 12\nf 12 11 10 9\n";
    const auto p = prepare_obj("vf_edge_on.obj", o.str());
    const auto& sc = p.scene;
    const std::size_t N = sc.size();
    BOOST_REQUIRE(N == 4u);
    const auto m = exact_shadow_matrix(sc, 1e-6), ref = exact_shadow_matrix(sc, 1e-10);
    std::size_t floor = N, ceiling = N;  // the two unit patches, by their (recentred) heights
    for (std::size_t i = 0; i < N; ++i)
      if (sc.area[i] > 0.9) (floor == N ? floor : ceiling) = i;
    BOOST_REQUIRE(floor < N && ceiling < N);
    if (sc.cz[floor] > sc.cz[ceiling]) std::swap(floor, ceiling);
    for (const auto& [I, J] : {std::pair{floor, ceiling}, std::pair{ceiling, floor}}) {
      const std::size_t e = J * N + I;
      const double err = std::fabs(m.exchange[e] - ref.exchange[e]);
      BOOST_TEST_INFO_SCOPE("gap " << gap << " entry " << I << "," << J << ": " << m.exchange[e] << " +- " << m.error[e]
                                   << " against " << ref.exchange[e]);
      BOOST_TEST(m.exchange[e] > 0.1);  // partly shadowed, not covered
      BOOST_TEST(err <= m.error[e] + ref.error[e]);
    }
  }
}

BOOST_AUTO_TEST_SUITE_END()
