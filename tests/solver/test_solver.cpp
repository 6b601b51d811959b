#define BOOST_TEST_MODULE solver
#include <cellrad/testing/scene.h>

#include <cellrad/solver/form_factor.h>
#include <cellrad/solver/progressive.h>

#include <tbb/global_control.h>

#include <cmath>
#include <numbers>
#include <random>

using namespace cellrad;
using namespace cellrad::solver;
using cellrad::testing::data;
using cellrad::testing::frozen;
using cellrad::testing::write_file;

namespace {

constexpr double pi = std::numbers::pi;

/// Catalog (Howell B-3): element at distance c below a corner of a parallel a×b rectangle,
/// its normal towards the rectangle's plane.
double element_to_parallel_rect_corner(double a, double b, double c) {
  const double X = a / c, Y = b / c;
  const double sx = std::sqrt(1 + X * X), sy = std::sqrt(1 + Y * Y);
  return (X / sx * std::atan(Y / sx) + Y / sy * std::atan(X / sy)) / (2 * pi);
}

struct Poly {
  std::vector<double> x, y, z;
  explicit Poly(std::initializer_list<Vec3> pts) {
    for (const auto& p : pts) { x.push_back(p.x); y.push_back(p.y); z.push_back(p.z); }
  }
  PolygonView view() const { return {x.data(), y.data(), z.data(), x.size()}; }
};

// Unit square at height h, centred on the z axis, facing down (counter-clockwise seen from below).
Poly square_facing_down(double h) {
  return Poly{{-0.5, -0.5, h}, {-0.5, 0.5, h}, {0.5, 0.5, h}, {0.5, -0.5, h}};
}

Solution solve(const partition::FrozenScene& s, double tol) {
  auto sol = solve_standard(s, {.tolerance = tol});
  BOOST_REQUIRE_MESSAGE(sol.ok(), (sol.ok() ? std::string() : sol.error().to_string()));
  return std::move(sol.value());
}

}  // namespace

BOOST_AUTO_TEST_SUITE(form_factor)

BOOST_AUTO_TEST_CASE(centre_of_parallel_coaxial_square) {
  const double expected = 4 * element_to_parallel_rect_corner(0.5, 0.5, 1.0);  // 0.239456...
  BOOST_TEST(std::fabs(expected - 0.239456) < 1e-6);
  const double F = point_to_polygon({0, 0, 0}, {0, 0, 1}, square_facing_down(1.0).view());
  BOOST_TEST(std::fabs(F - expected) <= 1e-12);
}

BOOST_AUTO_TEST_CASE(off_centre_rectangles_match_the_catalog) {
  // Element below the corner of a 2 × 0.7 rectangle at distance 1.3.
  const Poly r{{0, 0, 1.3}, {0, 0.7, 1.3}, {2, 0.7, 1.3}, {2, 0, 1.3}};
  BOOST_TEST(std::fabs(point_to_polygon({0, 0, 0}, {0, 0, 1}, r.view()) -
                       element_to_parallel_rect_corner(2, 0.7, 1.3)) <= 1e-12);
}

BOOST_AUTO_TEST_CASE(polygon_behind_or_seen_from_behind_gives_zero) {
  const Poly below{{-0.5, -0.5, -1}, {0.5, -0.5, -1}, {0.5, 0.5, -1}, {-0.5, 0.5, -1}};
  BOOST_TEST(point_to_polygon({0, 0, 0}, {0, 0, 1}, below.view()) == 0.0);
  const Poly backside{{-0.5, -0.5, 1}, {0.5, -0.5, 1}, {0.5, 0.5, 1}, {-0.5, 0.5, 1}};
  BOOST_TEST(point_to_polygon({0, 0, 0}, {0, 0, 1}, backside.view()) == 0.0);
}

BOOST_AUTO_TEST_CASE(straddling_polygon_gives_the_clipped_value) {
  // A wall at x = 0.5 facing the origin, spanning z in [-1, 1]; only z >= 0 is visible.
  const Poly full{{0.5, -0.5, -1}, {0.5, -0.5, 1}, {0.5, 0.5, 1}, {0.5, 0.5, -1}};
  const Poly upper{{0.5, -0.5, 0}, {0.5, -0.5, 1}, {0.5, 0.5, 1}, {0.5, 0.5, 0}};
  const double Fu = point_to_polygon({0, 0, 0}, {0, 0, 1}, upper.view());
  BOOST_TEST(Fu > 0.01);
  BOOST_TEST(std::fabs(point_to_polygon({0, 0, 0}, {0, 0, 1}, full.view()) - Fu) <= 1e-15);
  // A triangle with a vertex exactly on the tangent plane is not clipped at all.
  const Poly tri{{0.5, -0.5, 0}, {0.5, 0, 1}, {0.5, 0.5, 0.2}};
  BOOST_TEST(point_to_polygon({0, 0, 0}, {0, 0, 1}, tri.view()) > 0);
}

BOOST_AUTO_TEST_CASE(closure_from_any_point_inside_the_unit_cube) {
  // Point-to-polygon factors from a point inside a closed enclosure sum to exactly 1, whatever
  // the point's normal: the invariant the white furnace relies on.
  const auto s = frozen(data("tests/white_furnace.obj"), 0.25);
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-0.5, 0.5), g(-1, 1);
  auto total = [&](const Vec3& p, const Vec3& n) {
    double sum = 0;
    for (std::size_t i = 0; i < s.size(); ++i) {
      const auto b = s.corner_offset[i];
      const double F = point_to_polygon(p, n, {&s.vx[b], &s.vy[b], &s.vz[b], s.corners(i)});
      BOOST_REQUIRE(std::isfinite(F) && F >= 0);
      sum += F;
    }
    return sum;
  };
  for (int trial = 0; trial < 50; ++trial) {
    const Vec3 p{u(rng), u(rng), u(rng)};
    const Vec3 n = normalize(Vec3{g(rng), g(rng), g(rng)});
    BOOST_TEST(std::fabs(total(p, n) - 1.0) <= 1e-12);
  }
  // On the floor (recentred z = -0.5), at a patch corner and on patch edge lines: coplanar
  // patches contribute 0, edges through the point contribute 0, and the sum is still 1.
  for (const Vec3& p : {Vec3{0, 0, -0.5}, Vec3{0.1, 0, -0.5}, Vec3{0.25, 0.3, -0.5}, Vec3{0.1, 0.1, -0.5}})
    BOOST_TEST(std::fabs(total(p, {0, 0, 1}) - 1.0) <= 1e-12);
  // On a cube edge half the hemisphere looks out of the cube, at a corner three quarters do.
  BOOST_TEST(std::fabs(total({0.5, 0.1, -0.5}, {0, 0, 1}) - 0.5) <= 1e-12);
  BOOST_TEST(std::fabs(total({0.5, 0.5, -0.5}, {0, 0, 1}) - 0.25) <= 1e-12);
}

