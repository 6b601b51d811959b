// `solve --shadows exact`: the standard solver with exact shadows, against closed forms built from
// the analytic kernel, and against ray shadows where nothing occludes.
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/form_factor.h>
#include <cellrad/solver/shaft.h>
#include <cellrad/solver/solve.h>
#include <cellrad/solver/view_factor_matrix.h>
#include <cellrad/testing/files.h>

#include <boost/test/unit_test.hpp>

#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

using namespace cellrad;

namespace {

/// Emitter (E = 1, facing down) at z = 1 over a receiver (ρ = 0.5, facing up) at z = 0, both
/// unit squares centred on the z axis; with `occluder` > 0, a black double-sided square of that
/// side midway, centred. Whole faces as patches.
std::string plates(double occluder) {
  std::ostringstream o;
  o.precision(17);
  o << "mtllib plates.mtl\n"
    << "v -0.5 -0.5 0\nv 0.5 -0.5 0\nv 0.5 0.5 0\nv -0.5 0.5 0\n"
    << "v -0.5 -0.5 1\nv 0.5 -0.5 1\nv 0.5 0.5 1\nv -0.5 0.5 1\n"
    << "usemtl receiver\nf 1 2 3 4\nusemtl light\nf 8 7 6 5\n";
  if (occluder > 0) {
    const double h = occluder / 2;
    o << "v " << -h << " " << -h << " 0.5\nv " << h << " " << -h << " 0.5\nv " << h << " " << h << " 0.5\nv " << -h << " " << h
      << " 0.5\n"
      << "usemtl black\nf 9 10 11 12\nf 12 11 10 9\n";
  }
  return o.str();
}

const char* kPlatesMtl = "newmtl receiver\nKd 0.5 0.5 0.5\nnewmtl light\nKd 0 0 0\nKe 1 1 1\nnewmtl black\nKd 0 0 0\n";

partition::FrozenScene prepared(const std::string& name, const std::string& obj) {
  testing::write_file("plates.mtl", kPlatesMtl);
  const auto path = testing::write_file(name, obj);
  auto p = pipeline::prepare(path, {.patch_size = 0, .partitions = 1});
  BOOST_REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().to_string()));
  return std::move(p->scene);
}

solver::Solution solved(const partition::FrozenScene& s, solver::Shadows shadows, double tol = 1e-12) {
  auto sol = solver::solve(s, {.method = solver::Method::Standard, .shooting = {.tolerance = tol, .shadows = shadows}});
  BOOST_REQUIRE_MESSAGE(sol.ok(), (sol.ok() ? std::string() : sol.error().to_string()));
  return std::move(*sol);
}

/// The receiver's patch: the one whose centroid is at z = 0.
std::size_t receiver(const partition::FrozenScene& s) {
  for (std::size_t i = 0; i < s.size(); ++i)
    if (std::fabs(s.cz[i] + s.origin.z) < 1e-12) return i;
  BOOST_FAIL("no receiver");
  return 0;
}

/// The square of side a centred on the axis at z = 1 (counter-clockwise seen from below: its
/// front faces the receiver), recentred like the frozen scene.
double point_to_square(const partition::FrozenScene& s, double a) {
  const double h = a / 2;
  double x[4] = {-h, -h, h, h}, y[4] = {-h, h, h, -h}, z[4] = {1, 1, 1, 1};
  for (int k = 0; k < 4; ++k) {
    x[k] -= s.origin.x;
    y[k] -= s.origin.y;
    z[k] -= s.origin.z;
  }
  return solver::point_to_polygon(Vec3{0, 0, 0} - s.origin, {0, 0, 1}, {x, y, z, 4});
}

}  // namespace

BOOST_AUTO_TEST_SUITE(exact_shadows_solve)

