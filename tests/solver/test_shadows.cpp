// Exact shadows (issue 12): the occluded point-to-polygon factor, its area integration and
// shaft culling. Golden values come from the catalog formula (Howell B-3, point below a corner of
// a parallel rectangle) by inclusion-exclusion, evaluated here. Part of test_solver
// (BOOST_TEST_MODULE is defined in test_solver.cpp).
#include <cellrad/testing/catalog.h>

#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/form_factor.h>
#include <cellrad/solver/occluded_form_factor.h>
#include <cellrad/solver/shaft.h>

#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iomanip>
#include <numbers>
#include <numeric>
#include <random>
#include <thread>
#include <vector>

using namespace cellrad;
using namespace cellrad::solver;

namespace {

constexpr double pi = std::numbers::pi;

struct Pg {
  std::vector<double> x, y, z;
  Pg() = default;
  Pg(std::initializer_list<Vec3> pts) : Pg(std::vector<Vec3>(pts)) {}
  explicit Pg(const std::vector<Vec3>& pts) {
    for (const auto& p : pts) add(p);
  }
  void add(const Vec3& p) { x.push_back(p.x); y.push_back(p.y); z.push_back(p.z); }
  [[nodiscard]] PolygonView view() const { return {x.data(), y.data(), z.data(), x.size()}; }
  [[nodiscard]] Vec3 at(std::size_t k) const { return {x[k], y[k], z[k]}; }
  [[nodiscard]] Pg mapped(const Vec3& t, double s) const {
    Pg q;
    for (std::size_t k = 0; k < x.size(); ++k) q.add(at(k) * s + t);
    return q;
  }
};

/// Rectangle [x0,x1]×[y0,y1] at height z; facing down (−z) when `down`, else up.
Pg rect(double x0, double x1, double y0, double y1, double z, bool down) {
  if (down) return {{x0, y0, z}, {x0, y1, z}, {x1, y1, z}, {x1, y0, z}};
  return {{x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}};
}

/// Howell B-3: element at distance c below a corner of a parallel a×b rectangle.
double corner_factor(double a, double b, double c) {
  const double X = a / c, Y = b / c;
  const double sx = std::sqrt(1 + X * X), sy = std::sqrt(1 + Y * Y);
  return (X / sx * std::atan(Y / sx) + Y / sy * std::atan(X / sy)) / (2 * pi);
}
/// The quadrant integral from the foot (0,0) to (a,b), signed.
double G(double a, double b, double c) {
  const double s = (a < 0 ? -1.0 : 1.0) * (b < 0 ? -1.0 : 1.0);
  return s * corner_factor(std::fabs(a), std::fabs(b), c);
}
/// Element at the origin facing +z to the parallel rectangle [x0,x1]×[y0,y1] at height c, by
/// inclusion-exclusion of corner rectangles (valid wherever the foot lies).
double rect_factor(double x0, double x1, double y0, double y1, double c) {
  return G(x1, y1, c) - G(x0, y1, c) - G(x1, y0, c) + G(x0, y0, c);
}

const Vec3 kOrigin{0, 0, 0}, kUp{0, 0, 1};

double occ(const Vec3& x, const Vec3& n, const Pg& P, const std::vector<Pg>& occluders, ShadowStats* st = nullptr) {
  static thread_local ShadowScratch scratch;
  std::vector<PolygonView> v;
  for (const auto& o : occluders) v.push_back(o.view());
  return occluded_point_to_polygon(x, n, P.view(), v, scratch, st);
}

ShadowOutcome outcome(const Vec3& x, const Vec3& n, const Pg& P, const std::vector<Pg>& o) {
  ShadowStats st;
  (void)occ(x, n, P, o, &st);
  return st.last;
}

/// The unit square [-0.5, 0.5]² at height 1, facing down, seen from the origin.
const Pg kP = rect(-0.5, 0.5, -0.5, 0.5, 1, true);

// A ray-cast reference for random configurations: cosine-weighted directions from x.
bool ray_hits(const Vec3& o, const Vec3& d, const Pg& p, double& t_hit) {
  const Vec3 a = p.at(0);
  Vec3 N;
  for (std::size_t k = 1; k + 1 < p.x.size(); ++k) N += cross(p.at(k) - a, p.at(k + 1) - a);
  const double den = dot(N, d);
  if (den == 0) return false;
  const double t = dot(N, a - o) / den;
  if (!(t > 0)) return false;
  const Vec3 h = o + d * t;
  const std::size_t m = p.x.size();
  int sgn = 0;
  for (std::size_t k = 0; k < m; ++k) {
    const double s = dot(N, cross(p.at((k + 1) % m) - p.at(k), h - p.at(k)));
    const int ss = s > 0 ? 1 : (s < 0 ? -1 : 0);
    if (ss == 0) continue;
    if (sgn == 0) sgn = ss;
    else if (ss != sgn) return false;
  }
  t_hit = t;
  return true;
}

double monte_carlo(const Vec3& x, const Vec3& n, const Pg& P, const std::vector<Pg>& occluders, int samples,
                   std::mt19937_64& rng) {
  const Vec3 t1 = normalize(std::fabs(n.x) < 0.9 ? cross(n, {1, 0, 0}) : cross(n, {0, 1, 0}));
  const Vec3 t2 = cross(n, t1);
  std::uniform_real_distribution<double> U(0, 1);
  int hits = 0;
  for (int s = 0; s < samples; ++s) {
    const double r = U(rng), phi = 2 * pi * U(rng);
    const double q = std::sqrt(r);
    const Vec3 d = t1 * (q * std::cos(phi)) + t2 * (q * std::sin(phi)) + n * std::sqrt(1 - r);
    double tP;
    if (!ray_hits(x, d, P, tP)) continue;
    // The ray must reach P's front.
    bool blocked = false;
    for (const auto& o : occluders) {
      double t;
      // An occluder in P's plane does not block (the exact code's rule for coincident faces).
      if (ray_hits(x, d, o, t) && t < tP * (1 - 1e-12)) { blocked = true; break; }
    }
    hits += !blocked;
  }
  return static_cast<double>(hits) / samples;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(shadows)

BOOST_AUTO_TEST_CASE(no_occluder_is_bitwise_the_kernel) {
  const double F = point_to_polygon(kOrigin, kUp, kP.view());
  BOOST_TEST(occ(kOrigin, kUp, kP, {}) == F);
  BOOST_TEST(std::fabs(F - rect_factor(-0.5, 0.5, -0.5, 0.5, 1)) < 1e-15);
  // Occluders beside the shaft, above x's level, below P... none reaches it.
  const std::vector<Pg> aside{rect(0.6, 0.9, -0.2, 0.2, 0.5, false), rect(-0.2, 0.2, -0.2, 0.2, 1.5, true),
                              rect(-0.2, 0.2, -0.2, 0.2, -0.5, true)};
  BOOST_TEST(occ(kOrigin, kUp, kP, aside) == F);
  BOOST_TEST((outcome(kOrigin, kUp, kP, aside) == ShadowOutcome::Unoccluded));
}

BOOST_AUTO_TEST_CASE(partial_square_occluder_matches_inclusion_exclusion) {
  // Occluder [0, 0.25]² at height 0.5 casts [0, 0.5]² on P (central projection, factor 2).
  const double F0 = rect_factor(-0.5, 0.5, -0.5, 0.5, 1);
  const double F = occ(kOrigin, kUp, kP, {rect(0, 0.25, 0, 0.25, 0.5, false)});
  BOOST_TEST(std::fabs(F - (F0 - rect_factor(0, 0.5, 0, 0.5, 1))) < 1e-14);
  BOOST_TEST((outcome(kOrigin, kUp, kP, {rect(0, 0.25, 0, 0.25, 0.5, false)}) == ShadowOutcome::Partial));
  // Partly outside the shaft: [0.1, 0.6]×[-0.1, 0.2] casts [0.2, 1.2]×[-0.2, 0.4], clipped to P.
  const double F2 = occ(kOrigin, kUp, kP, {rect(0.1, 0.6, -0.1, 0.2, 0.5, true)});
  BOOST_TEST(std::fabs(F2 - (F0 - rect_factor(0.2, 0.5, -0.2, 0.4, 1))) < 1e-14);
  // Off-centre x: shift the point, keep the geometry (x at (0.3, -0.2, 0)).
  const Vec3 x{0.3, -0.2, 0};
  // Occluder [0, 0.2]×[0, 0.2] at 0.5 from x casts 2·y − x: [-0.3, 0.1]×[0.2, 0.6] → clipped y ≤ 0.5.
  const double F3 = occ(x, kUp, kP, {rect(0, 0.2, 0, 0.2, 0.5, false)});
  const double ref = rect_factor(-0.8, 0.2, -0.3, 0.7, 1) - rect_factor(-0.6, -0.2, 0.4, 0.7, 1);
  BOOST_TEST(std::fabs(F3 - ref) < 1e-14);
}

BOOST_AUTO_TEST_CASE(overlapping_shadows_count_once) {
  const double F0 = rect_factor(-0.5, 0.5, -0.5, 0.5, 1);
  // Two overlapping occluders at one height whose union is the rectangle [0, 0.3]×[0, 0.2].
  const Pg a = rect(0, 0.2, 0, 0.2, 0.5, false), b = rect(0.1, 0.3, 0, 0.2, 0.5, true);
  const double Fab = occ(kOrigin, kUp, kP, {a, b});
  const double Fu = occ(kOrigin, kUp, kP, {rect(0, 0.3, 0, 0.2, 0.5, false)});
  BOOST_TEST(std::fabs(Fab - Fu) < 1e-15);
  BOOST_TEST(std::fabs(Fab - (F0 - rect_factor(0, 0.5, 0, 0.4, 1))) < 1e-14);
  BOOST_TEST(std::fabs(occ(kOrigin, kUp, kP, {b, a}) - Fab) < 1e-15);
  // Overlapping shadows from different heights: [0,0.2]² at 0.5 → [0,0.4]²; [0.05,0.15]×[0,0.1]
  // at 0.25 → [0.2,0.6]×[0,0.4]; union [0,0.6]×[0,0.4] clipped to P.
  const double Fh = occ(kOrigin, kUp, kP, {a, rect(0.05, 0.15, 0, 0.1, 0.25, false)});
  BOOST_TEST(std::fabs(Fh - (F0 - rect_factor(0, 0.5, 0, 0.4, 1))) < 1e-14);
  // An L-shaped union by inclusion-exclusion: [0,0.4]² ∪ [0.2,0.5]×[0.2,0.5] (shadows).
  const double FL = occ(kOrigin, kUp, kP, {a, rect(0.1, 0.25, 0.1, 0.25, 0.5, false)});
  const double shadow = rect_factor(0, 0.4, 0, 0.4, 1) + rect_factor(0.2, 0.5, 0.2, 0.5, 1) -
                        rect_factor(0.2, 0.4, 0.2, 0.4, 1);
  BOOST_TEST(std::fabs(FL - (F0 - shadow)) < 1e-14);
  // The same occluder twice changes nothing.
  BOOST_TEST(std::fabs(occ(kOrigin, kUp, kP, {a, a}) - occ(kOrigin, kUp, kP, {a})) < 1e-15);
}

BOOST_AUTO_TEST_CASE(full_cover_is_exactly_zero) {
  // Larger than P's shadow footprint, at several heights, both orientations.
  for (double h : {0.1, 0.5, 0.999})
    for (bool down : {false, true}) {
      const std::vector<Pg> o{rect(-0.6, 0.6, -0.6, 0.6, h, down)};
      BOOST_TEST(occ(kOrigin, kUp, kP, o) == 0.0);
      BOOST_TEST((outcome(kOrigin, kUp, kP, o) == ShadowOutcome::Covered));
    }
  // Exactly P's shadow: [-0.25, 0.25]² at 0.5 (the shadow edges coincide with P's edges).
  BOOST_TEST(occ(kOrigin, kUp, kP, {rect(-0.25, 0.25, -0.25, 0.25, 0.5, false)}) == 0.0);
  // Two overlapping halves that together cover P.
  const std::vector<Pg> halves{rect(-0.3, 0.05, -0.3, 0.3, 0.5, false), rect(-0.05, 0.3, -0.3, 0.3, 0.6, true)};
  BOOST_TEST(occ(kOrigin, kUp, kP, halves) == 0.0);
  BOOST_TEST((outcome(kOrigin, kUp, kP, halves) == ShadowOutcome::Covered));
}

BOOST_AUTO_TEST_CASE(coplanar_with_x_and_edge_on_occluders_do_not_block) {
  const double F = point_to_polygon(kOrigin, kUp, kP.view());
  // Neighbours on x's own wall: one containing x, one sharing an edge through x, both sides.
  for (bool down : {false, true}) {
    const std::vector<Pg> wall{rect(-0.2, 0.2, -0.2, 0.2, 0, down), rect(0, 1, -0.5, 0.5, 0, down)};
    BOOST_TEST(occ(kOrigin, kUp, kP, wall) == F);
    BOOST_TEST((outcome(kOrigin, kUp, kP, wall) == ShadowOutcome::Unoccluded));
  }
  // Rounding-level offsets from x's plane (1e-17 m, a frozen neighbour) do not block either.
  BOOST_TEST(occ(kOrigin, kUp, kP, {rect(-0.3, 0.3, -0.3, 0.3, 1e-17, false)}) == F);
  // Edge-on: an occluder inside the shaft whose plane contains x (X = Z / 4), and a wall
  // through x (X = 0).
  const Pg tilted{{0.025, -0.3, 0.1}, {0.1, -0.3, 0.4}, {0.1, 0.3, 0.4}, {0.025, 0.3, 0.1}};
  const Pg wall{{0, -0.3, 0.1}, {0, 0.3, 0.1}, {0, 0.3, 0.9}, {0, -0.3, 0.9}};
  BOOST_TEST(occ(kOrigin, kUp, kP, {tilted, wall}) == F);
  // x on an occluder (a wall X = 0 whose polygon contains x): edge-on too.
  const Pg through{{0, -0.3, -0.5}, {0, 0.3, -0.5}, {0, 0.3, 0.5}, {0, -0.3, 0.5}};
  BOOST_TEST(occ(kOrigin, kUp, kP, {through}) == F);
  // Nearly edge-on: the same occluder moved by 1e-6 in X (its plane X − Z/4 = 1e-6) hides the
  // strip u − 1/4 in [1e-6 / 0.4, 1e-6 / 0.1] (the ray to (u, v, 1) meets it at height
  // 1e-6 / (u − 1/4), which must be in [0.1, 0.4]), all of P's width.
  const double e = 1e-6;
  const Pg near{{0.025 + e, -0.3, 0.1}, {0.1 + e, -0.3, 0.4}, {0.1 + e, 0.3, 0.4}, {0.025 + e, 0.3, 0.1}};
  const double Fn = occ(kOrigin, kUp, kP, {near});
  const double strip = rect_factor(0.25 + e / 0.4, 0.25 + e / 0.1, -0.5, 0.5, 1);
  BOOST_TEST(strip > 1e-7);
  BOOST_TEST(std::fabs((F - Fn) - strip) < 1e-6 * strip);
}

BOOST_AUTO_TEST_CASE(occluders_touching_the_shooter) {
  const double F = point_to_polygon(kOrigin, kUp, kP.view());
  // A neighbour of P in P's plane sharing an edge, and one lying in P's plane over P's back.
  const std::vector<Pg> flat{rect(0.5, 1.5, -0.5, 0.5, 1, true), rect(-0.5, 0.5, -0.5, 0.5, 1, false)};
  BOOST_TEST(occ(kOrigin, kUp, kP, flat) == F);
  // A wall standing on P's edge X = 0.5 (z in [0.5, 1]) lies outside the shaft from the origin...
  const Pg wall{{0.5, -1, 0.5}, {0.5, 1, 0.5}, {0.5, 1, 1}, {0.5, -1, 1}};
  BOOST_TEST(occ(kOrigin, kUp, kP, {wall}) == F);
  // ...but from (0.8, 0, 0) it shadows u in [0.2, 0.5]: the ray to (u, v, 1) crosses X = 0.5 at
  // height 0.3 / (0.8 − u), inside the wall for u in [0.2, 0.5].
  const Vec3 x{0.8, 0, 0};
  BOOST_TEST(std::fabs(occ(x, kUp, kP, {wall}) - rect_factor(-1.3, -0.6, -0.5, 0.5, 1)) < 1e-14);
  // A box standing on P: its top at 0.75 over [-0.1, 0.1]² casts [-0.1333.., 0.1333..]², and its
  // four side walls lie inside that shadow (x directly below).
  const double t = 0.1 / 0.75;
  std::vector<Pg> box{rect(-0.1, 0.1, -0.1, 0.1, 0.75, false),
                      Pg{{-0.1, -0.1, 0.75}, {0.1, -0.1, 0.75}, {0.1, -0.1, 1}, {-0.1, -0.1, 1}},
                      Pg{{0.1, -0.1, 0.75}, {0.1, 0.1, 0.75}, {0.1, 0.1, 1}, {0.1, -0.1, 1}},
                      Pg{{0.1, 0.1, 0.75}, {-0.1, 0.1, 0.75}, {-0.1, 0.1, 1}, {0.1, 0.1, 1}},
                      Pg{{-0.1, 0.1, 0.75}, {-0.1, -0.1, 0.75}, {-0.1, -0.1, 1}, {-0.1, 0.1, 1}}};
  BOOST_TEST(std::fabs(occ(kOrigin, kUp, kP, box) - (F - rect_factor(-t, t, -t, t, 1))) < 1e-14);
}

BOOST_AUTO_TEST_CASE(sheets_lying_on_the_shooter) {
  // x at distance D = 0.01 below P = [-0.6, 0.4]×[-0.3, 0.7]; a sheet over [0.2, 0.3]×[0.1, 0.2]
  // lying 1e-9·D in front of P blocks its footprint scaled by D / (D − δ) about the foot of x,
  // while the same sheet in P's plane (a coincident face, either orientation) blocks nothing.
  const double D = 0.01, dz = 1e-9 * D;
  const Pg P = rect(-0.6, 0.4, -0.3, 0.7, D, true);
  const double F = point_to_polygon(kOrigin, kUp, P.view());
  const double k = D / (D - dz);
  for (bool down : {false, true}) {
    const double Fs = occ(kOrigin, kUp, P, {rect(0.2, 0.3, 0.1, 0.2, D - dz, down)});
    const double shadow = rect_factor(0.2 * k, 0.3 * k, 0.1 * k, 0.2 * k, D);
    BOOST_TEST(shadow > 1e-6);
    BOOST_TEST(std::fabs((F - Fs) - shadow) < 1e-9 * shadow);
    BOOST_TEST(occ(kOrigin, kUp, P, {rect(0.2, 0.3, 0.1, 0.2, D, down)}) == F);
    BOOST_TEST(occ(kOrigin, kUp, P, {rect(-0.6, 0.4, -0.3, 0.7, D, down)}) == F);
  }
}

BOOST_AUTO_TEST_CASE(occluders_crossing_the_tangent_plane_or_the_shooter_plane) {
  const double F0 = rect_factor(-0.5, 0.5, -0.5, 0.5, 1);
  // A wall X = 0.2 from z = -0.5 to 0.5 crosses x's tangent plane: the ray to (u, v, 1) crosses
  // it at height 0.2 / u <= 0.5 for u >= 0.4.
  const Pg w1{{0.2, -1, -0.5}, {0.2, 1, -0.5}, {0.2, 1, 0.5}, {0.2, -1, 0.5}};
  BOOST_TEST(std::fabs(occ(kOrigin, kUp, kP, {w1}) - (F0 - rect_factor(0.4, 0.5, -0.5, 0.5, 1))) < 1e-14);
  // A wall X = 0.2 from z = 0.75 to 1.5 crosses P's plane: heights 0.2 / u in [0.75, 1].
  const Pg w2{{0.2, -1, 0.75}, {0.2, 1, 0.75}, {0.2, 1, 1.5}, {0.2, -1, 1.5}};
  BOOST_TEST(std::fabs(occ(kOrigin, kUp, kP, {w2}) - (F0 - rect_factor(0.2, 0.2 / 0.75, -0.5, 0.5, 1))) < 1e-14);
  // Both at once, and a tilted x normal, against the ray-cast reference.
  const Vec3 n = normalize({0.3, -0.2, 1});
  std::mt19937_64 rng(12);
  const double Fe = occ(kOrigin, n, kP, {w1, w2});
  const double mc = monte_carlo(kOrigin, n, kP, {w1, w2}, 400000, rng);
  BOOST_TEST(std::fabs(Fe - mc) < 5 * std::sqrt(Fe * (1 - Fe) / 400000));
}

BOOST_AUTO_TEST_CASE(many_small_occluders) {
  // 10×10 squares of side 0.04 at pitch 0.05 at height 0.5: disjoint shadows of side 0.08 at
  // pitch 0.1, each subtracted by the closed form.
  std::vector<Pg> grid;
  double shadow = 0;
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) {
      const double x0 = -0.245 + 0.05 * i, y0 = -0.245 + 0.05 * j;
      grid.push_back(rect(x0, x0 + 0.04, y0, y0 + 0.04, 0.5, (i + j) % 2 == 0));
      shadow += rect_factor(2 * x0, 2 * x0 + 0.08, 2 * y0, 2 * y0 + 0.08, 1);
    }
  ShadowStats st;
  const double F = occ(kOrigin, kUp, kP, grid, &st);
  BOOST_TEST(std::fabs(F - (rect_factor(-0.5, 0.5, -0.5, 0.5, 1) - shadow)) < 1e-13);
  BOOST_TEST(st.occluders_in_shaft == 100u);
  BOOST_TEST_MESSAGE("100 occluders: " << st.pieces_summed << " visible pieces");
}

BOOST_AUTO_TEST_CASE(x_very_close_to_the_shooter) {
  for (double h : {1e-6, 1e-9}) {
    // P at height h facing down over x at the origin: [-0.6, 0.4]×[-0.3, 0.7].
    const Pg P = rect(-0.6, 0.4, -0.3, 0.7, h, true);
    const double F0 = rect_factor(-0.6, 0.4, -0.3, 0.7, h);
    BOOST_TEST(std::fabs(point_to_polygon(kOrigin, kUp, P.view()) - F0) < 1e-14);
    // A sheet in the gap at h/2 over [-h/2, h/2]² shadows [-h, h]².
    const Pg sheet = rect(-h / 2, h / 2, -h / 2, h / 2, h / 2, false);
    const double Fs = occ(kOrigin, kUp, P, {sheet});
    BOOST_TEST(std::fabs(Fs - (F0 - rect_factor(-h, h, -h, h, h))) < 1e-13);
    BOOST_TEST(F0 - Fs > 0.5);  // the shadow is the bulk of the factor: the test can fail
    // A wall X = 0.25 through both planes hides u >= 0.25.
    const Pg wall{{0.25, -1, -1}, {0.25, 1, -1}, {0.25, 1, 1}, {0.25, -1, 1}};
    BOOST_TEST(std::fabs(occ(kOrigin, kUp, P, {wall}) - rect_factor(-0.6, 0.25, -0.3, 0.7, h)) < 1e-13);
    // The same wall at X = 2h, next to the foot of x: its part in the shaft lies within ~h of x
    // while its edges are 2 long (new corners must not be interpolated along them).
    for (double w : {0.5, 2.0, 10.0, 300.0, -1.0, -30.0}) {
      const Pg close{{w * h, -1, -1}, {w * h, 1, -1}, {w * h, 1, 1}, {w * h, -1, 1}};
      const double ref = w > 0 ? rect_factor(-0.6, w * h, -0.3, 0.7, h) : rect_factor(w * h, 0.4, -0.3, 0.7, h);
      BOOST_TEST_CONTEXT("h " << h << " wall at X = " << w << " h")
      BOOST_TEST(std::fabs(occ(kOrigin, kUp, P, {close}) - ref) < 1e-14);
    }
  }
}

BOOST_AUTO_TEST_CASE(random_configurations_against_ray_casting_and_invariants) {
  std::mt19937_64 rng(2026);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int c = 0; c < 6; ++c) {
    // P: a random convex quad around height 1.5 facing roughly down; x near the origin.
    const Vec3 x{0.2 * U(rng), 0.2 * U(rng), 0.1 * U(rng)};
    const Vec3 n = normalize({0.4 * U(rng), 0.4 * U(rng), 1});
    // A planar convex quad on the tilted plane z = 1.5 + αx + βy.
    const double al = 0.2 * U(rng), be = 0.2 * U(rng);
    Pg P;
    for (const auto& [px, py] : {std::pair{-0.7 + 0.1 * U(rng), -0.7}, {-0.7, 0.7 + 0.1 * U(rng)},
                                 {0.7 + 0.1 * U(rng), 0.7}, {0.7, -0.7 + 0.1 * U(rng)}})
      P.add({px, py, 1.5 + al * px + be * py});
    std::vector<Pg> occluders;
    for (int k = 0; k < 8; ++k) {
      const Vec3 c{0.5 * U(rng), 0.5 * U(rng), 0.75 + 0.6 * U(rng)};
      occluders.push_back(Pg{c + Vec3{0.3 * U(rng), 0.3 * U(rng), 0.3 * U(rng)},
                             c + Vec3{0.3 * U(rng), 0.3 * U(rng), 0.3 * U(rng)},
                             c + Vec3{0.3 * U(rng), 0.3 * U(rng), 0.3 * U(rng)}});
    }
    const double F_un = point_to_polygon(x, n, P.view());
    double prev = F_un;
    for (std::size_t k = 1; k <= occluders.size(); ++k) {
      const std::vector<Pg> first(occluders.begin(), occluders.begin() + static_cast<long>(k));
      const double F = occ(x, n, P, first);
      BOOST_TEST(F >= 0.0);
      BOOST_TEST(F <= F_un);
      // Adding an occluder never increases F (up to the rounding of the sum over pieces).
      BOOST_TEST(F <= prev + 1e-15);
      prev = F;
    }
    const int N = 200000;
    const double mc = monte_carlo(x, n, P, occluders, N, rng);
    BOOST_TEST_MESSAGE("config " << c << ": F_un " << F_un << " F_occ " << prev << " ray cast " << mc);
    BOOST_TEST(std::fabs(prev - mc) < 5 * std::sqrt(std::max(prev * (1 - prev), 1e-4) / N));
    BOOST_TEST(prev < F_un);  // the occluders do cast shadows here
  }
}