BOOST_AUTO_TEST_CASE(stable_as_the_point_approaches_an_edge_line) {
  // Floor element approaching the bottom edge of a perpendicular unit wall at x = 1.
  const Poly wall{{1, 0, 0}, {1, 0, 1}, {1, 1, 1}, {1, 1, 0}};
  const Vec3 n{0, 0, 1};
  const double F0 = point_to_polygon({1, 0.5, 0}, n, wall.view());
  BOOST_TEST(std::isfinite(F0));
  double prev = 0;
  for (double d : {1e-2, 1e-4, 1e-6, 1e-9, 1e-12}) {
    const double F = point_to_polygon({1 - d, 0.5, 0}, n, wall.view());
    BOOST_TEST((std::isfinite(F) && F > prev));  // rises monotonically towards the edge
    prev = F;
  }
  // At the foot of a wall the wall fills half the projected hemisphere: only the bottom edge's
  // term survives (γ = π, n·ĉ = 1), so F -> 1/2.
  BOOST_TEST(std::fabs(prev - 0.5) < 1e-9);
  // Exactly on the edge line that term is undefined and dropped: finite, not NaN, not above 1/2.
  BOOST_TEST((F0 >= 0 && F0 <= 0.5));
}

BOOST_AUTO_TEST_CASE(simd_kernel_agrees_with_the_scalar_path) {
  // Receivers that see the whole polygon in front, at distances from 1e-3 to 1e3 of its size:
  // the CPU-path kernel (polynomial atan, plain sum) against the scalar path (libm atan2, Neumaier sum).
  const Poly quad{{-0.5, -0.5, 0}, {0.5, -0.5, 0}, {0.6, 0.5, 0}, {-0.4, 0.45, 0}};
  const Poly pent{{0, -1, 0}, {0.95, -0.31, 0}, {0.59, 0.81, 0}, {-0.59, 0.81, 0}, {-0.95, -0.31, 0}};
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  for (const Poly* poly : {&quad, &pent}) {
    std::vector<double> x, y, z, nx, ny, nz;
    while (x.size() < 2003) {  // not a multiple of 4: the padded tail runs too
      const double r = std::pow(10.0, 3 * u(rng));
      const Vec3 p{u(rng) * r, u(rng) * r, std::fabs(u(rng)) * r + 1e-3};
      Vec3 n{u(rng), u(rng), -std::fabs(u(rng)) - 0.05};  // facing the polygon's front (+z)
      n = n / length(n);
      bool whole = true;
      for (std::size_t k = 0; k < poly->x.size(); ++k)
        whole = whole && dot(n, Vec3{poly->x[k], poly->y[k], poly->z[k]} - p) > 0;
      if (!whole) continue;
      x.push_back(p.x); y.push_back(p.y); z.push_back(p.z);
      nx.push_back(n.x); ny.push_back(n.y); nz.push_back(n.z);
    }
    std::vector<double> simd(x.size());
    point_to_polygon_unclipped(poly->view(), {x.data(), y.data(), z.data(), nx.data(), ny.data(), nz.data(), x.size()},
                               simd.data());
    double worst = 0;
    for (std::size_t k = 0; k < x.size(); ++k) {
      const double ref = point_to_polygon({x[k], y[k], z[k]}, {nx[k], ny[k], nz[k]}, poly->view());
      BOOST_TEST(simd[k] >= 0);
      worst = std::max(worst, std::fabs(simd[k] - ref) / std::max(ref, 1e-300));
    }
    BOOST_TEST_MESSAGE("simd vs scalar, worst relative difference " << worst);
    BOOST_TEST(worst <= 1e-9);
  }
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(progressive)

BOOST_AUTO_TEST_CASE(white_furnace_gives_E_over_one_minus_rho) {
  for (double L : {0.0, 0.5, 0.3, 0.15}) {
    const auto s = frozen(data("tests/white_furnace.obj"), L);
    const auto sol = solve(s, 1e-9);
    BOOST_TEST(sol.converged);
    double worst = 0;
    for (std::size_t i = 0; i < s.size(); ++i) worst = std::max(worst, std::fabs(sol.radiosity[0][i] - 2.0));
    BOOST_TEST_INFO("patch size " << L << ", patches " << s.size());
    BOOST_TEST(worst <= 1e-6);
    BOOST_TEST(std::fabs(sol.energy.escaped) <= 1e-9 * sol.energy.emitted);  // closure
  }
}

BOOST_AUTO_TEST_CASE(parallel_squares_receiver_gets_rho_E_F) {
  const auto s = frozen(data("tests/parallel_squares.obj"), 0);
  BOOST_REQUIRE(s.size() == 2u);
  const auto sol = solve(s, 1e-12);
  const std::size_t recv = s.emission[0][0] > 0 ? 1 : 0;
  const double F = 4 * element_to_parallel_rect_corner(0.5, 0.5, 1.0);
  BOOST_TEST(std::fabs(sol.radiosity[0][recv] - 0.5 * 1.0 * F) <= 1e-12);
  BOOST_TEST(sol.radiosity[0][1 - recv] == 1.0);  // the emitter has ρ = 0
  BOOST_TEST(sol.shots == 2);  // emitter, then receiver (whose light the black emitter absorbs)
}

BOOST_AUTO_TEST_CASE(occluder_blocks_the_centroid_ray) {
  auto p = write_file("blocked.obj",
                      "mtllib blocked.mtl\n"
                      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                      "v 0.3 0.3 0.5\nv 0.7 0.3 0.5\nv 0.7 0.7 0.5\nv 0.3 0.7 0.5\n"
                      "usemtl e\nf 1 2 3 4\nusemtl r\nf 5 8 7 6\nf 9 10 11 12\n");
  write_file("blocked.mtl", "newmtl e\nKd 0 0 0\nKe 1 1 1\nnewmtl r\nKd 0.5 0.5 0.5\n");
  const auto s = frozen(p, 0);
  const auto sol = solve(s, 1e-12);
  for (std::size_t i = 0; i < s.size(); ++i)
    if (s.source_face[i] == 1) BOOST_TEST(sol.radiosity[0][i] == 0.0);  // shadowed top
}

BOOST_AUTO_TEST_CASE(energy_ledger_balances_open_and_closed) {
  for (auto [scene, L] : {std::pair{"cornell_box.obj", 0.06}, std::pair{"tests/white_furnace.obj", 0.2},
                          std::pair{"tests/parallel_squares.obj", 0.1}}) {
    const auto s = frozen(data(scene), L);
    const auto sol = solve(s, 1e-4);
    const auto& e = sol.energy;
    BOOST_TEST_INFO(scene);
    BOOST_TEST(std::fabs(e.imbalance()) <= 1e-9 * e.emitted);
    BOOST_TEST(e.absorbed > 0);
    BOOST_TEST(e.unshot <= 1e-4 * e.emitted * (1 + 1e-12));
  }
  const auto open = frozen(data("tests/parallel_squares.obj"), 0.1);
  const auto sol = solve(open, 1e-6);
  BOOST_TEST(sol.energy.escaped > 0.5 * sol.energy.emitted);  // most light leaves the open pair
}

BOOST_AUTO_TEST_CASE(results_do_not_depend_on_thread_count) {
  const auto s = frozen(data("cornell_box.obj"), 0.05);
  Solution one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = solve(s, 1e-3);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = solve(s, 1e-3);
  }
  BOOST_TEST(one.shots == two.shots);
  for (int b = 0; b < 3; ++b) BOOST_TEST(one.radiosity[b] == two.radiosity[b]);  // bitwise
}