BOOST_AUTO_TEST_CASE(a_centred_occluder_removes_its_shadow_exactly) {
  // A 0.25 square midway casts, from the receiver's centre, a 0.5 square on the emitter: the
  // receiver gets ρ E (F(unit square) − F(0.5 square)). One centroid ray says 0.
  const auto s = prepared("plates_occ.obj", plates(0.25));
  const auto r = receiver(s);
  const double expect = 0.5 * (point_to_square(s, 1.0) - point_to_square(s, 0.5));
  BOOST_REQUIRE(expect > 0.05);
  const auto exact = solved(s, solver::Shadows::Exact);
  const auto ray = solved(s, solver::Shadows::Ray);
  BOOST_TEST(std::fabs(exact.radiosity[0][r] - expect) <= 1e-12 * expect,
             exact.radiosity[0][r] << " vs " << expect);
  BOOST_TEST(ray.radiosity[0][r] == 0.0);  // the sampled answer this replaces
  BOOST_TEST(exact.stats.shadow_partial >= 1u);
}

BOOST_AUTO_TEST_CASE(an_occluder_hiding_the_whole_shooter_gives_exactly_zero) {
  // A 0.6 square midway hides the unit emitter from the receiver's centre (its shadow is 1.2).
  const auto s = prepared("plates_cover.obj", plates(0.6));
  const auto exact = solved(s, solver::Shadows::Exact);
  BOOST_TEST(exact.radiosity[0][receiver(s)] == 0.0);
  BOOST_TEST(exact.stats.shadow_covered >= 1u);
}

BOOST_AUTO_TEST_CASE(without_occluders_exact_and_ray_shadows_agree) {
  const auto s = prepared("plates_free.obj", plates(0));
  const auto exact = solved(s, solver::Shadows::Exact), ray = solved(s, solver::Shadows::Ray);
  const double expect = 0.5 * point_to_square(s, 1.0);
  BOOST_TEST(std::fabs(exact.radiosity[0][receiver(s)] - expect) <= 1e-12 * expect);
  for (std::size_t i = 0; i < s.size(); ++i)
    BOOST_TEST(std::fabs(exact.radiosity[0][i] - ray.radiosity[0][i]) <= 1e-12 * (1 + ray.radiosity[0][i]));
  BOOST_TEST(exact.stats.rays == 0u);
}

BOOST_AUTO_TEST_CASE(both_cornell_blocks_are_convex_blockers) {
  // The shipped Cornell box's two blocks are boxes standing on the floor: each is one blocker of
  // five facets (its bottom missing). Their face polygons carry the partition's T-junctions (patch
  // corners on a face's edge, which the face across the edge does not have); before they were
  // left out of the edge matching, the short block was no blocker and the tall one a blocker of
  // four sides with its top loose.
  for (const double size : {0.1, 0.06}) {
    auto p = pipeline::prepare(testing::data("cornell_box.obj"), {.patch_size = size, .partitions = 1});
    BOOST_REQUIRE(p.ok());
    const auto& s = p->scene;
    const auto subset = solver::possible_occluders(s, 1e-9 * s.diagonal);
    auto bvh = solver::ShaftBvh::build(s, subset);
    BOOST_REQUIRE(bvh.ok());
    auto occ = solver::OccluderSet::build(s, *bvh, subset);
    BOOST_REQUIRE(occ.ok());
    BOOST_TEST(occ->size() == 10u);  // the blocks' ten faces, each one polygon
    BOOST_TEST(occ->blockers() == 2u);
    for (std::uint32_t o = 0; o < occ->size(); ++o) BOOST_TEST(occ->blocker_of(o) >= 0);
  }
}

namespace {

/// A grey 2 x 2 floor (z = 0, facing up) under a 0.5 x 0.5 light at z = 2 (facing down), four
/// grey cubes of side 0.2 floating above the floor and `below` more under it, where the floor
/// hides them from the light and from everything above: they change no radiosity above the floor.
std::string floor_with_cubes(int below) {
  std::ostringstream o;
  o.precision(17);
  o << "mtllib plates.mtl\n"
    << "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nv -0.25 -0.25 2\nv 0.25 -0.25 2\nv 0.25 0.25 2\nv -0.25 0.25 2\n"
    << "usemtl receiver\nf 1 2 3 4\nusemtl light\nf 8 7 6 5\nusemtl receiver\n";
  int v = 8;
  auto cube = [&](double x, double y, double z) {
    const double h = 0.1;
    for (int k = 0; k < 8; ++k)
      o << "v " << x + ((k & 1) ? h : -h) << " " << y + ((k & 2) ? h : -h) << " " << z + ((k & 4) ? h : -h) << "\n";
    // Corner k = 1 + x bit + 2 y bit + 4 z bit (OBJ indices from v + 1); outward faces.
    const int f[6][4] = {{1, 3, 4, 2}, {5, 6, 8, 7}, {1, 2, 6, 5}, {3, 7, 8, 4}, {1, 5, 7, 3}, {2, 4, 8, 6}};
    for (const auto& q : f) o << "f " << v + q[0] << " " << v + q[1] << " " << v + q[2] << " " << v + q[3] << "\n";
    v += 8;
  };
  for (const double x : {-0.4, 0.4})
    for (const double y : {-0.4, 0.4}) cube(x, y, 0.6);
  for (int k = 0; k < below; ++k) cube(-0.6 + 0.4 * k, 0.0, -0.5);
  return o.str();
}

}  // namespace

