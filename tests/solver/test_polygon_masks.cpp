// Polygon masks (MaskKind::Polygon): the blocked solver with the exact open region of each cell
// face crossed, against the standard solver and the portal masks.
#include <cellrad/testing/scene.h>

#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/blocked.h>
#include <cellrad/solver/progressive.h>

#include <cmath>

using namespace cellrad;
using namespace cellrad::solver;
using cellrad::testing::data;

namespace {

partition::FrozenScene scene_of(const char* file, double L, const char* grid) {
  auto p = pipeline::prepare(data(file), {.patch_size = L, .grid = grid});
  BOOST_REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().to_string()));
  return std::move(p->scene);
}
Solution standard(const partition::FrozenScene& s, double tol) {
  auto sol = solve_standard(s, {.tolerance = tol});
  BOOST_REQUIRE_MESSAGE(sol.ok(), (sol.ok() ? std::string() : sol.error().to_string()));
  return std::move(sol.value());
}
Solution blocked(const partition::FrozenScene& s, double tol, MaskKind kind) {
  auto sol = solve_blocked(s, {.tolerance = tol, .mask_kind = kind});
  BOOST_REQUIRE_MESSAGE(sol.ok(), (sol.ok() ? std::string() : sol.error().to_string()));
  return std::move(sol.value());
}
/// Power received per cell (Σ H·A over bands), W.
std::vector<double> received(const partition::FrozenScene& s, const Solution& sol) {
  std::vector<double> w(s.cells.size(), 0.0);
  for (std::size_t c = 0; c < s.cells.size(); ++c)
    for (auto i = s.cells[c].begin; i < s.cells[c].end; ++i)
      for (int b = 0; b < 3; ++b) w[c] += sol.irradiance[b][i] * s.area[i];
  return w;
}
/// Area-weighted mean |B_a − B_b| / mean B over patches, bands averaged.
double patch_difference(const partition::FrozenScene& s, const Solution& a, const Solution& b) {
  double total = 0;
  for (int band = 0; band < 3; ++band) {
    double num = 0, den = 0;
    for (std::size_t i = 0; i < s.size(); ++i) {
      num += s.area[i] * std::fabs(a.radiosity[band][i] - b.radiosity[band][i]);
      den += s.area[i] * b.radiosity[band][i];
    }
    total += num / den / 3;
  }
  return total;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(polygon_masks)

// One cell: no copies, so nothing of the masks is used: bitwise the standard solver.
BOOST_AUTO_TEST_CASE(one_cell_is_bitwise_the_standard_solver) {
  const auto s = scene_of("cornell_box.obj", 0.05, "1x1x1");
  const auto st = standard(s, 1e-4);
  const auto bl = blocked(s, 1e-4, MaskKind::Polygon);
  BOOST_TEST(bl.shots == st.shots);
  for (int b = 0; b < 3; ++b) BOOST_TEST(bl.radiosity[b] == st.radiosity[b]);  // bitwise
  BOOST_TEST(bl.energy.escaped == st.energy.escaped);
  BOOST_TEST(bl.stats.copies_forwarded == 0u);
  BOOST_TEST(bl.stats.mask_regions == 0u);
}

// The four-room building (data/tests/building_2x2, one cell per room, every cell plane through a
// wall slab and its door's reveals): the regions are exact, so the blocked solution is the
// standard one to within the convergence tolerance, patch by patch and room by room, where the
// portal masks' texels at the door edges lose light.
BOOST_AUTO_TEST_CASE(building_matches_the_standard_solver_where_portal_masks_do_not) {
  const auto s = scene_of("tests/building_2x2.obj", 0.5, "2x1x2");
  const auto st = standard(s, 1e-4);
  const auto poly = blocked(s, 1e-4, MaskKind::Polygon);
  const auto portal = blocked(s, 1e-4, MaskKind::Portal);
  const double d_poly = patch_difference(s, poly, st), d_portal = patch_difference(s, portal, st);
  BOOST_TEST_MESSAGE("patch difference: polygon " << d_poly << ", portal " << d_portal);
  BOOST_TEST(d_poly <= 2e-3);
  BOOST_TEST(d_portal > 2 * d_poly);
  const auto ws = received(s, st), wp = received(s, poly);
  for (std::size_t c = 0; c < s.cells.size(); ++c) BOOST_TEST(std::fabs(wp[c] - ws[c]) <= 5e-3 * ws[c]);
  BOOST_TEST(std::fabs(poly.energy.escaped - st.energy.escaped) <= 1e-3 * st.energy.emitted);
  // Most copies end in a wall: their regions empty, they are not forwarded (counted).
  BOOST_TEST(poly.stats.copies_stopped > poly.stats.copies_processed / 4);
  BOOST_TEST(poly.stats.mask_regions > 0u);
  BOOST_TEST(poly.stats.mask_region_vertices_max >= 3u);
  BOOST_TEST(poly.stats.mask_regions_capped == 0u);
}

// Two rooms joined by a 0.15 m wide door (scripts/make_building.py --rooms 2x1 --door-size
// 0.15x2 --lit first --furniture 0): narrower than a portal texel (0.5 m at R = 8), so no texel
// centre sees through it and the portal masks lose it (no copy forwarded, the dark room stays
// black); the polygon region keeps it and the dark room receives what the standard solver gives
// (measured: 1.3895 vs 1.3911 W).
BOOST_AUTO_TEST_CASE(a_door_narrower_than_a_texel_is_not_lost) {
  const auto s = scene_of("tests/building_slit.obj", 0.5, "2x1x1");
  BOOST_REQUIRE(s.cells.size() == 2u);
  const auto st = standard(s, 1e-5);
  const auto poly = blocked(s, 1e-5, MaskKind::Polygon);
  const auto portal = blocked(s, 1e-5, MaskKind::Portal);
  const auto ws = received(s, st), wp = received(s, poly), wt = received(s, portal);
  BOOST_TEST_MESSAGE("dark room: standard " << ws[0] << " " << ws[1] << ", polygon " << wp[0] << " " << wp[1]);
  const std::size_t dark = ws[0] < ws[1] ? 0 : 1;
  BOOST_TEST(ws[dark] > 1e-3 * ws[1 - dark]);
  BOOST_TEST(wt[dark] == 0.0);  // the portal masks closed the door
  BOOST_TEST(portal.stats.copies_forwarded == 0u);
  BOOST_TEST(std::fabs(wp[dark] - ws[dark]) <= 5e-3 * ws[dark]);  // converged far (1e-5): the dark room is 0.6 % of the light
  BOOST_TEST(poly.stats.copies_forwarded > 0u);
}

// The sealed building (no doors): every region the lit room computes is empty, so no copy ever
// leaves it; with doors some do.
BOOST_AUTO_TEST_CASE(an_empty_region_stops_the_copy) {
  const auto sealed = scene_of("tests/building_2x2_sealed.obj", 0.5, "2x1x2");
  const auto bl = blocked(sealed, 1e-3, MaskKind::Polygon);
  BOOST_TEST(bl.stats.copies_forwarded == 0u);
  BOOST_TEST(bl.stats.mask_regions == 0u);
  const auto open = scene_of("tests/building_2x2.obj", 0.5, "2x1x2");
  const auto bo = blocked(open, 1e-3, MaskKind::Polygon);
  BOOST_TEST(bo.stats.copies_forwarded > 0u);
  BOOST_TEST(bo.stats.copies_stopped > 0u);  // forwarded copies that found every region empty
}

BOOST_AUTO_TEST_SUITE_END()