BOOST_AUTO_TEST_CASE(radiosity_finite_and_non_negative) {
  const auto s = frozen(data("cornell_box.obj"), 0.04);
  const auto sol = solve(s, 1e-3);
  for (int b = 0; b < 3; ++b)
    for (std::size_t i = 0; i < s.size(); ++i)
      BOOST_TEST((std::isfinite(sol.radiosity[b][i]) && sol.radiosity[b][i] >= s.emission[b][i]));
}

BOOST_AUTO_TEST_SUITE_END()

// ---------------------------------------------------------------------------------------------
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/blocked.h>
#include <cellrad/solver/footprint.h>
#include <cellrad/solver/residual.h>
#include <cellrad/solver/solve.h>

#include <algorithm>
#include <atomic>
#include <functional>
#include <map>
#include <optional>

namespace {

pipeline::PreparedScene prepared(const std::filesystem::path& path, double L, int P) {
  auto p = pipeline::prepare(path, {.patch_size = L, .partitions = P, .require_emitter = false});
  BOOST_REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().to_string()));
  return std::move(p.value());
}

Solution blocked(const partition::FrozenScene& s, BlockedOptions o) {
  auto sol = solve_blocked(s, o);
  BOOST_REQUIRE_MESSAGE(sol.ok(), (sol.ok() ? std::string() : sol.error().to_string()));
  return std::move(sol.value());
}

/// Per input face: area-weighted mean radiosity, all bands.
std::map<std::uint32_t, std::array<double, 3>> per_face(const partition::FrozenScene& s, const Solution& sol) {
  std::map<std::uint32_t, std::array<double, 3>> sum;
  std::map<std::uint32_t, double> area;
  for (std::size_t i = 0; i < s.size(); ++i) {
    for (int b = 0; b < 3; ++b) sum[s.source_face[i]][b] += s.area[i] * sol.radiosity[b][i];
    area[s.source_face[i]] += s.area[i];
  }
  for (auto& [f, v] : sum)
    for (auto& x : v) x /= area[f];
  return sum;
}

/// Σ_f A_f |B_f − B'_f| / Σ_f A_f B_f, averaged over bands: the area-weighted relative difference.
double face_difference(const partition::FrozenScene& a, const Solution& sa, const partition::FrozenScene& b,
                       const Solution& sb) {
  const auto fa = per_face(a, sa), fb = per_face(b, sb);
  std::map<std::uint32_t, double> area;
  for (std::size_t i = 0; i < a.size(); ++i) area[a.source_face[i]] += a.area[i];
  double total = 0;
  for (int band = 0; band < 3; ++band) {
    double num = 0, den = 0;
    for (const auto& [f, v] : fa) {
      num += area[f] * std::fabs(v[band] - fb.at(f)[band]);
      den += area[f] * v[band];
    }
    total += num / den / 3;
  }
  return total;
}