// Occluder sets of more than kDirectOccluders (32) polygons take the blockers' shared planes
// (row_builder's ShooterOccluders), smaller ones each polygon's own: the same radiosity above the
// floor from both paths, and a set solved after another with a different blocker count on the
// same thread gives what it gave first (its per-thread marks once indexed past the new end).
BOOST_AUTO_TEST_CASE(blocker_planes_of_large_sets_match_per_polygon_planes) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  auto prep = [](const std::string& name, int below) {
    testing::write_file("plates.mtl", kPlatesMtl);
    auto p = pipeline::prepare(testing::write_file(name, floor_with_cubes(below)), {.patch_size = 0.1, .partitions = 1});
    BOOST_REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().to_string()));
    return std::move(p->scene);
  };
  const auto small = prep("cubes4.obj", 0), large = prep("cubes8.obj", 4);
  auto blockers = [](const partition::FrozenScene& s) {
    const auto subset = solver::possible_occluders(s, 1e-9 * s.diagonal);
    auto bvh = solver::ShaftBvh::build(s, subset);
    BOOST_REQUIRE(bvh.ok());
    auto occ = solver::OccluderSet::build(s, *bvh, subset);
    BOOST_REQUIRE(occ.ok());
    return std::pair{occ->size(), occ->blockers()};
  };
  const auto [small_polys, small_blockers] = blockers(small);
  const auto [large_polys, large_blockers] = blockers(large);
  BOOST_TEST_REQUIRE(small_polys <= 32u);
  BOOST_TEST_REQUIRE(large_polys > 32u);
  BOOST_TEST(small_blockers == 4u);
  BOOST_TEST(large_blockers == 8u);
  const auto a = solved(small, solver::Shadows::Exact, 1e-9);
  const auto b = solved(large, solver::Shadows::Exact, 1e-9);
  const auto again = solved(small, solver::Shadows::Exact, 1e-9);
  for (int band = 0; band < 3; ++band) BOOST_TEST((again.radiosity[band] == a.radiosity[band]));  // bitwise
  BOOST_TEST(a.stats.shadow_partial > 0u);
  BOOST_TEST(b.stats.shadow_partial > 0u);
  double top = 0;
  for (double x : a.radiosity[0]) top = std::max(top, x);
  std::size_t matched = 0;
  for (std::size_t i = 0; i < small.size(); ++i) {
    const double x = small.cx[i] + small.origin.x, y = small.cy[i] + small.origin.y, z = small.cz[i] + small.origin.z;
    for (std::size_t j = 0; j < large.size(); ++j) {
      if (large.source_face[j] != small.source_face[i]) continue;
      const double dx = large.cx[j] + large.origin.x - x, dy = large.cy[j] + large.origin.y - y,
                   dz = large.cz[j] + large.origin.z - z;
      if (dx * dx + dy * dy + dz * dz > 1e-18) continue;
      ++matched;
      BOOST_TEST(std::fabs(a.radiosity[0][i] - b.radiosity[0][j]) <= 1e-9 * top,
                 "patch " << i << ": " << a.radiosity[0][i] << " vs " << b.radiosity[0][j]);
    }
  }
  BOOST_TEST(matched == small.size());
  for (std::size_t j = 0; j < large.size(); ++j)
    if (large.cz[j] + large.origin.z < -0.05) BOOST_TEST(b.radiosity[0][j] == 0.0);  // hidden by the floor
}