BOOST_AUTO_TEST_CASE(order_of_occluders_and_splitting_an_occluder_do_not_matter) {
  // The union is order-free, and an occluder cut in two along a line (the halves share an edge)
  // casts the same shadow: both exercise the shared-edge and overlap handling.
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int c = 0; c < 20; ++c) {
    const Vec3 x{0.3 * U(rng), 0.3 * U(rng), 0};
    const Vec3 n = normalize({0.3 * U(rng), 0.3 * U(rng), 1});
    std::vector<Pg> o;
    for (int k = 0; k < 6; ++k) {
      const double h = 0.5 + 0.4 * U(rng), cx = 0.3 * U(rng), cy = 0.3 * U(rng), r = 0.1 + 0.1 * U(rng);
      o.push_back(Pg{{cx - r, cy - r, h + 0.1 * U(rng)}, {cx + r, cy - r, h}, {cx, cy + r, h + 0.1 * U(rng)}});
    }
    const double F = occ(x, n, kP, o);
    std::vector<Pg> shuffled = o;
    std::shuffle(shuffled.begin(), shuffled.end(), rng);
    BOOST_TEST(std::fabs(occ(x, n, kP, shuffled) - F) < 1e-14);
    // Cut the first triangle through corner 2 and the midpoint of edge 0-1.
    const Vec3 m = (o[0].at(0) + o[0].at(1)) * 0.5;
    std::vector<Pg> cut(o.begin() + 1, o.end());
    cut.push_back(Pg{o[0].at(0), m, o[0].at(2)});
    cut.push_back(Pg{m, o[0].at(1), o[0].at(2)});
    BOOST_TEST(std::fabs(occ(x, n, kP, cut) - F) < 1e-14);
  }
}