void check_ledger(const Solution& sol) {
  const auto& e = sol.energy;
  BOOST_TEST(std::fabs(e.imbalance()) <= 1e-9 * e.emitted);
  BOOST_TEST(e.absorbed >= 0);
  BOOST_TEST(e.in_flight >= -1e-12 * e.emitted);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(blocked_solver)

BOOST_AUTO_TEST_CASE(one_cell_is_exactly_the_standard_solver) {
  const auto p = prepared(data("cornell_box.obj"), 0.05, 1);
  const auto st = solve(p.scene, 1e-4);
  for (auto kind : {MaskKind::Polygon, MaskKind::Portal, MaskKind::Octahedral}) {
    const auto bl = blocked(p.scene, {.tolerance = 1e-4, .mask_kind = kind});
    BOOST_TEST(bl.shots == st.shots);
    for (int b = 0; b < 3; ++b) BOOST_TEST(bl.radiosity[b] == st.radiosity[b]);  // bitwise
    BOOST_TEST(bl.energy.escaped == st.energy.escaped);
    BOOST_TEST(bl.stats.copies_forwarded == 0u);
  }
}

// A FrozenScene's source_face is optional (freeze fills it; hand-built scenes may leave it empty):
// the polygon masks' per-cell scenes read it only when it is there (they indexed past an empty one).
BOOST_AUTO_TEST_CASE(polygon_masks_without_source_faces) {
  const auto p = prepared(data("cornell_box.obj"), 0.1, 4);
  BOOST_REQUIRE(p.scene.cells.size() > 1u);
  auto bare = p.scene;
  bare.source_face.clear();
  const auto with = blocked(p.scene, {.tolerance = 1e-6, .mask_kind = MaskKind::Polygon});
  const auto without = blocked(bare, {.tolerance = 1e-6, .mask_kind = MaskKind::Polygon});
  BOOST_TEST(without.stats.copies_forwarded > 0u);
  // Without input faces the occluders are the patches themselves: the same surfaces, so the same
  // solution up to the masks' rounding tolerances.
  double num = 0, den = 0;
  for (int b = 0; b < 3; ++b)
    for (std::size_t i = 0; i < p.scene.size(); ++i) {
      BOOST_TEST(std::isfinite(without.radiosity[b][i]));
      num += p.scene.area[i] * std::fabs(with.radiosity[b][i] - without.radiosity[b][i]);
      den += p.scene.area[i] * with.radiosity[b][i];
    }
  BOOST_TEST(num / den <= 1e-9);
}

// The Cornell box above has no pair whose segment Embree decides differently when it is cast the
// other way, so it could not see the two solvers decide such a pair from opposite ends (blocked
// P = 1 had 9034161 interactions, the standard solver 9034608). The room has such pairs.
BOOST_AUTO_TEST_CASE(one_cell_room_with_ray_reuse_is_bitwise_the_standard_solver) {
  const auto p = prepared(data("room_model.obj"), -1, 1);
  BOOST_REQUIRE(p.scene.cells.size() == 1u);
  const auto bl = blocked(p.scene, {.tolerance = 1e-4, .reuse_rays = true});
  const auto batched = solve_standard(p.scene, {.tolerance = 1e-4, .reuse_rays = true});
  // Row by row, as the blocked schedule builds them: the same rows, so the same counters too
  // (batches also build rows for shooters that never shoot).
  const auto single = solve_standard(p.scene, {.tolerance = 1e-4, .reuse_rays = true, .row_batch = 1, .speculate = false});
  BOOST_REQUIRE((batched.ok() && single.ok()));
  for (const Solution* st : {&*batched, &*single}) {
    BOOST_TEST(bl.shots == st->shots);
    for (int b = 0; b < 3; ++b) BOOST_TEST(bl.radiosity[b] == st->radiosity[b]);  // bitwise
    BOOST_TEST(bl.energy.absorbed == st->energy.absorbed);
    BOOST_TEST(bl.energy.escaped == st->energy.escaped);
    BOOST_TEST(bl.unshot_fraction == st->unshot_fraction);
  }
  BOOST_TEST(bl.stats.interaction_lists == single->stats.interaction_lists);
  BOOST_TEST(bl.stats.interactions == single->stats.interactions);
  BOOST_TEST(bl.stats.pairs_tested == single->stats.pairs_tested);
  BOOST_TEST(bl.stats.rays == single->stats.rays);
  BOOST_TEST(bl.stats.rays_reused == single->stats.rays_reused);
  BOOST_TEST(bl.stats.receiver_updates == single->stats.receiver_updates);
  BOOST_TEST(bl.stats.rays_reused > 0u);
}

BOOST_AUTO_TEST_CASE(solve_chooses_blocked_exactly_when_there_is_more_than_one_cell) {
  for (int P : {1, 4}) {
    const auto p = prepared(data("cornell_box.obj"), 0.08, P);
    const SolveOptions o{.shooting = {.tolerance = 1e-3}, .blocked = {.tolerance = 1e-3}};
    const auto expected = p.scene.cells.size() > 1 ? Method::Blocked : Method::Standard;
    BOOST_TEST((chosen_method(p.scene, o) == expected));
    const auto sol = solve(p.scene, o);
    BOOST_REQUIRE(sol.ok());
    const auto direct = expected == Method::Blocked ? blocked(p.scene, o.blocked) : solve(p.scene, 1e-3);
    for (int b = 0; b < 3; ++b) BOOST_TEST(sol->radiosity[b] == direct.radiosity[b]);  // bitwise
    BOOST_TEST((sol->stats.copies_forwarded > 0u) == (expected == Method::Blocked));
    auto forced = o;
    forced.method = Method::Standard;
    BOOST_TEST((chosen_method(p.scene, forced) == Method::Standard));
  }
}

BOOST_AUTO_TEST_CASE(ledger_balances_with_copies_in_flight) {
  for (const char* scene : {"cornell_box.obj", "tests/white_furnace.obj", "tests/parallel_squares.obj"})
    for (int P : {2, 4, 8})
      for (auto vis : {CellVisibility::Masks, CellVisibility::Exact}) {
        const auto p = prepared(data(scene), 0.08, P);
        const auto sol = blocked(p.scene, {.tolerance = 1e-3, .visibility = vis});
        BOOST_TEST_INFO(scene << " P=" << P << (vis == CellVisibility::Exact ? " exact" : " masks"));
        BOOST_TEST(sol.converged);
        check_ledger(sol);
        if (p.scene.cells.size() > 1 && std::string(scene) != "tests/parallel_squares.obj")
          BOOST_TEST(sol.stats.copies_forwarded > 0u);
      }
}

BOOST_AUTO_TEST_CASE(white_furnace_is_exact_with_masks) {
  // Nothing occludes inside a convex box, so masks must lose nothing: B = 2 everywhere.
  const auto p = prepared(data("tests/white_furnace.obj"), 0.125, 8);
  for (auto kind : {MaskKind::Polygon, MaskKind::Portal}) {
    const auto sol = blocked(p.scene, {.tolerance = 1e-9, .mask_res = 8, .mask_kind = kind});
    double worst = 0;
    for (std::size_t i = 0; i < p.scene.size(); ++i) worst = std::max(worst, std::fabs(sol.radiosity[0][i] - 2.0));
    BOOST_TEST(worst <= 1e-6);
    check_ledger(sol);
  }
}

BOOST_AUTO_TEST_CASE(exact_visibility_with_8_cells_agrees_with_one_cell, *boost::unit_test::label("slow")) {
  const auto one = prepared(data("cornell_box.obj"), 0.02, 1);
  const auto eight = prepared(data("cornell_box.obj"), 0.02, 8);
  const auto s1 = solve(one.scene, 1e-4);
  const auto s8 = blocked(eight.scene, {.tolerance = 1e-4, .visibility = CellVisibility::Exact});
  // Against P = 1: the blocked schedule plus the re-cut patches.
  const double d = face_difference(one.scene, s1, eight.scene, s8);
  BOOST_TEST_MESSAGE("exact P=8 vs P=1, area-weighted per-face difference " << d);
  BOOST_TEST(d <= 1e-3);
  // Against the standard solver on the very same patches: the blocked schedule alone. Every
  // face within 1e-3: both stop at the same unshot fraction 1e-4.
  const auto s8_standard = solve(eight.scene, 1e-4);
  const auto fa = per_face(eight.scene, s8_standard), fb = per_face(eight.scene, s8);
  for (const auto& [f, v] : fa)
    for (int b = 0; b < 3; ++b) BOOST_TEST(std::fabs(fb.at(f)[b] - v[b]) <= 1e-3 * v[b]);
}

BOOST_AUTO_TEST_CASE(masks_converge_to_exact_visibility_as_resolution_grows, *boost::unit_test::label("slow")) {
  const auto p = prepared(data("cornell_box.obj"), 0.04, 4);
  const auto ref = blocked(p.scene, {.tolerance = 1e-4, .visibility = CellVisibility::Exact});
  std::vector<double> err;
  for (int R : {8, 32, 128}) {
    const auto sol = blocked(p.scene, {.tolerance = 1e-4, .mask_res = R, .mask_kind = MaskKind::Portal});
    check_ledger(sol);
    err.push_back(face_difference(p.scene, ref, p.scene, sol));
    BOOST_TEST_MESSAGE("R=" << R << ": area-weighted per-face difference to exact " << err.back());
  }
  BOOST_TEST(err[1] < err[0]);
  BOOST_TEST(err[2] < err[1]);
  BOOST_TEST(err[2] < 1e-4);
  // Refining the texels on mask edges beats the plain map at the same resolution, and
  // octahedral masks (one map of the sphere) converge too.
  const auto plain = blocked(p.scene, {.tolerance = 1e-4, .mask_res = 16, .mask_kind = MaskKind::Portal, .mask_refine = false});
  const auto refined = blocked(p.scene, {.tolerance = 1e-4, .mask_res = 16, .mask_kind = MaskKind::Portal});
  BOOST_TEST(face_difference(p.scene, ref, p.scene, refined) < face_difference(p.scene, ref, p.scene, plain));
  const auto oct_lo = blocked(p.scene, {.tolerance = 1e-4, .mask_res = 16, .mask_kind = MaskKind::Octahedral});
  const auto oct_hi = blocked(p.scene, {.tolerance = 1e-4, .mask_res = 128, .mask_kind = MaskKind::Octahedral});
  check_ledger(oct_hi);
  BOOST_TEST(face_difference(p.scene, ref, p.scene, oct_hi) < face_difference(p.scene, ref, p.scene, oct_lo));
}

BOOST_AUTO_TEST_CASE(sealed_cells_forward_no_copies) {
  // Two rooms side by side, x in [0, 0.5] and [0.5, 1], separated by a double wall lying exactly
  // in the cell plane x = 0.5 of a 2x1x1 grid. Only the left room is lit.
  std::string obj = "mtllib sealed.mtl\n";
  auto quad = [&](std::array<Vec3, 4> q, const char* mtl) {
    obj += std::string("usemtl ") + mtl + "\n";
    for (const auto& v : q) obj += "v " + std::to_string(v.x) + " " + std::to_string(v.y) + " " + std::to_string(v.z) + "\n";
    obj += "f -4 -3 -2 -1\n";
  };
  for (double x0 : {0.0, 0.5}) {
    const double x1 = x0 + 0.5;
    quad({Vec3{x0, 0, 0}, {x0, 0, 1}, {x1, 0, 1}, {x1, 0, 0}}, "white");   // floor, faces +y
    quad({Vec3{x0, 1, 0}, {x1, 1, 0}, {x1, 1, 1}, {x0, 1, 1}}, "white");   // ceiling, faces -y
    quad({Vec3{x0, 0, 0}, {x1, 0, 0}, {x1, 1, 0}, {x0, 1, 0}}, "white");   // z = 0, faces +z
    quad({Vec3{x0, 0, 1}, {x0, 1, 1}, {x1, 1, 1}, {x1, 0, 1}}, "white");   // z = 1, faces -z
    quad({Vec3{x0, 0, 0}, {x0, 1, 0}, {x0, 1, 1}, {x0, 0, 1}}, "white");   // x = x0, faces +x
    quad({Vec3{x1, 0, 0}, {x1, 0, 1}, {x1, 1, 1}, {x1, 1, 0}}, "white");   // x = x1, faces -x
  }
  quad({Vec3{0.2, 0.999, 0.4}, {0.3, 0.999, 0.4}, {0.3, 0.999, 0.6}, {0.2, 0.999, 0.6}}, "light");
  const auto path = write_file("sealed.obj", obj);
  write_file("sealed.mtl", "newmtl white\nKd 0.7 0.7 0.7\nnewmtl light\nKd 0 0 0\nKe 10 10 10\n");
  auto p = pipeline::prepare(path, {.patch_size = 0.1, .grid = "2x1x1"});
  BOOST_REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().to_string()));
  BOOST_REQUIRE(p->scene.cells.size() == 2u);
  BOOST_TEST(p->scene.cells[0].size() > 0u);
  BOOST_TEST(p->scene.cells[1].size() > 0u);
  const auto sol = blocked(p->scene, {.tolerance = 1e-6});
  BOOST_TEST(sol.stats.copies_forwarded == 0u);
  check_ledger(sol);
  for (auto i = p->scene.cells[1].begin; i < p->scene.cells[1].end; ++i) BOOST_TEST(sol.radiosity[0][i] == 0.0);
  double lit = 0;
  for (auto i = p->scene.cells[0].begin; i < p->scene.cells[0].end; ++i) lit = std::max(lit, sol.radiosity[0][i]);
  BOOST_TEST(lit > 0.1);
  BOOST_TEST(std::fabs(sol.energy.escaped) <= 0.02 * sol.energy.emitted);  // closed room: closure error only
}