BOOST_AUTO_TEST_CASE(exact_shadows_do_not_depend_on_thread_count_and_balance) {
  auto p = pipeline::prepare(testing::data("cornell_box.obj"), {.patch_size = 0.1, .partitions = 1});
  BOOST_REQUIRE(p.ok());
  const auto& s = p->scene;
  solver::Solution one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = solved(s, solver::Shadows::Exact, 1e-3);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = solved(s, solver::Shadows::Exact, 1e-3);
  }
  for (int b = 0; b < 3; ++b) BOOST_TEST((one.radiosity[b] == two.radiosity[b]));
  BOOST_TEST(one.stats.shadow_covered + one.stats.shadow_partial > 0u);
  BOOST_TEST(one.stats.pairs_tested == one.stats.shadow_empty_shaft + one.stats.shadow_unoccluded +
                                           one.stats.shadow_covered + one.stats.shadow_partial);
  BOOST_TEST(std::fabs(one.energy.imbalance()) <= 1e-9 * one.energy.emitted);
  for (int b = 0; b < 3; ++b)
    for (double v : one.radiosity[b]) BOOST_TEST((std::isfinite(v) && v >= 0));
}

BOOST_AUTO_TEST_CASE(facing_plates_in_near_contact_exchange_what_the_kernel_says) {
  // Two unit plates 1e-5 and 1e-6 apart (the scene's diagonal is ~1.4): the scene-wide ray
  // offset (1e-5 diag) used to push both ray ends past the other plate, and the receiver came out
  // black. Ray and exact shadows now give rho E F(centroid -> emitter) from the kernel.
  for (const double gap : {1e-5, 1e-6}) {
    std::ostringstream o;
    o.precision(17);
    o << "mtllib plates.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 " << gap << "\nv 1 0 " << gap << "\nv 1 1 " << gap
      << "\nv 0 1 " << gap << "\nusemtl light\nf 1 2 3 4\nusemtl receiver\nf 8 7 6 5\n";
    const auto s = prepared("near.obj", o.str());
    BOOST_REQUIRE(s.size() == 2u);
    const std::size_t up = s.cz[0] > s.cz[1] ? 0 : 1, down = 1 - up;
    const std::size_t c = s.corner_offset[down];
    const double F = solver::point_to_polygon(s.centroid(up), s.normal(up),
                                              {s.vx.data() + c, s.vy.data() + c, s.vz.data() + c, s.corners(down)});
    BOOST_REQUIRE(F > 0.99);
    for (const auto mode : {solver::Shadows::Ray, solver::Shadows::Exact}) {
      const auto sol = solved(s, mode);
      BOOST_TEST(std::fabs(sol.radiosity[0][up] - 0.5 * F) <= 1e-12, "gap " << gap << ": " << sol.radiosity[0][up]);
      BOOST_TEST(sol.stats.pairs_below_ray_resolution == 0u);
    }
  }
}

BOOST_AUTO_TEST_CASE(blocked_masks_refuse_exact_shadows_and_exact_visibility_takes_them) {
  auto p = pipeline::prepare(testing::data("cornell_box.obj"), {.patch_size = 0.1, .partitions = 2});
  BOOST_REQUIRE(p.ok());
  solver::SolveOptions o;
  o.blocked.shadows = solver::Shadows::Exact;
  auto masks = solver::solve(p->scene, o);
  BOOST_TEST(!masks.ok());
  if (!masks.ok()) BOOST_TEST(masks.error().message.find("visibility") != std::string::npos);
  // With exact visibility every copy takes the standard solver's exact F·V, so the blocked
  // schedule converges to the same radiosity (to the tolerance; one cell: bitwise, below).
  o.blocked.visibility = solver::CellVisibility::Exact;
  o.blocked.tolerance = 1e-9;
  auto blocked = solver::solve(p->scene, o);
  BOOST_REQUIRE(blocked.ok());
  const auto& bs = blocked->stats;
  BOOST_TEST(bs.pairs_tested == bs.shadow_empty_shaft + bs.shadow_unoccluded + bs.shadow_covered + bs.shadow_partial);
  BOOST_TEST(bs.rays == 0u);
  const auto standard = solved(p->scene, solver::Shadows::Exact, 1e-9);
  double worst = 0;
  for (std::size_t i = 0; i < p->scene.size(); ++i)
    worst = std::max(worst, std::fabs(blocked->radiosity[0][i] - standard.radiosity[0][i]) / (standard.radiosity[0][i] + 1e-3));
  BOOST_TEST(worst <= 1e-6, worst);
}