BOOST_AUTO_TEST_CASE(degenerate_configurations_on_a_coarse_grid) {
  // Every corner on a 1/4 grid (and x on it too): occluders share edges and corners with P and
  // with each other, lie in P's plane or x's, contain x, are seen edge-on, have edges pointing at
  // x. Whatever the near-zero signs decide, F must stay finite, in [0, F_un], not increase when
  // an occluder is added, not depend on the occluders' order, and agree with ray casting.
  std::mt19937_64 rng(4);
  std::uniform_int_distribution<int> I(-4, 4);
  auto g = [&] { return I(rng) / 4.0; };
  int partial = 0, covered = 0;
  double worst_moved = 0;
  for (int c = 0; c < 300; ++c) {
    const Vec3 x{g() / 2, g() / 2, 0};
    const Vec3 n = c % 3 ? kUp : normalize({g(), g(), 2});
    std::vector<Pg> o;
    for (int k = 0; k < 5; ++k) {
      const int kind = I(rng) + 4;
      const Vec3 a{g(), g(), std::fabs(g())}, b{g(), g(), std::fabs(g())};
      if (kind % 3 == 0)  // axis-aligned rectangle at a grid height
        o.push_back(rect(std::min(a.x, b.x), std::max(a.x, b.x) + 0.25, std::min(a.y, b.y), std::max(a.y, b.y) + 0.25,
                         a.z, kind % 2 == 0));
      else if (kind % 3 == 1)  // a vertical wall on a grid line
        o.push_back(Pg{{a.x, a.y, 0}, {a.x, a.y + 0.5, 0}, {a.x, a.y + 0.5, b.z + 0.25}, {a.x, a.y, b.z + 0.25}});
      else {
        const Pg t{a, b, Vec3{g(), g(), std::fabs(g())}};
        if (length(cross(t.at(1) - t.at(0), t.at(2) - t.at(0))) > 0) o.push_back(t);
      }
    }
    const double F_un = point_to_polygon(x, n, kP.view());
    double prev = F_un;
    for (std::size_t k = 1; k <= o.size(); ++k) {
      const double F = occ(x, n, kP, std::vector<Pg>(o.begin(), o.begin() + static_cast<long>(k)));
      BOOST_REQUIRE(std::isfinite(F));
      BOOST_TEST(F >= 0.0);
      BOOST_TEST(F <= F_un);
      BOOST_TEST(F <= prev + 1e-14);
      prev = F;
    }
    std::vector<Pg> r(o.rbegin(), o.rend());
    BOOST_TEST(std::fabs(occ(x, n, kP, r) - prev) < 1e-13);
    // Degenerate signs may flip under an inexact scaling; F must move continuously (not at all,
    // to 1e-9 of F_un), and an exact translation (dyadic grid) must not change it at all.
    for (const auto& [t, sc] : {std::pair{Vec3{1e7, -1e7, 3e7}, 1.0}, {Vec3{0, 0, 0}, 1e-6}, {Vec3{0, 0, 0}, 1e-9}}) {
      std::vector<Pg> om;
      for (const auto& q : o) om.push_back(q.mapped(t, sc));
      const double Fm = occ(x * sc + t, n, kP.mapped(t, sc), om);
      BOOST_TEST(std::fabs(Fm - prev) <= 1e-9 * F_un);
      if (F_un > 0) worst_moved = std::max(worst_moved, std::fabs(Fm - prev) / F_un);
    }
    partial += prev > 0 && prev < F_un;
    covered += prev == 0 && F_un > 0;
    if (c % 10 == 0) {
      const int N = 100000;
      const double mc = monte_carlo(x, n, kP, o, N, rng);
      BOOST_TEST(std::fabs(prev - mc) < 5 * std::sqrt(std::max(prev * (1 - prev), 1e-4) / N));
    }
  }
  BOOST_TEST_MESSAGE("grid configurations: " << partial << " partial, " << covered << " covered of 300; worst change "
                                              "under translation / scaling " << worst_moved << " of F_un");
  BOOST_TEST(partial > 50);
}