/// Per cell: power the cell's patches receive (Σ H·A over bands), W.
std::vector<double> received_per_cell(const partition::FrozenScene& s, const Solution& sol) {
  std::vector<double> w(s.cells.size(), 0.0);
  for (std::size_t c = 0; c < s.cells.size(); ++c)
    for (auto i = s.cells[c].begin; i < s.cells[c].end; ++i)
      for (int b = 0; b < 3; ++b) w[c] += sol.irradiance[b][i] * s.area[i];
  return w;
}

// scripts/make_building.py --rooms 2x2 --lit first (--doors 0 for the sealed one): four 4x3x4 m
// rooms behind 0.2 m wall slabs, only room (0, 0) lit; one cell per room, every cell plane inside a
// slab. The building is closed, so `escaped` is only the centroid rule's closure error, which on
// these meshes is negative (row sums a little above 1): a gap or a missing face would make it
// positive. Without doors nothing reaches the other rooms; with doors it does, and the diagonal
// room (two doors away) gets far less than the two beside the lit one.
BOOST_AUTO_TEST_CASE(a_closed_building_leaks_nothing_and_light_goes_through_doors_only) {
  for (const char* scene : {"tests/building_2x2_sealed.obj", "tests/building_2x2.obj"}) {
    BOOST_TEST_INFO(scene);
    auto p = pipeline::prepare(data(scene), {.patch_size = 0.5, .grid = "2x1x2"});
    BOOST_REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().to_string()));
    const auto& s = p->scene;
    BOOST_REQUIRE(s.cells.size() == 4u);
    std::size_t lit = s.cells.size();
    for (std::size_t c = 0; c < s.cells.size(); ++c)
      for (auto i = s.cells[c].begin; i < s.cells[c].end; ++i)
        if (s.emission[0][i] > 0) lit = c;
    BOOST_REQUIRE(lit < s.cells.size());
    const auto st = solve(s, 1e-3);
    const auto bl = blocked(s, {.tolerance = 1e-3});
    const auto ws = received_per_cell(s, st), wb = received_per_cell(s, bl);
    const bool sealed = std::string(scene).find("sealed") != std::string::npos;
    for (const Solution* sol : {&st, &bl}) {
      check_ledger(*sol);
      BOOST_TEST(sol->energy.escaped <= 0.005 * sol->energy.emitted);
      BOOST_TEST(sol->energy.escaped >= -0.03 * sol->energy.emitted);
    }
    std::vector<double> others;
    for (std::size_t c = 0; c < s.cells.size(); ++c) {
      if (c == lit) continue;
      if (sealed) {
        BOOST_TEST(ws[c] == 0.0);
        BOOST_TEST(wb[c] == 0.0);
      } else {
        BOOST_TEST(ws[c] > 1e-3 * ws[lit]);
        BOOST_TEST(std::fabs(wb[c] - ws[c]) <= 0.05 * ws[c]);  // the masks keep the door open
      }
      others.push_back(ws[c]);
    }
    if (sealed) {
      BOOST_TEST(bl.stats.copies_forwarded == 0u);  // every mask of the lit room is all zero
    } else {
      std::sort(others.begin(), others.end());
      BOOST_TEST(others[0] < 0.3 * others[1]);  // the diagonal room: through two doors
    }
  }
}