BOOST_AUTO_TEST_CASE(one_cell_blocked_exact_shadows_are_bitwise_the_standard_solver) {
  auto p = pipeline::prepare(testing::data("cornell_box.obj"), {.patch_size = 0.1, .partitions = 1});
  BOOST_REQUIRE(p.ok());
  solver::SolveOptions o;
  o.method = solver::Method::Blocked;
  o.blocked.shadows = solver::Shadows::Exact;
  o.blocked.visibility = solver::CellVisibility::Exact;
  o.blocked.tolerance = 1e-4;
  auto blocked = solver::solve(p->scene, o);
  BOOST_REQUIRE(blocked.ok());
  const auto standard = solved(p->scene, solver::Shadows::Exact, 1e-4);
  for (int b = 0; b < 3; ++b) BOOST_TEST((blocked->radiosity[b] == standard.radiosity[b]));
  BOOST_TEST(blocked->shots == standard.shots);
}

BOOST_AUTO_TEST_SUITE_END()

namespace {

/// Two unit squares 1 apart facing each other, each split n × n, and a centred double-sided
/// square occluder of side a midway (the benchmark scene).
std::string split_plates(int n, double a) {
  std::ostringstream o;
  o.precision(17);
  o << "mtllib plates.mtl\nusemtl light\n";
  int v = 0;
  auto quad = [&](double x0, double y0, double x1, double y1, double z, bool up) {
    if (up) o << "v " << x0 << " " << y0 << " " << z << "\nv " << x1 << " " << y0 << " " << z << "\nv " << x1 << " " << y1 << " " << z
              << "\nv " << x0 << " " << y1 << " " << z << "\n";
    else o << "v " << x0 << " " << y1 << " " << z << "\nv " << x1 << " " << y1 << " " << z << "\nv " << x1 << " " << y0 << " " << z
           << "\nv " << x0 << " " << y0 << " " << z << "\n";
    o << "f " << v + 1 << " " << v + 2 << " " << v + 3 << " " << v + 4 << "\n";
    v += 4;
  };
  for (const bool up : {true, false})
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) quad(double(i) / n, double(j) / n, double(i + 1) / n, double(j + 1) / n, up ? 0.0 : 1.0, up);
  const double h = a / 2;
  quad(0.5 - h, 0.5 - h, 0.5 + h, 0.5 + h, 0.5, true);
  quad(0.5 - h, 0.5 - h, 0.5 + h, 0.5 + h, 0.5, false);
  return o.str();
}

struct PlateTotal {
  double F = 0, error = 0;            // Σ_{I in A, J in B} A_I F_IJ (A = 1: the plate-to-plate F)
  std::size_t zero_pairs = 0, pairs = 0;
};

PlateTotal plate_total(int n, double a, bool exact) {
  const auto s = prepared("split_plates.obj", split_plates(n, a));
  BOOST_REQUIRE(s.size() == std::size_t(2 * n * n + 2));
  std::vector<std::uint32_t> rows(s.size());
  for (std::size_t k = 0; k < s.size(); ++k) rows[k] = static_cast<std::uint32_t>(s.source_face[k]);
  solver::ViewFactorOptions o;
  o.pair = {.order = 3, .tolerance = 1e-9, .vis_samples = exact ? 0 : 16, .exact_shadows = exact};
  o.pair_methods = true;  // keeps every entry's estimate (m->error)
  auto m = solver::view_factor_matrix(s, rows, s.size(), o);
  BOOST_REQUIRE(m.ok());
  PlateTotal t;
  const std::size_t N = s.size(), P = std::size_t(n * n);
  for (std::size_t I = 0; I < P; ++I)
    for (std::size_t J = P; J < 2 * P; ++J) {
      const double x = m->exchange[J * N + I];
      t.F += x;
      t.error += m->error[J * N + I];
      t.zero_pairs += x == 0.0;
      ++t.pairs;
    }
  return t;
}