BOOST_AUTO_TEST_CASE(translation_and_scaling_leave_F_unchanged) {
  // Dyadic coordinates, so a translation by 1e7 is exact in the input and any change is ours.
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> I(-64, 64);
  auto d = [&](double s) { return I(rng) / 128.0 * s; };
  for (int c = 0; c < 5; ++c) {
    const Vec3 x{d(0.5), d(0.5), d(0.25)};
    const Vec3 n = normalize({d(0.5), d(0.5), 1});
    const Pg P{{-0.5 + d(0.125), -0.5, 1.5}, {-0.5, 0.5 + d(0.125), 1.5}, {0.5, 0.5, 1.5}, {0.5, -0.5 + d(0.125), 1.5}};
    std::vector<Pg> o;
    for (int k = 0; k < 6; ++k) {
      const Vec3 ctr{d(0.5), d(0.5), 0.75 + d(0.5)};
      o.push_back(Pg{ctr + Vec3{d(0.25), d(0.25), d(0.25)}, ctr + Vec3{d(0.25), d(0.25), d(0.25)},
                     ctr + Vec3{d(0.25), d(0.25), d(0.25)}});
    }
    o.push_back(rect(-0.125, 0.125, -0.125, 0.125, 0.75, false));
    const double F = occ(x, n, P, o);
    BOOST_TEST(F > 0.0);
    auto moved = [&](const Vec3& t, double s) {
      std::vector<Pg> om;
      for (const auto& q : o) om.push_back(q.mapped(t, s));
      return occ(x * s + t, n, P.mapped(t, s), om);
    };
    const double Ft = moved({1e7, -1e7, 1e7}, 1);
    BOOST_TEST(std::fabs(Ft - F) <= 1e-9 * F);
    for (double s : {1e-6, 1e-9}) {
      const double Fs = moved({0, 0, 0}, s);
      BOOST_TEST(std::fabs(Fs - F) <= 1e-9 * F);
      BOOST_TEST_MESSAGE("scale " << s << ": relative change " << (Fs - F) / F);
    }
    BOOST_TEST_MESSAGE("translation 1e7: relative change " << (Ft - F) / F);
  }
}

BOOST_AUTO_TEST_CASE(scratch_does_not_grow_on_repeated_calls) {
  ShadowScratch s;
  const std::vector<Pg> o{rect(0, 0.25, 0, 0.25, 0.5, false), rect(-0.2, 0.1, -0.3, 0.0, 0.6, true)};
  std::vector<PolygonView> v{o[0].view(), o[1].view()};
  const double F1 = occluded_point_to_polygon(kOrigin, kUp, kP.view(), v, s);
  const auto* p = s.pieces.v.data();
  const auto cap = s.pieces.v.capacity() + s.pieces_next.v.capacity() + s.offs.capacity() + s.side.capacity();
  const double F2 = occluded_point_to_polygon(kOrigin, kUp, kP.view(), v, s);
  BOOST_TEST(F1 == F2);
  BOOST_TEST((s.pieces.v.data() == p || s.pieces_next.v.data() == p));
  BOOST_TEST(cap == s.pieces.v.capacity() + s.pieces_next.v.capacity() + s.offs.capacity() + s.side.capacity());
}