// Per-cell row caches: each cell gets the budget's share by patch count (less its pair table) and
// drops its least recently shot lists when a new one does not fit. Rows are rebuilt identically,
// so a budget that drops lists gives bitwise the result of one that keeps them all; no cell's
// rows ever exceed its share, and the report's row bytes are the stored entries' 12 bytes each.
BOOST_AUTO_TEST_CASE(per_cell_row_caches_stay_within_their_share_and_change_nothing) {
  auto p = pipeline::prepare(data("tests/building_2x2.obj"), {.patch_size = 0.5, .grid = "2x1x2"});
  BOOST_REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().to_string()));
  const auto& s = p->scene;
  BOOST_REQUIRE(s.cells.size() == 4u);
  const auto large = blocked(s, {.tolerance = 1e-3, .cache_mb = 1024});
  const auto tiny = blocked(s, {.tolerance = 1e-3, .cache_mb = 0.25});
  BOOST_TEST(large.shots == tiny.shots);
  for (int b = 0; b < 3; ++b) BOOST_TEST((large.radiosity[b] == tiny.radiosity[b]));
  BOOST_REQUIRE(large.cells.size() == s.cells.size());
  BOOST_REQUIRE(tiny.cells.size() == s.cells.size());
  std::uint64_t dropped_large = 0, dropped_tiny = 0, rows = 0, geometry = 0, shares = 0;
  for (const Solution* sol : {&large, &tiny})
    for (std::size_t c = 0; c < s.cells.size(); ++c) {
      const auto& m = sol->cells[c];
      BOOST_TEST(m.patches == s.cells[c].size());
      BOOST_TEST(m.rows <= m.rows_peak);
      BOOST_TEST(m.rows_peak <= m.row_share);
      BOOST_TEST(m.masks > 0u);  // every cell shot, and its shots' exits are kept
      (sol == &large ? dropped_large : dropped_tiny) += m.rows_dropped;
      if (sol == &tiny) shares += m.row_share + m.pair_table;
      if (sol == &large) {
        rows += m.rows;
        geometry += m.geometry;
      }
    }
  BOOST_TEST(dropped_large == 0u);
  BOOST_TEST(dropped_tiny > 0u);  // the small budget did drop lists (else the test shows nothing)
  BOOST_TEST(shares <= std::uint64_t(0.25 * 1024 * 1024));
  // Nothing dropped: every list was built once and is still stored, 12 bytes an entry.
  BOOST_TEST(rows == 12 * large.stats.interactions);
  BOOST_TEST(large.stats.cache_bytes == rows);
  std::size_t corners = 0;
  for (std::size_t i = 0; i < s.size(); ++i) corners += s.corners(i);
  const double expected = double(s.size()) * double(bytes_per_patch(double(corners) / double(s.size())));
  BOOST_TEST(std::fabs(double(geometry) - expected) <= 0.01 * expected);
}

// Figure 3 shoots every cell's local maximum, however small: with 27 cells on the Cornell box at
// 0.1 m that took 1882 shots where the standard solver on the same patches takes 1285 (1.46×).
// Shooting only within kBlockedShootFraction of the largest brings it to 1432 (1.11×).
BOOST_AUTO_TEST_CASE(many_cells_do_not_multiply_the_shots) {
  const auto p = prepared(data("cornell_box.obj"), 0.1, 27);
  BOOST_REQUIRE(p.scene.cells.size() == 27u);
  const auto st = solve(p.scene, 1e-3);
  const auto bl = blocked(p.scene, {.tolerance = 1e-3});
  BOOST_TEST(bl.converged);
  check_ledger(bl);
  BOOST_TEST(double(bl.shots) <= 1.25 * double(st.shots));
}