/// The n × n split plates' matrix (one row per patch, order 3), every entry's estimate kept.
solver::ViewFactorMatrix split_plates_matrix(const partition::FrozenScene& s, double tol, bool exact) {
  std::vector<std::uint32_t> rows(s.size());
  for (std::size_t k = 0; k < s.size(); ++k) rows[k] = static_cast<std::uint32_t>(s.source_face[k]);
  solver::ViewFactorOptions o;
  o.pair = {.order = 3, .tolerance = tol, .vis_samples = 0, .exact_shadows = exact};
  o.pair_methods = true;
  auto m = solver::view_factor_matrix(s, rows, s.size(), o);
  BOOST_REQUIRE(m.ok());
  return std::move(*m);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(exact_shadows_viewfactors)

BOOST_AUTO_TEST_CASE(pairs_the_penumbra_test_settles_are_the_unobstructed_rule_bit_for_bit) {
  // 10 × 10 plates (patch side 0.1), occluder [0.25, 0.75]² at z = 0.5: the segment from s (z = 0)
  // to r (z = 1) crosses z = 0.5 at (s + r) / 2, so a pair of lower patch I and upper patch J
  // misses the occluder when, in x or in y, the midpoints' interval lies strictly outside
  // [0.25, 0.75]. Each such pair (one with a possible occluder in its shaft) must be exactly
  // what the matrix without visibility gives it (the bounded rule or the ladder, as an
  // unobstructed pair), value and estimate; a pair wholly in one shooter's umbra is 0 with
  // estimate 0. Before the per-shooter penumbra test, 3e-14 differences (the shadowed cubature).
  const int n = 10;
  const auto s = prepared("split_plates_penumbra.obj", split_plates(n, 0.5));
  const auto ex = split_plates_matrix(s, 1e-7, true);
  const auto unob = split_plates_matrix(s, 1e-7, false);
  const std::size_t N = s.size(), P = std::size_t(n * n);
  std::size_t settled = 0, shaded_differ = 0, covered = 0, covered_exactly = 0;
  auto misses = [](double s0, double r0, double h) {  // midpoints [(s0 + r0) / 2, (s0 + r0) / 2 + h]
    const double lo = (s0 + r0) / 2, hi = lo + h;
    return hi < 0.25 - 1e-9 || lo > 0.75 + 1e-9;
  };
  for (std::size_t I = 0; I < P; ++I)
    for (std::size_t J = P; J < 2 * P; ++J) {
      const double h = 1.0 / n;
      const double ix = double(I / n) * h, iy = double(I % n) * h, jx = double((J - P) / n) * h, jy = double((J - P) % n) * h;
      const double e = ex.exchange[J * N + I], f = unob.exchange[J * N + I];
      if (misses(ix, jx, h) || misses(iy, jy, h)) {
        ++settled;
        BOOST_TEST(e == f, "pair " << I << ", " << J);
        BOOST_TEST(ex.error[J * N + I] == unob.error[J * N + I]);
      } else {
        shaded_differ += e != f;
        if (e == 0.0) {
          ++covered;
          // the pair umbra test (with its margin) settles most: exactly 0 with estimate 0; the
          // rest (receivers up to the umbra's edge) are 0 at every point, the estimate rounding
          covered_exactly += ex.error[J * N + I] == 0.0;
          BOOST_TEST(ex.error[J * N + I] <= 1e-13);
        }
      }
    }
  BOOST_TEST(settled > 2000u);          // the pairs whose shaft the occluder's box only grazes
  BOOST_TEST(shaded_differ > 4900u);    // the others do see the occluder
  BOOST_TEST(covered == 4900u);
  BOOST_TEST_MESSAGE("settled " << settled << ", covered " << covered << ", of those with estimate 0: " << covered_exactly);
  BOOST_TEST(covered_exactly > 3000u);
}

BOOST_AUTO_TEST_CASE(exact_shadow_view_factors_do_not_depend_on_thread_count) {
  const auto s = prepared("split_plates_threads.obj", split_plates(6, 0.5));
  auto run = [&](int threads) {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
    return split_plates_matrix(s, 1e-7, true);
  };
  const auto a = run(1), b = run(2);
  BOOST_TEST(a.exchange == b.exchange);
  BOOST_TEST(a.error == b.error);
  BOOST_TEST(a.row_error_max == b.row_error_max);
}

BOOST_AUTO_TEST_CASE(obstructed_plates_match_the_closed_form_and_shadowed_pairs_are_zero) {
  // Closed forms of the issue (plates 1 apart, centred occluder midway): 0.5 × 0.5 -> 0.0995062946,
  // 0.4 × 0.4 -> 0.1299157866 (ten digits given). Sampled visibility gave 0.0996291, F > 0 for
  // all 9 800 fully shadowed pairs.
  const auto half = plate_total(10, 0.5, true);
  BOOST_TEST(std::fabs(half.F - 0.0995062946) <= 1e-9, half.F);
  BOOST_TEST(half.error >= std::fabs(half.F - 0.0995062946) - 5e-11);  // the estimate bounds the error
  BOOST_TEST(half.zero_pairs == 4900u);  // receivers wholly in the umbra of every shooter patch: exactly 0
  const auto four = plate_total(10, 0.4, true);
  BOOST_TEST(std::fabs(four.F - 0.1299157866) <= 1e-9, four.F);
  const auto sampled = plate_total(10, 0.5, false);
  BOOST_TEST(sampled.zero_pairs == 0u);  // what exact shadows replace
}

BOOST_AUTO_TEST_CASE(obstruction_only_occluder_blocks_without_rows) {
  // The 10 × 10 plates' occluder as obstruction-only (kObstructionOnly): no rows for its two
  // faces (2 N rows, not 2 N + 2), the plate-to-plate factors bit for bit those with it as rows,
  // sampled and exact; row sums then miss what it covers, and its patches shoot at nobody.
  const int n = 10;
  const auto s = prepared("split_plates_obstruction.obj", split_plates(n, 0.5));
  const std::size_t N = s.size(), P = std::size_t(2 * n * n);
  BOOST_REQUIRE(N == P + 2);
  std::vector<std::uint32_t> with(N), without(N);
  for (std::size_t k = 0; k < N; ++k) {
    with[k] = static_cast<std::uint32_t>(s.source_face[k]);
    without[k] = s.source_face[k] < P ? with[k] : solver::kObstructionOnly;
  }
  for (const bool exact : {true, false}) {
    solver::ViewFactorOptions o;
    o.pair = {.order = 3, .tolerance = 1e-7, .vis_samples = exact ? 0 : 4, .exact_shadows = exact};
    o.pair_methods = true;  // keeps every entry's estimate (->error)
    const auto a = solver::view_factor_matrix(s, with, N, o);
    const auto b = solver::view_factor_matrix(s, without, P, o);
    BOOST_REQUIRE(a.ok());
    BOOST_REQUIRE(b.ok());
    BOOST_TEST(b->rows == P);
    BOOST_TEST(b->stats.patch_pairs == P * (P - 1));
    std::size_t differ = 0, zero = 0;
    double occluder_row = 0;
    for (std::size_t I = 0; I < P; ++I) {
      for (std::size_t J = 0; J < P; ++J) {
        differ += a->exchange[J * N + I] != b->exchange[J * P + I] || a->error[J * N + I] != b->error[J * P + I];
        zero += I < P / 2 && J >= P / 2 && b->exchange[J * P + I] == 0.0;
      }
      BOOST_TEST(b->area[I] == a->area[I]);
      occluder_row += a->exchange[P * N + I] + a->exchange[(P + 1) * N + I];
    }
    BOOST_TEST(differ == 0u);
    BOOST_TEST(occluder_row > 0.01);  // what the matrix with the occluder as rows had in its columns
    if (exact) BOOST_TEST(zero == 4900u);  // the umbra still exactly 0: the occluder still blocks
  }
  // A row map with an index past the rows is still refused.
  std::vector<std::uint32_t> bad = without;
  bad[0] = static_cast<std::uint32_t>(P);
  BOOST_TEST(!solver::view_factor_matrix(s, bad, P, {}).ok());
}

BOOST_AUTO_TEST_SUITE_END()