BOOST_AUTO_TEST_CASE(bad_inputs_are_errors) {
  ShadowScratch s;
  BOOST_TEST(!gauss_legendre(0).ok());
  BOOST_TEST(!gauss_legendre(65).ok());
  const Pg line{{0, 0, 0}, {1, 0, 0}};
  BOOST_TEST(!occluded_area_to_polygon(line.view(), kP.view(), {}, {}, s).ok());
  const Pg flat{{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  BOOST_TEST(!occluded_area_to_polygon(flat.view(), kP.view(), {}, {}, s).ok());
  BOOST_TEST(!ShaftBvh::build(partition::FrozenScene{}).ok());
  // Degenerate occluders (fewer than 3 corners, no area) block nothing.
  const Pg seg{{0, 0, 0.5}, {0.1, 0, 0.5}};
  const Pg zero{{0, 0, 0.5}, {0.1, 0, 0.5}, {0.2, 0, 0.5}};
  BOOST_TEST(occ(kOrigin, kUp, kP, {seg, zero}) == point_to_polygon(kOrigin, kUp, kP.view()));
}

BOOST_AUTO_TEST_CASE(gauss_legendre_integrates_polynomials) {
  for (int q : {1, 2, 5, 16, 64}) {
    const auto r = gauss_legendre(q);
    BOOST_REQUIRE(r.ok());
    for (int deg = 0; deg <= 2 * q - 1; ++deg) {
      double s = 0;
      for (std::size_t k = 0; k < r->node.size(); ++k) s += r->weight[k] * std::pow(r->node[k], deg);
      const double exact = deg % 2 ? 0.0 : 2.0 / (deg + 1);
      BOOST_TEST(std::fabs(s - exact) < 1e-13);
    }
  }
}

namespace {

/// Two unit squares 1 apart facing each other, a centred s×s occluder midway; the receiver is
/// split at the given x and y lines (shadow kinks), each part integrated at `order`.
double plates(double s, int order, const std::vector<double>& cuts) {
  ShadowScratch scratch;
  const Pg S = rect(-0.5, 0.5, -0.5, 0.5, 1, true);
  const Pg O = rect(-s / 2, s / 2, -s / 2, s / 2, 0.5, false);
  const std::vector<PolygonView> occ{O.view()};
  std::vector<double> lines{-0.5};
  lines.insert(lines.end(), cuts.begin(), cuts.end());
  lines.push_back(0.5);
  double total = 0;
  for (std::size_t i = 0; i + 1 < lines.size(); ++i)
    for (std::size_t j = 0; j + 1 < lines.size(); ++j) {
      const Pg R = rect(lines[i], lines[i + 1], lines[j], lines[j + 1], 0, false);
      const auto r = occluded_area_to_polygon(R.view(), S.view(), s > 0 ? occ : std::vector<PolygonView>{},
                                              {.order = order}, scratch);
      BOOST_REQUIRE(r.ok());
      total += r->F * r->receiver_area_m2;
    }
  return total;  // the receiver's area is 1
}

}  // namespace

BOOST_AUTO_TEST_CASE(plates_with_a_centred_occluder) {
  // Unobstructed: the integrand is smooth, a fixed rule converges fast to Howell C-11.
  const double C11 = cellrad::testing::catalog_parallel(1, 1, 1);
  BOOST_TEST(std::fabs(plates(0, 16, {}) - C11) < 1e-12);
  // The reference values (a polygon-projection tool, 10 digits).
  const struct { double s, F; std::vector<double> kinks; } cases[] = {{0.5, 0.0995062946, {0.0}},
                                                                       {0.4, 0.1299157866, {-0.1, 0.1}}};
  for (const auto& c : cases) {
    // Whole receiver: the shadow edge 2·(±s/2) − x crosses a shooter edge at x = ±(0.5 − s)
    // (and likewise in y), so the integrand has kinks there and a fixed tensor rule converges
    // only algebraically: measured ~q^-2 (s = 0.5: 2.4e-3, 6.8e-4, 1.8e-4, 4.6e-5, 1.2e-5 at
    // q = 4..64; s = 0.4: 6.5e-6 at q = 64). It still converges.
    double e_prev = 1;
    for (int q : {4, 8, 16, 32, 64}) {
      const double e = std::fabs(plates(c.s, q, {}) - c.F);
      BOOST_TEST_MESSAGE("s " << c.s << " order " << q << " whole receiver: error " << e);
      if (q >= 16) BOOST_TEST(e < e_prev);
      e_prev = e;
    }
    BOOST_TEST(e_prev < 2e-5);
    // Split at the kink lines each part is analytic: spectral convergence to the 10 digits given
    // (measured 0.09950629459898 and 0.1299157866416 at q = 16, unchanged at q = 24).
    const double Fs = plates(c.s, 16, c.kinks), Fs24 = plates(c.s, 24, c.kinks);
    BOOST_TEST_MESSAGE("s " << c.s << " split at kinks: order 16 " << std::setprecision(13) << Fs << ", order 24 "
                            << Fs24 << " (reference " << c.F << ")");
    BOOST_TEST(std::fabs(Fs - c.F) < 1e-10);
    BOOST_TEST(std::fabs(Fs24 - Fs) < 1e-13);  // converged: what is left is the reference's rounding
  }
}

BOOST_AUTO_TEST_CASE(a_fully_shadowed_pair_is_exactly_zero) {
  ShadowScratch s;
  const Pg R = rect(-0.1, 0.1, -0.1, 0.1, 0, false), S = rect(-0.5, 0.5, -0.5, 0.5, 1, true);
  const Pg O = rect(-0.4, 0.4, -0.4, 0.4, 0.5, true);
  const std::vector<PolygonView> occ{O.view()};
  for (const Pg& rec : {R, Pg{{-0.1, -0.1, 0}, {0.1, -0.1, 0}, {0, 0.1, 0}}}) {
    const auto r = occluded_area_to_polygon(rec.view(), S.view(), occ, {.order = 6}, s);
    BOOST_REQUIRE(r.ok());
    BOOST_TEST(r->F == 0.0);
    BOOST_TEST(r->stats.covered == r->evaluations);
  }
  // A triangle receiver (fan / collapsed-square rule) without occluders: its area factor equals
  // the quad rule's on the same triangle split in two.
  const Pg T{{-0.5, -0.5, 0}, {0.5, -0.5, 0}, {0.5, 0.5, 0}};
  const auto a = occluded_area_to_polygon(T.view(), S.view(), {}, {.order = 20}, s);
  const Pg T1{{-0.5, -0.5, 0}, {0.5, -0.5, 0}, {0.5, 0.5, 0}, {0, 0, 0}};
  const auto b = occluded_area_to_polygon(T1.view(), S.view(), {}, {.order = 20}, s);
  BOOST_REQUIRE((a.ok() && b.ok()));
  BOOST_TEST(std::fabs(a->F - b->F) < 1e-12);
}

namespace {

partition::FrozenScene scene_of(const std::vector<Pg>& polys) {
  partition::FrozenScene sc;
  sc.corner_offset.push_back(0);
  for (const auto& p : polys) {
    Vec3 N, C;
    for (std::size_t k = 1; k + 1 < p.x.size(); ++k) N += cross(p.at(k) - p.at(0), p.at(k + 1) - p.at(0));
    for (std::size_t k = 0; k < p.x.size(); ++k) C += p.at(k) / static_cast<double>(p.x.size());
    const Vec3 n = normalize(N);
    sc.cx.push_back(C.x); sc.cy.push_back(C.y); sc.cz.push_back(C.z);
    sc.nx.push_back(n.x); sc.ny.push_back(n.y); sc.nz.push_back(n.z);
    sc.area.push_back(0.5 * length(N));
    for (std::size_t k = 0; k < p.x.size(); ++k) {
      sc.vx.push_back(p.x[k]); sc.vy.push_back(p.y[k]); sc.vz.push_back(p.z[k]);
    }
    sc.corner_offset.push_back(static_cast<std::uint32_t>(sc.vx.size()));
  }
  return sc;
}

/// `count` polygons in [-1.15, 1.15]³: random triangles, and axis-aligned squares on shared planes
/// z = k/4 (coplanar neighbours), every other one facing down when `some_down`, else all up.
std::vector<Pg> random_polygons(std::mt19937_64& rng, int count, bool some_down) {
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<Pg> polys;
  for (int i = 0; i < count; ++i) {
    const Vec3 c{U(rng), U(rng), U(rng)};
    const double r = 0.15;
    if (i % 2)
      polys.push_back(Pg{c + Vec3{r * U(rng), r * U(rng), r * U(rng)}, c + Vec3{r * U(rng), r * U(rng), r * U(rng)},
                         c + Vec3{r * U(rng), r * U(rng), r * U(rng)}});
    else {  // an axis-aligned square, some on shared planes (coplanar neighbours)
      const double z = std::round(c.z * 4) / 4;
      polys.push_back(rect(c.x - r, c.x + r, c.y - r, c.y + r, z, some_down && i % 4 == 0));
    }
  }
  return polys;
}

}  // namespace

BOOST_AUTO_TEST_CASE(shaft_culling_bvh_equals_brute_force_and_misses_no_occluder) {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> U(-1, 1);
  const std::vector<Pg> polys = random_polygons(rng, 400, true);
  const auto sc = scene_of(polys);
  auto bvh = ShaftBvh::build(sc);
  BOOST_REQUIRE(bvh.ok());
  std::uniform_int_distribution<std::uint32_t> I(0, static_cast<std::uint32_t>(polys.size() - 1));
  std::vector<std::uint32_t> a, b;
  ShadowScratch scratch;
  PatchShadowScratch patch_scratch;
  int shadowed_pairs = 0, pairs = 0;
  std::size_t total_candidates = 0;
  while (pairs < 60) {
    const std::uint32_t i = I(rng), j = I(rng);
    if (i == j) continue;
    const Vec3 x = sc.centroid(i), n = sc.normal(i);
    const PolygonView P = polys[j].view();
    const double F_un = point_to_polygon(x, n, P);
    if (!(F_un > 0)) continue;
    ++pairs;
    for (const Shaft& shaft : {point_shaft(x, n, P), polygon_shaft(polys[i].view(), P)}) {
      shaft_candidates_brute(sc, shaft, i, j, a);
      bvh->candidates(shaft, i, j, b);
      BOOST_TEST(a == b);
      BOOST_TEST(std::is_sorted(b.begin(), b.end()));
    }
    // Occluded F with every other patch vs with the candidates only: bit for bit, since every
    // non-candidate is clipped away by the exact code.
    std::vector<PolygonView> all, cand;
    for (std::uint32_t k = 0; k < polys.size(); ++k)
      if (k != i && k != j) all.push_back(polys[k].view());
    bvh->candidates(point_shaft(x, n, P), i, j, b);
    total_candidates += b.size();
    for (std::uint32_t k : b) cand.push_back(polys[k].view());
    const double F_all = occluded_point_to_polygon(x, n, P, all, scratch);
    BOOST_TEST(occluded_point_to_polygon(x, n, P, cand, scratch) == F_all);
    BOOST_TEST(occluded_point_to_patch(sc, *bvh, x, n, i, j, patch_scratch) == F_all);

    shadowed_pairs += F_all < F_un;
    // Points of the receiver against the polygon shaft's candidates.
    bvh->candidates(polygon_shaft(polys[i].view(), P), i, j, b);
    cand.clear();
    for (std::uint32_t k : b) cand.push_back(polys[k].view());
    const Pg& R = polys[i];
    for (int s = 0; s < 4; ++s) {
      const double w0 = 0.5 + 0.5 * U(rng), w1 = (1 - w0) * (0.5 + 0.5 * U(rng));
      const Vec3 y = R.at(0) * w0 + R.at(1) * w1 + R.at(2) * (1 - w0 - w1);
      BOOST_TEST(occluded_point_to_polygon(y, n, P, cand, scratch) == occluded_point_to_polygon(y, n, P, all, scratch));
    }
  }
  BOOST_TEST_MESSAGE("shaft culling: " << shadowed_pairs << " of " << pairs << " pairs shadowed, "
                                       << total_candidates / static_cast<double>(pairs) << " candidates per pair of "
                                       << polys.size() - 2 << ", " << bvh->node_count() << " BVH nodes");
  BOOST_TEST(shadowed_pairs > 10);  // the equality above is not vacuous
}

BOOST_AUTO_TEST_CASE(shaft_queries_are_thread_safe) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<Pg> polys;
  for (int i = 0; i < 500; ++i) {
    const Vec3 c{U(rng), U(rng), U(rng)};
    polys.push_back(Pg{c, c + Vec3{0.1 * U(rng), 0.1 * U(rng), 0.1 * U(rng)}, c + Vec3{0.1 * U(rng), 0.1 * U(rng), 0.1 * U(rng)}});
  }
  const auto sc = scene_of(polys);
  const auto bvh = ShaftBvh::build(sc);
  BOOST_REQUIRE(bvh.ok());
  std::vector<std::vector<std::uint32_t>> expect(64);
  for (std::uint32_t q = 0; q < 64; ++q)
    shaft_candidates_brute(sc, polygon_shaft(polys[q].view(), polys[q + 100].view()), q, q + 100, expect[q]);
  std::vector<int> bad(4, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      std::vector<std::uint32_t> got;
      for (int rep = 0; rep < 20; ++rep)
        for (std::uint32_t q = 0; q < 64; ++q) {
          bvh->candidates(polygon_shaft(polys[q].view(), polys[q + 100].view()), q, q + 100, got);
          bad[static_cast<std::size_t>(t)] += got != expect[q];
        }
    });
  for (auto& th : threads) th.join();
  for (int b : bad) BOOST_TEST(b == 0);
}

BOOST_AUTO_TEST_CASE(timing) {
  // Prints only when asked: CELLRAD_SHADOW_TIMING=1 ./build/tests/test_solver --run_test=shadows/timing
  if (!std::getenv("CELLRAD_SHADOW_TIMING")) return;
  // ns per occluded point factor, P the unit square, k random squares inside the shaft.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(-1, 1);
  ShadowScratch s;
  // k = -1: one occluder beside the shaft (culled by the clip); k = -2: one covering P.
  for (int k : {0, -1, -2, 1, 4, 16, 64}) {
    std::vector<Pg> o;
    if (k == -1) o.push_back(rect(0.6, 0.8, -0.1, 0.1, 0.5, false));
    if (k == -2) o.push_back(rect(-0.4, 0.4, -0.4, 0.4, 0.5, false));
    for (int i = 0; i < k; ++i) {
      const double h = 0.5 + 0.3 * U(rng), w = 0.05 + 0.05 * U(rng);
      const double cx = 0.35 * h * U(rng), cy = 0.35 * h * U(rng);
      o.push_back(rect(cx - w, cx + w, cy - w, cy + w, h, i % 2 == 0));
    }
    k = std::max(k, 1);
    std::vector<PolygonView> v;
    for (const auto& q : o) v.push_back(q.view());
    const int reps = 200000 / (k + 1);
    double sink = 0;
    ShadowStats st;
    const auto t0 = std::chrono::steady_clock::now();
    for (int r = 0; r < reps; ++r) {
      const Vec3 x{0.01 * (r % 7), 0.01 * (r % 5), 0};
      sink += occluded_point_to_polygon(x, kUp, kP.view(), v, s, &st);
    }
    const double ns = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / reps;
    std::printf("%zu occluders%s: %8.0f ns per call (%.1f pieces summed per call, F ~ %.4f)\n", o.size(),
                st.unoccluded == static_cast<unsigned>(reps) ? " (none in the shaft)"
                : st.covered == static_cast<unsigned>(reps) ? " (covering P)" : "",
                ns, static_cast<double>(st.pieces_summed) / reps, sink / reps);
  }
  // Through the shaft: a random 400-patch scene (as in the culling test), point to patch.
  std::vector<Pg> polys;
  for (int i = 0; i < 400; ++i) {
    const Vec3 c{U(rng), U(rng), U(rng)};
    const double r = 0.15;
    polys.push_back(i % 2 ? Pg{c + Vec3{r * U(rng), r * U(rng), r * U(rng)}, c + Vec3{r * U(rng), r * U(rng), r * U(rng)},
                               c + Vec3{r * U(rng), r * U(rng), r * U(rng)}}
                          : rect(c.x - r, c.x + r, c.y - r, c.y + r, std::round(c.z * 4) / 4, i % 4 == 0));
  }
  const auto sc = scene_of(polys);
  const auto bvh = ShaftBvh::build(sc);
  PatchShadowScratch ps;
  ShadowStats st;
  double sink = 0;
  const int reps = 200000;
  const auto t0 = std::chrono::steady_clock::now();
  for (int r = 0; r < reps; ++r) {
    const auto i = static_cast<std::uint32_t>((r * 7919LL) % 400), j = static_cast<std::uint32_t>((r * 104729LL + 13) % 400);
    if (i == j) continue;
    sink += occluded_point_to_patch(sc, *bvh, sc.centroid(i), sc.normal(i), i, j, ps, &st);
  }
  const double ns = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / reps;
  std::printf("point to patch in a 400-patch scene: %.0f ns per call (%.2f occluders in the shaft per call; "
              "unoccluded %llu, covered %llu, partial %llu; sum %.3f)\n", ns,
              static_cast<double>(st.occluders_in_shaft) / reps, static_cast<unsigned long long>(st.unoccluded),
              static_cast<unsigned long long>(st.covered), static_cast<unsigned long long>(st.partial), sink);
}

