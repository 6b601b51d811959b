// Polygon masks (MaskKind::Polygon): the blocked solver with the exact open region of each cell
// face crossed, against the standard solver and the portal masks.
#include <cellrad/testing/scene.h>

#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/blocked.h>
#include <cellrad/solver/progressive.h>

#include "polygon_masks.h"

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

// One face's region, cut by single shadows (detail::subtract after detail::drop_short_edges, as
// the cells do): the unit square [0, 1]², short edges of 1e-6 (kPolygonMaskShortEdgeRel · diag
// for diag = 1), slivers of 1e-12 of the face dropped.
BOOST_AUTO_TEST_SUITE(polygon_mask_face)

namespace {
namespace pm = cellrad::solver::detail;
using pm::ConvexPiece;
constexpr double kShort = 1e-6, kMinArea = 1e-12;
const ConvexPiece kSquare{{0, 0}, {1, 0}, {1, 1}, {0, 1}};
std::vector<ConvexPiece> cut(ConvexPiece shadow) {
  pm::drop_short_edges(shadow, kShort);
  std::vector<ConvexPiece> out;
  if (shadow.empty()) return {kSquare};  // as exits: a shadow narrower than kShort is not subtracted
  pm::subtract(kSquare, shadow, kMinArea, out);
  return out;
}
double total_area(const std::vector<ConvexPiece>& r) {
  double a = 0;
  for (const auto& p : r) a += pm::area(p);
  return a;
}
bool open_at(const std::vector<ConvexPiece>& r, pm::P2 q) {
  for (const auto& p : r)
    if (pm::contains(p, q, 1e-12)) return true;
  return false;
}
}  // namespace

// A shadow well above the short-edge length: exactly its area is removed, its centre closed.
BOOST_AUTO_TEST_CASE(a_square_shadow_removes_its_area) {
  const auto r = cut({{0.25, 0.25}, {0.75, 0.25}, {0.75, 0.75}, {0.25, 0.75}});
  BOOST_TEST(std::fabs(total_area(r) - 0.75) <= 1e-14);
  BOOST_TEST(!open_at(r, {0.5, 0.5}));
  BOOST_TEST(open_at(r, {0.1, 0.5}));
}

// A shadow smaller across than the short-edge length: not subtracted (the region stays whole).
// Before drop_short_edges, every edge of it was passed over and the fast path found the piece
// 'inside all' of none: the whole face was closed.
BOOST_AUTO_TEST_CASE(a_shadow_below_the_short_edge_length_leaves_the_face_open) {
  const double h = 1e-7;
  const auto r = cut({{0.5, 0.5}, {0.5 + h, 0.5}, {0.5 + h, 0.5 + h}, {0.5, 0.5 + h}});
  BOOST_TEST(std::fabs(total_area(r) - 1.0) <= 1e-14);
  BOOST_TEST(open_at(r, {0.1, 0.1}));
}

// A sliver shadow (two long edges 0.6 long, ends 1e-8): at most its own area may close, never
// the strip between its long lines across the whole face (which passing over its short ends
// did: the point (0.1, 0.5 + 5e-9), 0.1 beside the sliver, was closed).
BOOST_AUTO_TEST_CASE(a_sliver_shadow_does_not_cut_a_strip_across_the_face) {
  const double w = 1e-8;
  const auto r = cut({{0.2, 0.5}, {0.8, 0.5}, {0.8, 0.5 + w}, {0.2, 0.5 + w}});
  BOOST_TEST(total_area(r) >= 1.0 - 0.6 * w - 1e-14);
  BOOST_TEST(open_at(r, {0.1, 0.5 + w / 2}));
  BOOST_TEST(open_at(r, {0.9, 0.5 + w / 2}));
}

// A long shadow thin at one end only (a needle, its tip 1e-8 wide) keeps its true edges: it
// closes its inside and nothing beyond its tip.
BOOST_AUTO_TEST_CASE(a_needle_shadow_closes_its_inside_only) {
  const auto r = cut({{0.1, 0.4}, {0.9, 0.5}, {0.9, 0.5 + 1e-8}, {0.1, 0.6}});
  BOOST_TEST(!open_at(r, {0.2, 0.5}));
  BOOST_TEST(open_at(r, {0.95, 0.5}));
  // Its tip's two vertices merge: the shadow loses at most the thin triangle there (0.4 · 1e-8).
  BOOST_TEST(std::fabs(total_area(r) - (1.0 - 0.5 * 0.8 * 0.2)) <= 0.5 * 0.8 * 1e-8 + 1e-14);
}

// A region piece that is a sliver with short ends is empty after drop_short_edges (otherwise its
// two long lines would open the whole strip beyond its ends to contains()).
BOOST_AUTO_TEST_CASE(a_sliver_region_piece_is_dropped) {
  ConvexPiece sliver{{0.2, 0.5}, {0.8, 0.5}, {0.8, 0.5 + 1e-8}, {0.2, 0.5 + 1e-8}};
  BOOST_TEST(pm::contains(sliver, {0.5, 0.5 + 5e-9}, 0.0));
  pm::drop_short_edges(sliver, kShort);
  BOOST_TEST(sliver.empty());
  ConvexPiece near_duplicates{{0, 0}, {1, 0}, {1, 1e-9}, {1, 1}, {0, 1}, {1e-10, 1}};
  pm::drop_short_edges(near_duplicates, kShort);
  BOOST_TEST(near_duplicates.size() == 4u);
  BOOST_TEST(pm::area(near_duplicates) == 1.0);
}

BOOST_AUTO_TEST_SUITE_END()