BOOST_AUTO_TEST_CASE(mean_residual_is_small_and_shrinks_with_tolerance) {
  const auto p = prepared(data("cornell_box.obj"), 0.06, 1);
  const auto loose = solve(p.scene, 1e-2), tight = solve(p.scene, 1e-5);
  auto rl = mean_residual(p.scene, loose), rt = mean_residual(p.scene, tight);
  BOOST_REQUIRE((rl.ok() && rt.ok()));
  BOOST_TEST(rt->mean_residual < rl->mean_residual);
  BOOST_TEST(rt->mean_residual < 1e-4);
  // The white furnace: the residual of the exact solution B = 2 is the closure error only.
  const auto f = prepared(data("tests/white_furnace.obj"), 0.25, 1);
  Solution exact;
  exact.bands = 1;
  for (int b = 0; b < 3; ++b) exact.radiosity[b].assign(f.scene.size(), 2.0);
  auto rf = mean_residual(f.scene, exact);
  BOOST_REQUIRE(rf.ok());
  BOOST_TEST(rf->mean_residual < 1e-12);
}

// The sampled residual (--residual-sample): K rows of N, the ratio estimate with its standard
// error. All rows = the exact mean bit for bit; a sample lands within a few standard errors of it.
BOOST_AUTO_TEST_CASE(sampled_mean_residual_estimates_the_full_one) {
  const auto p = prepared(data("cornell_box.obj"), 0.04, 1);
  const auto sol = solve(p.scene, 1e-3);
  const std::size_t n = p.scene.size();
  BOOST_TEST_REQUIRE(n > 1000u);
  const auto full = mean_residual(p.scene, sol);
  const auto every = mean_residual(p.scene, sol, {.sample = n});
  BOOST_REQUIRE((full.ok() && every.ok()));
  BOOST_TEST(every->mean_residual == full->mean_residual);
  BOOST_TEST(full->sampled == n);
  BOOST_TEST(full->standard_error == 0.0);
  const auto pick = residual_sample(n, 400, 1);
  BOOST_TEST(pick.size() == 400u);
  BOOST_TEST(std::is_sorted(pick.begin(), pick.end()));
  BOOST_TEST((std::adjacent_find(pick.begin(), pick.end()) == pick.end()));
  BOOST_TEST(pick.back() < n);
  BOOST_TEST((residual_sample(n, 400, 1) == pick));
  BOOST_TEST((residual_sample(n, 400, 2) != pick));
  int within = 0;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const auto est = mean_residual(p.scene, sol, {.sample = 400, .seed = seed});
    BOOST_REQUIRE(est.ok());
    BOOST_TEST(est->sampled == 400u);
    BOOST_TEST(est->standard_error > 0.0);
    BOOST_TEST(est->standard_error < 0.5 * full->mean_residual);
    BOOST_TEST(std::fabs(est->mean_residual - full->mean_residual) <= 4 * est->standard_error,
               "seed " << seed << ": " << est->mean_residual << " +- " << est->standard_error << " vs " << full->mean_residual);
    within += std::fabs(est->mean_residual - full->mean_residual) <= 2 * est->standard_error;
    BOOST_TEST(est->pairs < full->pairs);
  }
  BOOST_TEST(within >= 3);  // ~95 % of samples fall within two standard errors
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(row_cache)

BOOST_AUTO_TEST_CASE(a_tiny_budget_changes_time_not_results) {
  const auto p = prepared(data("cornell_box.obj"), 0.06, 4);
  const auto s_full = solve_standard(p.scene, {.tolerance = 1e-3});
  const auto s_tiny = solve_standard(p.scene, {.tolerance = 1e-3, .cache_mb = 0.05});
  BOOST_REQUIRE((s_full.ok() && s_tiny.ok()));
  BOOST_TEST(s_tiny->stats.cache_rows_unstored > 0u);
  BOOST_TEST(s_tiny->stats.cache_bytes <= 0.05 * 1024 * 1024);
  for (int b = 0; b < 3; ++b) BOOST_TEST(s_tiny->radiosity[b] == s_full->radiosity[b]);
  const auto b_full = blocked(p.scene, {.tolerance = 1e-3});
  const auto b_tiny = blocked(p.scene, {.tolerance = 1e-3, .cache_mb = 0.05});
  // The blocked solver's cells keep what fits their share and drop the least recently shot.
  std::uint64_t dropped = 0;
  for (const auto& c : b_tiny.cells) dropped += c.rows_dropped;
  BOOST_TEST(b_tiny.stats.cache_rows_unstored + dropped > 0u);
  for (int b = 0; b < 3; ++b) BOOST_TEST(b_tiny.radiosity[b] == b_full.radiosity[b]);
  BOOST_TEST(b_tiny.stats.cache_hits < b_full.stats.cache_hits);
}

BOOST_AUTO_TEST_CASE(ray_reuse_and_row_batches_change_time_not_results) {
  const auto s = frozen(data("cornell_box.obj"), 0.05);
  const auto cast_all = solve_standard(s, {.tolerance = 1e-4, .reuse_rays = false, .row_batch = 1});
  const auto reuse = solve_standard(s, {.tolerance = 1e-4, .reuse_rays = true, .row_batch = 1});
  const auto batched = solve_standard(s, {.tolerance = 1e-4, .reuse_rays = true, .row_batch = 8});
  BOOST_REQUIRE((cast_all.ok() && reuse.ok() && batched.ok()));
  BOOST_TEST(cast_all->stats.rays_reused == 0u);
  // Every pair is still decided, a third or more of them by the reverse pair's ray.
  BOOST_TEST(reuse->stats.rays + reuse->stats.rays_reused == cast_all->stats.rays);
  BOOST_TEST(reuse->stats.rays_reused * 3 > cast_all->stats.rays);
  BOOST_TEST(reuse->stats.interactions == cast_all->stats.interactions);
  // Batches build the likely next shooters' rows ahead: at least as many rows, far fewer batches.
  BOOST_TEST(batched->stats.interaction_lists >= reuse->stats.interaction_lists);
  BOOST_TEST(batched->stats.cache_hits > reuse->stats.cache_hits);
  // A pair's ray is cast in one direction (pair_ray), so re-using it changes nothing.
  for (int b = 0; b < 3; ++b) {
    BOOST_TEST(reuse->radiosity[b] == cast_all->radiosity[b]);  // bitwise
    BOOST_TEST(batched->radiosity[b] == cast_all->radiosity[b]);
  }
  check_ledger(*reuse);
  check_ledger(*batched);
}