BOOST_AUTO_TEST_CASE(a_group_shaft_filtered_per_point_gives_each_points_candidates_and_factor) {
  // The solver's rows: one points_shaft per group of receivers, then each point shaft tested
  // against the group's candidates only (ShaftBvh::filter). Every filtered candidate is one of
  // the point's own, and the occluded factor is the same bit for bit.
  std::mt19937_64 rng(7);
  const std::vector<Pg> polys = random_polygons(rng, 300, false);  // squares all facing +z: one normal
  const auto sc = scene_of(polys);
  auto bvh = ShaftBvh::build(sc);
  BOOST_REQUIRE(bvh.ok());
  ShadowScratch scratch;
  std::vector<std::uint32_t> group_c, own, filtered, brute;
  int compared = 0, shadowed = 0, rejected_by_group = 0;
  for (std::uint32_t j = 1; j < polys.size(); j += 7) {
    const PolygonView P = polys[j].view();
    for (const std::uint32_t stride : {1u, 2u}) {  // every patch, or the squares only (one normal)
      std::vector<Vec3> xs, ns;
      std::vector<std::uint32_t> ids;
      for (std::uint32_t i = (j * 13) % 200; i < polys.size() && ids.size() < 16; i += stride) {
        if (i == j || !(point_to_polygon(sc.centroid(i), sc.normal(i), P) > 0)) continue;
        ids.push_back(i);
        xs.push_back(sc.centroid(i));
        ns.push_back(sc.normal(i));
      }
      if (ids.empty()) continue;
      Shaft group;
      points_shaft(xs, ns, P, group);
      bvh->candidates(group, j, j, group_c);
      shaft_candidates_brute(sc, group, j, j, brute);  // the tree walk (plane masking) = every box tested
      BOOST_TEST(group_c == brute);
      for (std::size_t q = 0; q < ids.size(); ++q) {
        const Shaft ps = point_shaft(xs[q], ns[q], P);
        bvh->candidates(ps, ids[q], j, own);
        bvh->filter(ps, group_c, ids[q], j, filtered);
        for (const auto k : filtered) BOOST_TEST(std::binary_search(own.begin(), own.end(), k));
        rejected_by_group += static_cast<int>(own.size() - filtered.size());
        std::vector<PolygonView> a, b;
        for (const auto k : own) a.push_back(polys[k].view());
        for (const auto k : filtered) b.push_back(polys[k].view());
        const double Fa = occluded_point_to_polygon(xs[q], ns[q], P, a, scratch);
        BOOST_TEST(occluded_point_to_polygon(xs[q], ns[q], P, b, scratch) == Fa);
        shadowed += Fa < point_to_polygon(xs[q], ns[q], P);
        ++compared;
      }
    }
  }
  BOOST_TEST_MESSAGE("group shafts: " << compared << " points, " << shadowed << " shadowed, " << rejected_by_group
                                      << " point candidates the group shaft left out");
  BOOST_TEST(compared > 300);
  BOOST_TEST(shadowed > 30);  // the comparison is not only between empty sets
}

BOOST_AUTO_TEST_CASE(an_occluder_hiding_the_shooter_from_the_whole_receiver_gives_zero_everywhere) {
  // Receiver [0, 0.2]² at z = 0 (up), shooter [0.4, 0.6]² at z = 1 (down), occluder at z = 0.5.
  // Every corner-to-corner segment meets z = 0.5 in [0.2, 0.4]²: an occluder [0.15, 0.45]² hides
  // the pair with a margin, [0.21, 0.45]² (an edge 0.01 inside that square) does not.
  const Pg R = rect(0, 0.2, 0, 0.2, 0, false), S = rect(0.4, 0.6, 0.4, 0.6, 1, true);
  const Pg hide = rect(0.15, 0.45, 0.15, 0.45, 0.5, false), part = rect(0.21, 0.45, 0.15, 0.45, 0.5, false);
  BOOST_TEST(occluder_hides_pair(R.view(), S.view(), hide.view()));
  BOOST_TEST(!occluder_hides_pair(R.view(), S.view(), part.view()));
  BOOST_TEST(occluder_hides_pair(S.view(), R.view(), hide.view()));  // the roles swapped
  BOOST_TEST(occluder_hides_point(R.at(2), kUp, S.view(), hide.view()));
  BOOST_TEST(occluder_hides_point(R.at(2), kUp, S.view(), part.view()));   // from this corner it does
  BOOST_TEST(!occluder_hides_point(R.at(0), kUp, S.view(), part.view()));  // from this one not
  // What it promises: the exact point factor is 0 at every point of R, and not with `part`.
  ShadowScratch s;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(0, 0.2);
  const std::vector<PolygonView> occ{hide.view()}, occ_part{part.view()};
  bool part_partial = false;
  for (int k = 0; k < 200; ++k) {
    const Vec3 x{U(rng), U(rng), 0};
    BOOST_TEST(occluded_point_to_polygon(x, kUp, S.view(), occ, s) == 0.0);
    part_partial = part_partial || occluded_point_to_polygon(x, kUp, S.view(), occ_part, s) > 0;
  }
  BOOST_TEST(part_partial);
  // The solver's pre-test (one segment, no margin) passes wherever the test passes, and fails
  // where that segment misses the occluder.
  int pre_only = 0, hidden = 0;
  for (int k = 0; k < 400; ++k) {
    const Vec3 x{U(rng) * 3 - 0.2, U(rng) * 3 - 0.2, 0};
    for (const Pg* q : {&hide, &part}) {
      const bool full = occluder_hides_point(x, kUp, S.view(), q->view());
      const bool pre = HidePretest(q->view()).may_hide(x, S.at(0));
      BOOST_TEST((!full || pre));
      pre_only += pre && !full;
      hidden += full;
    }
  }
  BOOST_TEST(hidden > 0);
  BOOST_TEST(pre_only > 0);
  BOOST_TEST(!HidePretest(hide.view()).may_hide({0.9, 0.9, 0}, S.at(0)));  // beside the occluder
  // The shooter wholly on one side of the occluder's plane, or not (a shooter crossing z = 0.5).
  BOOST_TEST(HidePretest(hide.view()).may_hide_from(S.view()));
  const Pg crossing = rect(0.4, 0.6, 0.4, 0.6, 0.5, true);  // in the occluder's plane
  BOOST_TEST(!HidePretest(hide.view()).may_hide_from(crossing.view()));
  BOOST_TEST(!occluder_hides_point(R.at(2), kUp, crossing.view(), hide.view()));
  // An occluder beside the segments, or on the receiver's side of nothing, hides nothing.
  BOOST_TEST(!occluder_hides_pair(R.view(), S.view(), rect(1, 2, 1, 2, 0.5, false).view()));
}

namespace {

/// A random convex polygon: 3..6 corners on an ellipse-like loop around `c` in the plane spanned
/// by u, v (counter-clockwise about u × v), radius up to `r`.
Pg random_convex(std::mt19937_64& rng, const Vec3& c, const Vec3& u, const Vec3& v, double r) {
  std::uniform_real_distribution<double> U(0, 1);
  const int n = 3 + static_cast<int>(U(rng) * 4);
  std::vector<double> a(n);
  for (auto& t : a) t = U(rng) * 2 * pi;
  std::sort(a.begin(), a.end());
  const double rx = r * (0.3 + 0.7 * U(rng)), ry = r * (0.3 + 0.7 * U(rng));
  Pg p;
  for (const double t : a) p.add(c + u * (rx * std::cos(t)) + v * (ry * std::sin(t)));
  return p;
}

Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> N(0, 1);
  while (true) {
    const Vec3 d{N(rng), N(rng), N(rng)};
    if (length(d) > 1e-3) return normalize(d);
  }
}

}  // namespace

BOOST_AUTO_TEST_CASE(penumbra_and_umbra_bounds_agree_with_the_clip_on_random_triples) {
  // Random shooter S (facing down from z ~ 1), occluder O (any orientation, between), receiver
  // point x (any normal facing S). Whenever x lies outside O's penumbra planes, the clip with O
  // finds no shadow (F is the kernel's, bit for bit); whenever the umbra test (the solver's:
  // pretest, then occluder_hides_point with the margin) says covered, the clip finds 0.
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> U(-1, 1);
  ShadowScratch scratch;
  const double diag = 4, eps = 1e-10 * diag, slack = 1e-8 * diag;
  int outside = 0, inside_shadowed = 0, inside_lit = 0, covered = 0, partial_in = 0, box_hidden = 0, box_not_hidden = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const Vec3 nS = normalize(Vec3{0.3 * U(rng), 0.3 * U(rng), -1});
    const Vec3 uS = normalize(cross(nS, Vec3{1, 0, 0})), vS = cross(nS, uS);
    const Pg S = random_convex(rng, {0.5 * U(rng), 0.5 * U(rng), 1}, uS, vS, 0.6);  // uS × vS = nS
    const Vec3 nO = random_unit(rng), uO = normalize(cross(nO, random_unit(rng))), vO = cross(nO, uO);
    const Pg O = random_convex(rng, {0.6 * U(rng), 0.6 * U(rng), 0.5 + 0.3 * U(rng)}, uO, vO, 0.4);
    Vec3 cS;
    for (std::size_t k = 0; k < S.x.size(); ++k) cS += S.at(k) / static_cast<double>(S.x.size());
    std::vector<SidePlane> planes;
    if (!penumbra_planes(S.view(), nS, cS, O.view(), eps, planes)) {
      // O has no corner in front of S's plane: it must never shadow a point in front of S.
      const Vec3 x{U(rng), U(rng), -0.2};
      BOOST_TEST(occ(x, kUp, S, {O}) == point_to_polygon(x, kUp, S.view()));
      continue;
    }
    const HidePretest pre(O.view());
    const bool may_hide = pre.may_hide_from(S.view());
    for (int k = 0; k < 20; ++k) {
      const Vec3 x{1.5 * U(rng), 1.5 * U(rng), 0.6 * U(rng) - 0.1};
      Vec3 n = random_unit(rng);
      if (dot(n, cS - x) < 0) n = n * -1.0;
      const double F = point_to_polygon(x, n, S.view());
      if (!(F > 0)) continue;
      ShadowStats st;
      const double Fo = occ(x, n, S, {O}, &st);
      if (outside_penumbra(planes, x, slack)) {
        ++outside;
        BOOST_TEST((st.last == ShadowOutcome::Unoccluded && Fo == F));
      } else {
        (Fo < F ? inside_shadowed : inside_lit)++;
        partial_in += st.last == ShadowOutcome::Partial;
      }
      // The solver's precomputed umbra test answers as occluder_hides_point does.
      const bool hid = occluder_hides_point(x, n, S.view(), O.view(), 2 * eps);
      BOOST_TEST(HideTest(S.view(), O.view()).hides(x, n, 2 * eps) == hid);
      {
        // A box whose hull is hidden as a whole hides each of its points: x and the far corner
        // (a box of 1e-9 when x is hidden, else of 0.05, so both answers occur).
        const Vec3 far = x + (hid ? Vec3{1e-9, 1e-9, 1e-9} : Vec3{0.05, 0.05, 0.05});
        const Vec3 box[2] = {x, far};
        if (occluder_hides_points(box, n, S.view(), O.view(), 2 * eps)) {
          ++box_hidden;
          BOOST_TEST(hid);
          BOOST_TEST(occluder_hides_point(far, n, S.view(), O.view(), 2 * eps));
        } else if (hid) {
          ++box_not_hidden;
        }
      }
      if (may_hide && pre.may_hide(x, S.at(0)) && hid) {
        ++covered;
        BOOST_TEST((st.last == ShadowOutcome::Covered && Fo == 0.0));
      }
    }
  }
  BOOST_TEST_MESSAGE("outside " << outside << ", inside shadowed " << inside_shadowed << ", inside lit "
                                << inside_lit << ", covered " << covered << ", boxes hidden " << box_hidden
                                << ", tiny boxes of hidden points not hidden " << box_not_hidden);
  // Every class occurs, and the bound is not trivial: most shadowed points are inside, and a
  // good share of the points the clip finds lit are outside (the planes do separate).
  BOOST_TEST(outside > 5000);
  BOOST_TEST(inside_shadowed > 1000);
  BOOST_TEST(partial_in > 500);
  BOOST_TEST(covered > 50);
  BOOST_TEST(box_hidden > 50);  // the implication above was tested, not vacuous
}

