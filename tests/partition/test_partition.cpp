#define BOOST_TEST_MODULE partition
#include <cellrad/testing/scene.h>

#include <cmath>
#include <limits>
#include <map>
#include <set>

using namespace cellrad;
using cellrad::testing::data;

BOOST_AUTO_TEST_SUITE(freeze)

BOOST_AUTO_TEST_CASE(frozen_arrays_are_consistent) {
  auto in = meshing::read_obj(data("cornell_box.obj"));
  BOOST_REQUIRE(in.ok());
  auto m = meshing::mesh_scene(*in, {.patch_size = 0.05});
  BOOST_REQUIRE(m.ok());
  auto fr = partition::freeze(*in, m->patches);
  BOOST_REQUIRE(fr.ok());
  const auto& s = fr->scene;
  BOOST_TEST(s.size() == m->patches.size());
  BOOST_TEST(s.bands == 3);  // coloured walls
  BOOST_TEST(s.corner_offset.size() == s.size() + 1);
  BOOST_TEST(s.vx.size() == s.corner_offset.back());
  // Recentred on the bounding-box centre.
  BOOST_TEST(s.origin.x == 0.278, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(s.origin.y == 0.2744, boost::test_tools::tolerance(1e-12));
  double total = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    BOOST_TEST(std::fabs(length(s.normal(i)) - 1.0) < 1e-14);
    BOOST_TEST(s.area[i] > 0);
    total += s.area[i];
    // Centroid inside the cell box and on the patch plane.
    const Vec3 c = s.centroid(i);
    BOOST_TEST(std::fabs(dot(s.normal(i), c - s.corner(s.corner_offset[i]))) < 1e-15);
    BOOST_TEST((c.x >= s.cells[0].lo.x - 1e-15 && c.x <= s.cells[0].hi.x + 1e-15));  // fan average rounds
    BOOST_TEST(s.corner(s.corner_offset[i]).x == s.px[s.corner_point[s.corner_offset[i]]]);
  }
  // Surface of the box (open front) + two blocks; equal to the input faces' total area.
  double input_area = 0;
  for (std::size_t f = 0; f < in->face_count(); ++f) {
    Vec3 N;
    for (std::size_t k = 0; k < in->face_size(f); ++k)
      N += cross(in->face_vertex(f, k) - in->face_vertex(f, 0),
                 in->face_vertex(f, (k + 1) % in->face_size(f)) - in->face_vertex(f, 0));
    input_area += 0.5 * length(N);
  }
  BOOST_TEST(total == input_area, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(s.cells.size() == 1u);
  BOOST_TEST(s.cells[0].size() == s.size());
}

BOOST_AUTO_TEST_CASE(grey_scene_solves_one_band) {
  auto s = cellrad::testing::frozen(data("tests/white_furnace.obj"), 0.5);
  BOOST_TEST(s.bands == 1);
  BOOST_TEST(s.size() == 24u);
}

BOOST_AUTO_TEST_SUITE_END()

// ---------------------------------------------------------------------------------------------
#include <cellrad/partition/clip.h>
#include <cellrad/partition/grid.h>

namespace {

using Polys = std::vector<std::vector<Vec3>>;

meshing::InputScene scene_of(const Polys& polys) {
  meshing::InputScene s;
  s.source = "(test)";
  for (const auto& poly : polys) {
    for (const auto& p : poly) {
      s.face_indices.push_back(static_cast<std::uint32_t>(s.vertices.size()));
      s.vertices.push_back(p);
    }
    s.face_offsets.push_back(static_cast<std::uint32_t>(s.face_indices.size()));
    s.face_material.push_back(0);
    s.face_line.push_back(0);
    s.face_group.push_back(0);
  }
  return s;
}

double area_of(const meshing::PolygonSoup& s, std::size_t i, Vec3* n = nullptr) {
  Vec3 N;
  const Vec3 p0 = s.vertices[s.indices[s.offsets[i]]];
  for (auto k = s.offsets[i] + 1; k + 1 < s.offsets[i + 1]; ++k)
    N += cross(s.vertices[s.indices[k]] - p0, s.vertices[s.indices[k + 1]] - p0);
  if (n) *n = N / length(N);
  return 0.5 * length(N);
}

struct Clipped {
  meshing::InputScene in;
  partition::Grid grid;
  partition::ClipResult r;
};

/// Clips `polys` on a grid over `box` and checks the invariants every clip must keep: each piece
/// convex, non-degenerate, finite, inside its cell; per-face areas conserved to 1e-12 relative.
Clipped clip_checked(const Polys& polys, std::array<int, 3> dims, meshing::Bounds box) {
  Clipped c;
  c.in = scene_of(polys);
  auto pieces = meshing::convex_pieces(c.in);
  BOOST_REQUIRE(pieces.ok());
  c.grid.dims = dims;
  c.grid.box = box;
  c.r = partition::clip_to_grid(pieces->patches, c.grid, box.diagonal());
  const auto& s = c.r.pieces;
  std::vector<double> area(c.in.face_count(), 0.0), orig(c.in.face_count(), 0.0);
  for (std::size_t i = 0; i < pieces->patches.size(); ++i) orig[pieces->patches.source_face[i]] += area_of(pieces->patches, i);
  for (std::size_t i = 0; i < s.size(); ++i) {
    Vec3 n;
    const double a = area_of(s, i, &n);
    BOOST_TEST(a > 0);
    area[s.source_face[i]] += a;
    const auto ijk = c.grid.coords(static_cast<int>(c.r.cell[i]));
    const std::size_t m = s.polygon_size(i);
    for (std::size_t k = 0; k < m; ++k) {
      const Vec3 p0 = s.vertices[s.indices[s.offsets[i] + k]];
      const Vec3 p1 = s.vertices[s.indices[s.offsets[i] + (k + 1) % m]];
      const Vec3 p2 = s.vertices[s.indices[s.offsets[i] + (k + 2) % m]];
      BOOST_TEST(is_finite(p0));
      BOOST_TEST(dot(cross(p1 - p0, p2 - p1), n) >= -1e-12 * length(p1 - p0) * length(p2 - p1));
      for (int ax = 0; ax < 3; ++ax) {
        BOOST_TEST(p0[ax] >= c.grid.plane(ax, ijk[ax]));
        BOOST_TEST(p0[ax] <= c.grid.plane(ax, ijk[ax] + 1));
      }
    }
  }
  // 1e-12 relative, plus what rounding the cut vertices to double can move the area by: each
  // moves by at most an ulp of the largest coordinate, times the face's longest edge.
  double pmax = 0, emax = 0;
  for (const auto& poly : polys)
    for (std::size_t k = 0; k < poly.size(); ++k) {
      for (int ax = 0; ax < 3; ++ax) pmax = std::max(pmax, std::fabs(poly[k][ax]));
      emax = std::max(emax, length(poly[(k + 1) % poly.size()] - poly[k]));
    }
  const double rounding = 8 * std::numeric_limits<double>::epsilon() * pmax * emax;
  for (std::size_t f = 0; f < orig.size(); ++f)
    BOOST_TEST(std::fabs(area[f] - orig[f]) <= 1e-12 * orig[f] + rounding);
  return c;
}

const meshing::Bounds kUnitBox{{0, 0, 0}, {1, 1, 1}};

std::vector<Vec3> square_z(double z, double x0, double y0, double x1, double y1) {
  return {{x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}};  // faces +z
}

}  // namespace

BOOST_AUTO_TEST_SUITE(grid)

BOOST_AUTO_TEST_CASE(factorisation_is_closest_to_cubes) {
  meshing::Bounds room{{0, 0, 0}, {4, 2, 1}};
  BOOST_TEST((partition::grid_for(room, 8).dims == std::array<int, 3>{4, 2, 1}));
  BOOST_TEST((partition::grid_for(kUnitBox, 8).dims == std::array<int, 3>{2, 2, 2}));
  BOOST_TEST((partition::grid_for(kUnitBox, 1).dims == std::array<int, 3>{1, 1, 1}));
  BOOST_TEST(partition::grid_for(kUnitBox, 12).count() == 12);
  meshing::Bounds flat{{0, 0, 0}, {1, 1, 0}};  // no extent in z: never split there
  BOOST_TEST(partition::grid_for(flat, 4).dims[2] == 1);
  BOOST_TEST(!partition::grid_from_string(kUnitBox, "2x2").ok());
  BOOST_TEST(!partition::grid_from_string(flat, "1x1x2").ok());
  BOOST_TEST(partition::grid_from_string(kUnitBox, "3x1x2")->count() == 6);
}

BOOST_AUTO_TEST_CASE(auto_partitions_fit_half_the_l2) {
  const auto a = partition::auto_partitions(7070, 272);
  BOOST_TEST(a.partitions >= 1);
  BOOST_TEST(double(7070) * 272 / a.partitions <= 0.5 * double(a.l2_bytes));
  BOOST_TEST(double(7070) * 272 / std::max(1, a.partitions - 1) > 0.5 * double(a.l2_bytes));
  BOOST_TEST(!a.reasoning.empty());
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(clipping)

BOOST_AUTO_TEST_CASE(square_crossing_one_two_and_three_planes) {
  const auto sq = square_z(0.3, 0.1, 0.2, 0.9, 0.7);
  BOOST_TEST(clip_checked({sq}, {2, 1, 1}, kUnitBox).r.pieces.size() == 2u);
  BOOST_TEST(clip_checked({sq}, {2, 2, 1}, kUnitBox).r.pieces.size() == 4u);
  BOOST_TEST(clip_checked({sq}, {4, 1, 1}, kUnitBox).r.pieces.size() == 4u);  // planes 0.25, 0.5, 0.75
  // A tilted square crossing an x, a y and a z plane.
  const std::vector<Vec3> tilted{{0.1, 0.1, 0.1}, {0.9, 0.2, 0.3}, {0.8, 0.9, 0.9}, {0.0, 0.8, 0.7}};
  auto c = clip_checked({tilted}, {2, 2, 2}, kUnitBox);
  BOOST_TEST(c.r.pieces.size() >= 5u);
  BOOST_TEST(c.r.stats.clipped_faces == 1u);
}

BOOST_AUTO_TEST_CASE(triangle_with_a_vertex_exactly_on_a_plane) {
  // Vertex (0.5, 0.9) on the plane x = 0.5, the opposite edge crossing it: two triangles.
  auto c = clip_checked({{{0.2, 0.1, 0.4}, {0.8, 0.1, 0.4}, {0.5, 0.9, 0.4}}}, {2, 1, 1}, kUnitBox);
  BOOST_TEST(c.r.pieces.size() == 2u);
  for (std::size_t i = 0; i < c.r.pieces.size(); ++i) BOOST_TEST(c.r.pieces.polygon_size(i) == 3u);
  // Touching the plane at one vertex only: not cut at all.
  auto t = clip_checked({{{0.1, 0.1, 0.4}, {0.5, 0.3, 0.4}, {0.2, 0.9, 0.4}}}, {2, 1, 1}, kUnitBox);
  BOOST_TEST(t.r.pieces.size() == 1u);
  BOOST_TEST(t.r.cell[0] == 0u);
  BOOST_TEST(t.r.stats.clipped_faces == 0u);
}

BOOST_AUTO_TEST_CASE(face_in_a_cell_plane_goes_to_the_cell_it_faces) {
  // Two faces exactly in the plane z = 0.5, one facing up (+z), one facing down.
  auto up = square_z(0.5, 0.1, 0.1, 0.4, 0.4);
  auto down = square_z(0.5, 0.6, 0.6, 0.9, 0.9);
  std::reverse(down.begin(), down.end());
  auto c = clip_checked({up, down}, {1, 1, 2}, kUnitBox);
  BOOST_REQUIRE(c.r.pieces.size() == 2u);
  for (std::size_t i = 0; i < 2; ++i)
    BOOST_TEST(c.r.cell[i] == (c.r.pieces.source_face[i] == 0 ? 1u : 0u));
  BOOST_TEST(c.r.stats.in_plane_pieces == 2u);
  // The same rule on the exact path: an in-plane face also crossing an x plane.
  auto wide = square_z(0.5, 0.1, 0.1, 0.9, 0.4);
  auto w = clip_checked({wide}, {2, 1, 2}, kUnitBox);
  BOOST_REQUIRE(w.r.pieces.size() == 2u);
  for (std::size_t i = 0; i < 2; ++i) BOOST_TEST(w.grid.coords(static_cast<int>(w.r.cell[i]))[2] == 1);
}

BOOST_AUTO_TEST_CASE(sliver_crossing_a_plane) {
  // Aspect ratio 1e-8: 0.8 long, 8e-9 wide.
  auto c = clip_checked({{{0.1, 0.5, 0.5}, {0.9, 0.5, 0.5}, {0.9, 0.5 + 8e-9, 0.5}}}, {2, 1, 1}, kUnitBox);
  BOOST_TEST(c.r.pieces.size() == 2u);
  BOOST_TEST(c.r.stats.dropped_slivers == 0u);
}

BOOST_AUTO_TEST_CASE(non_convex_l_shape) {
  const std::vector<Vec3> L{{0.1, 0.1, 0.2}, {0.9, 0.1, 0.2}, {0.9, 0.4, 0.2},
                            {0.4, 0.4, 0.2}, {0.4, 0.9, 0.2}, {0.1, 0.9, 0.2}};
  auto c = clip_checked({L}, {2, 2, 1}, kUnitBox);
  BOOST_TEST(c.r.stats.clipped_faces == 1u);
  std::set<std::uint32_t> cells(c.r.cell.begin(), c.r.cell.end());
  BOOST_TEST(cells.size() == 3u);  // the L misses the cell x > 0.5, y > 0.5
}

BOOST_AUTO_TEST_CASE(shared_cut_vertices_round_to_one_index) {
  // Two squares sharing the edge y = 0.5 (and its two input vertices), both cut by the planes
  // x = 1/3 and x = 2/3: the cut points on the shared edge must be single vertices.
  meshing::InputScene in;
  in.vertices = {{0.1, 0.1, 0.3}, {0.9, 0.1, 0.3}, {0.9, 0.5, 0.3}, {0.1, 0.5, 0.3}, {0.9, 0.9, 0.3}, {0.1, 0.9, 0.3}};
  in.face_indices = {0, 1, 2, 3, 3, 2, 4, 5};
  in.face_offsets = {0, 4, 8};
  in.face_material = {0, 0};
  in.face_line = {1, 2};
  in.face_group = {0, 0};
  auto pieces = meshing::convex_pieces(in);
  BOOST_REQUIRE(pieces.ok());
  partition::Grid g;
  g.dims = {3, 1, 1};  // planes x = 1/3 and 2/3: neither exactly representable
  g.box = kUnitBox;
  auto r = partition::clip_to_grid(pieces->patches, g, kUnitBox.diagonal());
  BOOST_TEST(r.pieces.size() == 6u);
  // 6 input vertices + 2 cut points per square edge line (y = 0.1, 0.5, 0.9): 6 new ones.
  BOOST_TEST(r.pieces.vertices.size() == 12u);
}

BOOST_AUTO_TEST_CASE(translated_and_scaled_scenes_partition_alike) {
  const Polys base{square_z(0.3, 0.1, 0.2, 0.9, 0.7),
                   {{0.1, 0.1, 0.1}, {0.9, 0.2, 0.3}, {0.8, 0.9, 0.9}, {0.0, 0.8, 0.7}},
                   {{0.2, 0.1, 0.4}, {0.8, 0.1, 0.4}, {0.5, 0.9, 0.4}},
                   {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}}, {{0, 0, 1}, {1, 1, 1}, {1, 0, 1}}};
  auto topology = [&](double scale, double shift) {
    Polys p = base;
    for (auto& poly : p)
      for (auto& v : poly) v = v * scale + Vec3{shift, shift, shift};
    const meshing::Bounds box{{shift, shift, shift}, {shift + scale, shift + scale, shift + scale}};
    auto c = clip_checked(p, {2, 3, 2}, box);
    std::vector<std::pair<std::uint32_t, std::size_t>> t;  // (cell, corners) per piece
    for (std::size_t i = 0; i < c.r.pieces.size(); ++i) t.push_back({c.r.cell[i], c.r.pieces.polygon_size(i)});
    std::sort(t.begin(), t.end());
    return t;
  };
  const auto ref = topology(1.0, 0.0);
  BOOST_TEST(ref.size() > 5u);
  BOOST_TEST((topology(1.0, 1e7) == ref));
  BOOST_TEST((topology(1e-6, 0.0) == ref));
}


BOOST_AUTO_TEST_SUITE_END()