BOOST_AUTO_TEST_CASE(blocked_and_unbatched_solves_do_not_depend_on_thread_count) {
  const auto p = prepared(data("cornell_box.obj"), 0.06, 4);
  auto run = [&](int threads) {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, threads);
    std::vector<Solution> out;
    out.push_back(solve_standard(p.scene, {.tolerance = 1e-3, .row_batch = 1, .speculate = false}).value());
    out.push_back(blocked(p.scene, {.tolerance = 1e-3}));
    out.push_back(blocked(p.scene, {.tolerance = 1e-3, .visibility = CellVisibility::Exact}));
    out.push_back(blocked(p.scene, {.tolerance = 1e-3, .mask_res = 16, .mask_kind = MaskKind::Octahedral}));
    return out;
  };
  const auto one = run(1), two = run(2);
  for (std::size_t k = 0; k < one.size(); ++k) {
    BOOST_TEST_INFO("solve " << k);
    BOOST_TEST(one[k].shots == two[k].shots);
    BOOST_TEST(one[k].stats.rays == two[k].stats.rays);
    for (int b = 0; b < 3; ++b) BOOST_TEST(one[k].radiosity[b] == two[k].radiosity[b]);  // bitwise
  }
}

BOOST_AUTO_TEST_CASE(batched_rows_do_not_depend_on_thread_count) {
  const auto s = frozen(data("cornell_box.obj"), 0.05);
  Solution one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = solve_standard(s, {.tolerance = 1e-4, .row_batch = 16}).value();
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = solve_standard(s, {.tolerance = 1e-4, .row_batch = 16}).value();
  }
  BOOST_TEST(one.stats.rays == two.stats.rays);
  for (int b = 0; b < 3; ++b) BOOST_TEST(one.radiosity[b] == two.radiosity[b]);  // bitwise
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(solve_monitor)

// The stop token set at shot N (here from the progress call at N) ends the solve exactly where
// --max-shots N does, in both solvers; the state() handed to that call is that same result; and
// the progress calls come at the multiples of every_shots.
BOOST_AUTO_TEST_CASE(a_stop_at_shot_n_is_the_max_shots_n_state_in_both_solvers) {
  const auto p = prepared(data("cornell_box.obj"), 0.1, 8);
  BOOST_REQUIRE(p.scene.cells.size() == 8u);
  for (const Method m : {Method::Standard, Method::Blocked}) {
    BOOST_TEST_CONTEXT((m == Method::Standard ? "standard" : "blocked")) {
      std::atomic<int> stop{0};
      std::vector<std::int64_t> calls;
      std::optional<Solution> seen;
      SolveMonitor mon{.stop = &stop, .every_shots = 40};
      mon.on_progress = [&](const ShotProgress& pr, const std::function<Expected<Solution>()>& state) {
        calls.push_back(pr.shots);
        if (pr.shots == 120) {
          auto st = state();
          BOOST_REQUIRE(st.ok());
          seen = std::move(*st);
          stop = 1;
        }
      };
      SolveOptions so{.method = m};
      so.shooting.tolerance = so.blocked.tolerance = 1e-6;
      so.shooting.monitor = so.blocked.monitor = &mon;
      auto stopped = solve(p.scene, so);
      BOOST_REQUIRE(stopped.ok());
      SolveOptions ref{.method = m};
      ref.shooting.tolerance = ref.blocked.tolerance = 1e-6;
      ref.shooting.max_shots = ref.blocked.max_shots = 120;
      auto capped = solve(p.scene, ref);
      BOOST_REQUIRE(capped.ok());
      BOOST_TEST(stopped->stopped);
      BOOST_TEST(!stopped->converged);
      BOOST_TEST(!capped->stopped);
      BOOST_TEST(stopped->shots == 120);
      BOOST_TEST(capped->shots == 120);
      BOOST_TEST(calls == (std::vector<std::int64_t>{40, 80, 120}), boost::test_tools::per_element());
      BOOST_REQUIRE(seen.has_value());
      for (const Solution* s : {&*stopped, &*seen}) {
        for (int b = 0; b < 3; ++b) BOOST_TEST((s->radiosity[b] == capped->radiosity[b]));  // bitwise
        for (int b = 0; b < 3; ++b) BOOST_TEST((s->unshot[b] == capped->unshot[b]));
        BOOST_TEST(s->energy.absorbed == capped->energy.absorbed);
        BOOST_TEST(s->energy.escaped == capped->energy.escaped);
        BOOST_TEST(s->energy.in_flight == capped->energy.in_flight);
        BOOST_TEST(s->unshot_fraction == capped->unshot_fraction);
      }
    }
  }
}

// A monitor that is called often and never stops changes nothing.
BOOST_AUTO_TEST_CASE(a_monitored_solve_is_bitwise_the_plain_one) {
  const auto p = prepared(data("cornell_box.obj"), 0.1, 8);
  for (const Method m : {Method::Standard, Method::Blocked}) {
    std::atomic<int> stop{0};
    std::size_t calls = 0;
    SolveMonitor mon{.stop = &stop, .every_shots = 7, .every_s = 1e-6};
    mon.on_progress = [&](const ShotProgress&, const std::function<Expected<Solution>()>& state) {
      if (++calls % 16 == 0) BOOST_REQUIRE(state().ok());
    };
    SolveOptions so{.method = m}, plain{.method = m};
    so.shooting.monitor = so.blocked.monitor = &mon;
    auto a = solve(p.scene, so), b = solve(p.scene, plain);
    BOOST_REQUIRE((a.ok() && b.ok()));
    BOOST_TEST(calls > 10u);
    BOOST_TEST(a->shots == b->shots);
    BOOST_TEST(a->converged);
    for (int k = 0; k < 3; ++k) BOOST_TEST((a->radiosity[k] == b->radiosity[k]));
  }
}

BOOST_AUTO_TEST_SUITE_END()