BOOST_AUTO_TEST_CASE(penumbra_planes_of_a_square_occluder_are_the_separating_planes) {
  // Shooter [-0.5, 0.5]² at z = 1 (down), occluder [-0.1, 0.1]² at z = 0.5 (up): O's plane and
  // the planes through an edge of one and the opposite edge of the other (e.g. through y = 0.1
  // at z = 0.5 and y = -0.5 at z = 1). The point below the centre is in the umbra's cone, a point
  // far to the side, or above the occluder's plane, is outside.
  const Pg S = rect(-0.5, 0.5, -0.5, 0.5, 1, true), O = rect(-0.1, 0.1, -0.1, 0.1, 0.5, false);
  std::vector<SidePlane> planes;
  BOOST_REQUIRE(penumbra_planes(S.view(), {0, 0, -1}, {0, 0, 1}, O.view(), 1e-10, planes));
  BOOST_TEST(planes.size() >= 5u);
  const double slack = 1e-8;
  BOOST_TEST(!outside_penumbra(planes, {0, 0, 0}, slack));
  BOOST_TEST(outside_penumbra(planes, {0, 0, 0.7}, slack));  // above O's plane, on S's side
  // The separating plane through y = 0.1, z = 0.5 and y = -0.5, z = 1 meets z = 0 at y = 0.7:
  // points beyond it see all of S past O; points just inside do not.
  BOOST_TEST(outside_penumbra(planes, {0, 0.7 + 1e-6, 0}, slack));
  BOOST_TEST(!outside_penumbra(planes, {0, 0.7 - 1e-6, 0}, slack));
  ShadowScratch sc;
  const std::vector<PolygonView> v{O.view()};
  BOOST_TEST(occluded_point_to_polygon({0, 0.7 - 1e-3, 0}, kUp, S.view(), v, sc) <
             point_to_polygon({0, 0.7 - 1e-3, 0}, kUp, S.view()));
  // Boxes: one wholly beyond that plane (at z = -0.01 it passes y = 0.712) is outside, one
  // straddling it is not.
  BOOST_TEST(box_outside_penumbra(planes, {-0.1, 0.75, -0.01}, {0.1, 0.9, 0}, slack));
  BOOST_TEST(!box_outside_penumbra(planes, {-0.1, 0.65, -0.01}, {0.1, 0.9, 0}, slack));
  // An occluder behind the shooter's plane (above it) has no bound: it cannot block.
  std::vector<SidePlane> none;
  BOOST_TEST(!penumbra_planes(S.view(), {0, 0, -1}, {0, 0, 1}, rect(-0.1, 0.1, -0.1, 0.1, 1.5, false).view(), 1e-10,
                              none));
  BOOST_TEST(none.empty());
}

BOOST_AUTO_TEST_CASE(a_box_of_receivers_is_hidden_as_a_whole_only_when_all_its_points_are) {
  // Shooter [0.4, 0.6]² at z = 1 (down), occluder [0.15, 0.45]² at z = 0.5: it hides the shooter
  // from all of [0, 0.2]² at z = 0 (the segments' crossings lie in [0.2, 0.4]²), not from
  // [0, 0.4]² (from x > 0.3 the segment to the corner (0.6, 0.6) passes beyond 0.45).
  const Pg S = rect(0.4, 0.6, 0.4, 0.6, 1, true), Q = rect(0.15, 0.45, 0.15, 0.45, 0.5, false);
  const Vec3 in[4] = {{0, 0, 0}, {0.2, 0, 0}, {0, 0.2, 0}, {0.2, 0.2, 0}};
  const Vec3 out[4] = {{0, 0, 0}, {0.4, 0, 0}, {0, 0.4, 0}, {0.4, 0.4, 0}};
  BOOST_TEST(occluder_hides_points(in, kUp, S.view(), Q.view(), 0));
  BOOST_TEST(!occluder_hides_points(out, kUp, S.view(), Q.view(), 0));
  // And the clip agrees: 0 everywhere in the first box, light somewhere in the second.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(0, 1);
  bool lit = false;
  for (int k = 0; k < 300; ++k) {
    BOOST_TEST(occ({0.2 * U(rng), 0.2 * U(rng), 0}, kUp, S, {Q}) == 0.0);
    lit = lit || occ({0.3 + 0.1 * U(rng), 0.3 + 0.1 * U(rng), 0}, kUp, S, {Q}) > 0;
  }
  BOOST_TEST(lit);
}

BOOST_AUTO_TEST_CASE(a_face_polygon_casts_the_shadow_of_its_patches) {
  // An input face [-0.3, 0.3]² at z = 0.5 split into 3 × 3 patches (one source face): the
  // occluder set holds it as one polygon, and its shadow equals the patches' shadow (to rounding)
  // at random points below, partial and covered alike; a face whose patches leave a hole is kept
  // as its patches.
  std::vector<Pg> polys;
  std::vector<std::uint32_t> face;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      polys.push_back(rect(-0.3 + 0.2 * a, -0.1 + 0.2 * a, -0.3 + 0.2 * b, -0.1 + 0.2 * b, 0.5, false));
      face.push_back(0);
    }
  for (int a = 0; a < 3; ++a)  // face 1: an L of three patches at z = 0.3 (not its hull)
    for (int b = 0; b < 2; ++b)
      if (a == 0 || b == 0) {
        polys.push_back(rect(0.5 + 0.1 * a, 0.6 + 0.1 * a, 0.1 * b, 0.1 + 0.1 * b, 0.3, false));
        face.push_back(1);
      }
  auto sc = scene_of(polys);
  sc.source_face = face;
  std::vector<std::uint32_t> all(polys.size());
  std::iota(all.begin(), all.end(), 0u);
  auto bvh = ShaftBvh::build(sc, all);
  BOOST_REQUIRE(bvh.ok());
  auto set = OccluderSet::build(sc, *bvh, all);
  BOOST_REQUIRE(set.ok());
  BOOST_TEST(set->faces() == 1u);
  BOOST_TEST(set->size() == 1u + 4u);  // the face, and face 1's four patches
  const PolygonView hull = set->polygon(0);
  BOOST_TEST(hull.count == 4u);
  std::vector<PolygonView> patches;
  for (std::size_t k = 0; k < 9; ++k) patches.push_back(polys[k].view());
  const std::vector<PolygonView> one{hull};
  const Pg S = rect(-0.5, 0.5, -0.5, 0.5, 1, true);
  ShadowScratch s1, s2;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(-1, 1);
  int partial = 0, covered = 0;
  double worst = 0;
  for (int k = 0; k < 2000; ++k) {
    const Vec3 x{U(rng), U(rng), 0.4 * U(rng) - 0.1};
    ShadowStats a, b;
    const double Fp = occluded_point_to_polygon(x, kUp, S.view(), patches, s1, &a);
    const double Ff = occluded_point_to_polygon(x, kUp, S.view(), one, s2, &b);
    BOOST_TEST((a.last == ShadowOutcome::Covered) == (b.last == ShadowOutcome::Covered));
    worst = std::max(worst, std::fabs(Fp - Ff) / std::max(point_to_polygon(x, kUp, S.view()), 1e-300));
    partial += b.last == ShadowOutcome::Partial;
    covered += b.last == ShadowOutcome::Covered;
  }
  BOOST_TEST_MESSAGE("face vs patches: worst change relative to the unoccluded F " << worst);
  BOOST_TEST(worst < 1e-12);
  BOOST_TEST(partial > 500);
  BOOST_TEST(covered > 20);
}

namespace {

/// The faces of the box [lo, hi] turned by `angle` about z through the origin, outward, each
/// counter-clockwise about its outward normal; `skip_bottom` leaves out the face z = lo.z.
std::vector<Pg> box_faces(const Vec3& lo, const Vec3& hi, double angle, bool skip_bottom) {
  const double c = std::cos(angle), s = std::sin(angle);
  auto P = [&](double x, double y, double z) { return Vec3{c * x - s * y, s * x + c * y, z}; };
  const double X[2] = {lo.x, hi.x}, Y[2] = {lo.y, hi.y}, Z[2] = {lo.z, hi.z};
  auto v = [&](int i, int j, int k) { return P(X[i], Y[j], Z[k]); };
  std::vector<Pg> f;
  f.push_back(Pg{v(0, 0, 1), v(1, 0, 1), v(1, 1, 1), v(0, 1, 1)});  // +z
  if (!skip_bottom) f.push_back(Pg{v(0, 0, 0), v(0, 1, 0), v(1, 1, 0), v(1, 0, 0)});  // -z
  f.push_back(Pg{v(0, 0, 0), v(1, 0, 0), v(1, 0, 1), v(0, 0, 1)});  // -y
  f.push_back(Pg{v(1, 1, 0), v(0, 1, 0), v(0, 1, 1), v(1, 1, 1)});  // +y
  f.push_back(Pg{v(0, 1, 0), v(0, 0, 0), v(0, 0, 1), v(0, 1, 1)});  // -x
  f.push_back(Pg{v(1, 0, 0), v(1, 1, 0), v(1, 1, 1), v(1, 0, 1)});  // +x
  return f;
}

/// The occluder set of `faces` (each its own patch, all occluders).
OccluderSet occluders_of(const std::vector<Pg>& faces) {
  const auto sc = scene_of(faces);
  std::vector<std::uint32_t> all(faces.size());
  std::iota(all.begin(), all.end(), 0u);
  auto bvh = ShaftBvh::build(sc, all);
  BOOST_REQUIRE(bvh.ok());
  auto set = OccluderSet::build(sc, *bvh, all);
  BOOST_REQUIRE(set.ok());
  return std::move(*set);
}

}  // namespace

BOOST_AUTO_TEST_CASE(a_convex_blockers_back_facets_add_nothing_to_its_shadow) {
  // Boxes as occluder polygons: closed, open at the bottom (standing on z = 0), axis-aligned and
  // turned. Each is one blocker; seen from random points, the clip of the facets drop_back_facets
  // keeps equals the clip of all of them to 1e-14 (1e-13 of the unoccluded F), and it drops some. Below
  // the open box's floor plane the missing bottom is in front of x: nothing may be dropped there
  // (the open box's shadow from below is its sides and top, seen through the hole).
  for (const double angle : {0.0, 0.37}) {
    for (const bool open : {false, true}) {
      const auto faces = box_faces({-0.2, -0.15, 0.0}, {0.25, 0.2, 0.3}, angle, open);
      const OccluderSet occ = occluders_of(faces);
      const OccluderSet* set = &occ;
      std::vector<std::uint32_t> all(faces.size());
      std::iota(all.begin(), all.end(), 0u);
      BOOST_TEST(set->blockers() == 1u);
      for (std::uint32_t o = 0; o < set->size(); ++o) BOOST_TEST(set->blocker_of(o) == 0);
      std::mt19937_64 rng(11);
      std::uniform_real_distribution<double> U(-1, 1);
      ShadowScratch s1, s2;
      int dropped = 0, shadowed = 0, below = 0, hidden = 0, edge_hidden = 0;
      double worst = 0, worst_rel = 0;
      for (int k = 0; k < 3000; ++k) {
        // The shooter: a square facing down above the box; x anywhere around it, on the floor
        // plane z = 0 for a third of the points, below it for a tenth.
        const double h = 0.6 + 0.3 * (U(rng) + 1), a = U(rng), b = U(rng), r = 0.1 + 0.2 * (U(rng) + 1);
        const Pg S = rect(a - r, a + r, b - r, b + r, h, true);
        Vec3 x{1.2 * U(rng), 1.2 * U(rng), 0.4 * U(rng) + 0.2};
        if (k % 3 == 0) x.z = 0;
        if (k % 10 == 1) x = {0.1 * U(rng), 0.1 * U(rng), -0.05 * (U(rng) + 1.5)};
        const Vec3 n = normalize(Vec3{0.3 * U(rng), 0.3 * U(rng), 1});
        std::vector<std::uint32_t> ids(all);
        std::vector<PolygonView> polys;
        for (const auto o : all) polys.push_back(set->polygon(o));
        const std::vector<PolygonView> every = polys;
        set->drop_back_facets(x, S.view(), ids, polys);
        ShadowStats st;
        const double Fa = occluded_point_to_polygon(x, n, S.view(), every, s1, &st);
        const double Fd = occluded_point_to_polygon(x, n, S.view(), polys, s2);
        const double F0 = point_to_polygon(x, n, S.view());
        if (x.z < 0 && open) {
          BOOST_TEST(polys.size() == every.size());
          below += 1;
        }
        dropped += polys.size() < every.size();
        // The blocker's umbra: where it hides S, the clip of all facets finds (next to) nothing,
        // also where no single facet hides S (at the box's edges).
        if (set->blocker_hides(0, x, S.view(), 1e-9)) {
          ++hidden;
          BOOST_TEST(Fa <= 1e-12 * F0);
          edge_hidden += std::none_of(every.begin(), every.end(),
                                      [&](const PolygonView& q) { return occluder_hides_point(x, n, S.view(), q); });
        }
        shadowed += st.last != ShadowOutcome::Unoccluded;
        worst = std::max(worst, std::fabs(Fa - Fd));
        if (F0 > 0) worst_rel = std::max(worst_rel, std::fabs(Fa - Fd) / F0);
      }
      BOOST_TEST_MESSAGE("box angle " << angle << (open ? " open" : " closed") << ": dropped at " << dropped
                                      << " points, shadowed " << shadowed << ", worst change " << worst << ", / F " << worst_rel
                                      << ", hidden by the blocker " << hidden << " (" << edge_hidden
                                      << " by no single facet)");
      BOOST_TEST(hidden > 20);
      BOOST_TEST(edge_hidden > 0);
      BOOST_TEST(worst <= 1e-14);
      BOOST_TEST(worst_rel <= 1e-13);
      BOOST_TEST(dropped > 1000);
      BOOST_TEST(shadowed > 500);
      BOOST_TEST((!open || below > 100));
    }
  }
}

BOOST_AUTO_TEST_CASE(groups_that_do_not_bound_a_convex_solid_are_not_blockers) {
  // A box missing two adjacent faces (its rim is one loop that is not planar), an L of two boxes
  // glued along a face (not convex: every face is kept, but the glued faces double their
  // edges), and an inward-facing box (every corner in front of the faces' planes).
  auto no_blocker = [](const std::vector<Pg>& faces) { return occluders_of(faces).blockers() == 0; };
  auto two_missing = box_faces({0, 0, 0}, {1, 1, 1}, 0, true);
  two_missing.pop_back();  // and +x
  BOOST_TEST(no_blocker(two_missing));
  auto l_shape = box_faces({0, 0, 0}, {1, 1, 1}, 0, false);
  const auto second = box_faces({1, 0, 0}, {2, 1, 0.5}, 0, false);
  l_shape.insert(l_shape.end(), second.begin(), second.end());
  BOOST_TEST(no_blocker(l_shape));
  std::vector<Pg> inward;
  for (const Pg& f : box_faces({0, 0, 0}, {1, 1, 1}, 0.2, false)) {
    Pg r;
    for (std::size_t k = f.x.size(); k-- > 0;) r.add(f.at(k));
    inward.push_back(r);
  }
  BOOST_TEST(no_blocker(inward));
  BOOST_TEST(!no_blocker(box_faces({0, 0, 0}, {1, 1, 1}, 0.2, false)));  // the same box outward is one
}

BOOST_AUTO_TEST_CASE(a_blockers_penumbra_test_never_drops_a_polygon_that_shadows_the_point) {
  // The node test of the occluder hierarchy: random boxes (closed or open at the bottom, turned),
  // random shooters facing them and random points. Wherever the blocker's planes put x outside
  // its penumbra, each of its polygons alone leaves the shooter unoccluded from x (the clip finds
  // no shadow), and the test does drop a good share of the points; wherever x is outside a
  // member's own planes too, nothing changes for it.
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> U(-1, 1);
  ShadowScratch s1;
  int outside = 0, inside_shadowed = 0, total = 0;
  for (int t = 0; t < 40; ++t) {
    const Vec3 lo{0.3 * U(rng), 0.3 * U(rng), 0.0};
    const Vec3 hi = lo + Vec3{0.1 + 0.2 * (U(rng) + 1), 0.1 + 0.2 * (U(rng) + 1), 0.1 + 0.2 * (U(rng) + 1)};
    const auto faces = box_faces(lo, hi, 0.5 * U(rng), t % 2 == 1);
    const OccluderSet occ = occluders_of(faces);
    const OccluderSet* set = &occ;
    std::vector<std::uint32_t> all(faces.size());
    std::iota(all.begin(), all.end(), 0u);
    BOOST_REQUIRE(set->blockers() == 1u);
    for (int u = 0; u < 10; ++u) {
      // A shooter above, facing down, tilted a little.
      const Vec3 c{U(rng), U(rng), 1.0 + 0.5 * (U(rng) + 1)};
      const double r = 0.05 + 0.3 * (U(rng) + 1);
      const Vec3 tilt{0.2 * U(rng), 0.2 * U(rng), 0};
      const Pg S{c + Vec3{-r, -r, 0} + tilt * -r, c + Vec3{-r, r, 0} + tilt * r, c + Vec3{r, r, 0} + tilt * r,
                 c + Vec3{r, -r, 0} + tilt * -r};
      Vec3 N;
      for (std::size_t k = 1; k + 1 < 4; ++k) N += cross(S.at(k) - S.at(0), S.at(k + 1) - S.at(0));
      const Vec3 nS = normalize(N), cS = (S.at(0) + S.at(1) + S.at(2) + S.at(3)) / 4.0;
      std::vector<SidePlane> planes;
      if (!blocker_penumbra_planes(S.view(), nS, cS, set->blocker_corners(0), set->blocker_edges(0),
                                   set->blocker_normals(0), 1e-12, planes))
        continue;
      for (int k = 0; k < 50; ++k) {
        const Vec3 x{0.8 * U(rng), 0.8 * U(rng), 0.5 * (U(rng) + 1) * 0.6};
        const Vec3 n = normalize(Vec3{0.3 * U(rng), 0.3 * U(rng), 1});
        ++total;
        if (!outside_penumbra(planes, x, 1e-8)) {
          for (const auto o : all)
            inside_shadowed += occluded_point_to_polygon(x, n, S.view(), std::vector<PolygonView>{set->polygon(o)}, s1) <
                               point_to_polygon(x, n, S.view());
          continue;
        }
        ++outside;
        for (const auto o : all) {
          ShadowStats st;
          const double F = occluded_point_to_polygon(x, n, S.view(), std::vector<PolygonView>{set->polygon(o)}, s1, &st);
          BOOST_TEST(F == point_to_polygon(x, n, S.view()));
          BOOST_TEST((st.last == ShadowOutcome::Unoccluded));
        }
      }
    }
  }
  BOOST_TEST_MESSAGE("blocker penumbra: " << outside << " of " << total << " points outside, " << inside_shadowed
                                          << " (point, polygon) shadows inside");
  BOOST_TEST(outside > total / 4);
  BOOST_TEST(inside_shadowed > 1000);
}

BOOST_AUTO_TEST_SUITE_END()
