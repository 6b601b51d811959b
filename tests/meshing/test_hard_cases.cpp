// The hard cases of issue 6 at the meshing level: each input, the finding the triage reports, and
// what the policies do with it. The solves of the same cases are in tests/app/test_hard_cases_cli.cpp.
#include <cellrad/testing/files.h>

#include <cellrad/meshing/mesh_readers.h>
#include <cellrad/meshing/mesher.h>
#include <cellrad/meshing/obj_reader.h>
#include <cellrad/meshing/scene_reader.h>
#include <cellrad/meshing/tolerances.h>
#include <cellrad/meshing/triage.h>

#include <boost/test/unit_test.hpp>

#include <cmath>
#include <cstring>
#include <fstream>
#include <numbers>
#include <ostream>
#include <set>

using namespace cellrad;
using namespace cellrad::meshing;
using cellrad::testing::write_file;

namespace cellrad::meshing {
std::ostream& operator<<(std::ostream& o, FindingKind k) { return o << name(k); }
std::ostream& operator<<(std::ostream& o, Policy p) { return o << name(p); }
}  // namespace cellrad::meshing

namespace {

using Poly = std::vector<Vec3>;

/// A scene of polygons, each with its own vertices (shared ones are listed again by value).
InputScene scene_of(const std::vector<Poly>& polys, bool share_equal = true) {
  InputScene s;
  s.source = "test";
  for (const auto& p : polys) {
    for (const auto& v : p) {
      std::uint32_t id = static_cast<std::uint32_t>(s.vertices.size());
      if (share_equal)
        for (std::uint32_t k = 0; k < s.vertices.size(); ++k)
          if (s.vertices[k] == v) { id = k; break; }
      if (id == s.vertices.size()) s.vertices.push_back(v);
      s.face_indices.push_back(id);
    }
    s.face_offsets.push_back(static_cast<std::uint32_t>(s.face_indices.size()));
    s.face_material.push_back(0);
    s.face_line.push_back(static_cast<std::uint32_t>(s.face_line.size() + 1));
    s.face_group.push_back(0);
  }
  return s;
}

std::size_t count(const std::vector<Finding>& fs, FindingKind k) {
  std::size_t n = 0;
  for (const auto& f : fs) n += f.kind == k;
  return n;
}

const Finding* find(const std::vector<Finding>& fs, FindingKind k) {
  for (const auto& f : fs)
    if (f.kind == k) return &f;
  return nullptr;
}

TriageOptions with(std::initializer_list<const char*> specs) {
  TriageOptions o;
  for (auto s : specs) BOOST_REQUIRE(o.set(s).ok());
  return o;
}

Vec3 newell(const PolygonSoup& s, std::size_t i) {
  Vec3 N;
  const Vec3 p0 = s.vertices[s.indices[s.offsets[i]]];
  for (auto k = s.offsets[i] + 1; k + 1 < s.offsets[i + 1]; ++k)
    N += cross(s.vertices[s.indices[k]] - p0, s.vertices[s.indices[k + 1]] - p0);
  return N * 0.5;
}

double area(const PolygonSoup& s) {
  double a = 0;
  for (std::size_t i = 0; i < s.size(); ++i) a += length(newell(s, i));
  return a;
}

/// Every piece convex about its own normal.
bool all_convex(const PolygonSoup& s) {
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Vec3 n = newell(s, i);
    const auto b = s.offsets[i], c = s.offsets[i + 1] - b;
    for (std::size_t k = 0; k < c; ++k) {
      const Vec3 p0 = s.vertices[s.indices[b + k]], p1 = s.vertices[s.indices[b + (k + 1) % c]],
                 p2 = s.vertices[s.indices[b + (k + 2) % c]];
      if (dot(cross(p1 - p0, p2 - p1), n) < -1e-12 * length(p1 - p0) * length(p2 - p1) * length(n)) return false;
    }
  }
  return true;
}

const Poly kFloor{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};

/// A closed unit cube, every face counter-clockwise seen from outside.
std::vector<Poly> cube() {
  return {{{0, 0, 0}, {0, 1, 0}, {1, 1, 0}, {1, 0, 0}}, {{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}},
          {{0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1}}, {{1, 0, 0}, {1, 1, 0}, {1, 1, 1}, {1, 0, 1}},
          {{1, 1, 0}, {0, 1, 0}, {0, 1, 1}, {1, 1, 1}}, {{0, 1, 0}, {0, 0, 0}, {0, 0, 1}, {0, 1, 1}}};
}

}  // namespace

BOOST_AUTO_TEST_SUITE(hard_cases)

BOOST_AUTO_TEST_CASE(sliver_aspect_1e_8_is_a_needle_kept_by_default) {
  // 1 long, 1e-8 wide, next to a unit square so the scene is not the sliver alone.
  const auto s = scene_of({kFloor, {{0, 2, 0}, {1, 2, 0}, {1, 2 + 1e-8, 0}}});
  auto r = triage(s);
  BOOST_REQUIRE(!r.error);
  const auto* f = find(r.mesh.findings, FindingKind::Needle);
  BOOST_REQUIRE(f);
  BOOST_TEST(f->face == 1u);
  BOOST_TEST(f->action == Policy::Warn);
  BOOST_TEST(r.mesh.patches.size() == 2u);  // kept, meshed like any triangle
  auto skip = triage(s, with({"needle=skip"}));
  BOOST_REQUIRE(!skip.error);
  BOOST_TEST(skip.mesh.patches.size() == 1u);
  BOOST_TEST(skip.mesh.stats.dropped_degenerate == 1u);
  BOOST_TEST(triage(s, with({"needle=error"})).error.has_value());
}

BOOST_AUTO_TEST_CASE(zero_area_faces_are_skipped_and_counted) {
  const auto s = scene_of({kFloor, {{0, 0, 1}, {1, 0, 1}, {2, 0, 1}}, {{0, 0, 2}, {0, 0, 2}, {1, 0, 2}}});
  auto r = triage(s);
  BOOST_REQUIRE(!r.error);
  BOOST_TEST(count(r.mesh.findings, FindingKind::ZeroArea) == 2u);
  BOOST_TEST(r.mesh.stats.dropped_degenerate == 2u);
  BOOST_TEST(r.mesh.patches.size() == 1u);
  TriageOptions bad;
  BOOST_TEST(!bad.set("zero_area=repair").ok());  // nothing to repair: refused, with the reason
  auto e = triage(s, with({"zero_area=error"}));
  BOOST_REQUIRE(e.error.has_value());
  BOOST_TEST(e.error->message.find("zero_area") != std::string::npos);
  BOOST_TEST(e.error->line == 2);  // the first zero-area face, by its line
}

BOOST_AUTO_TEST_CASE(duplicated_vertices_within_1e_9_diag_are_merged) {
  const double d = 0.4 * tol::kMergeRel * std::sqrt(2.0);  // within the tolerance of diag sqrt(2)
  const auto s = scene_of({kFloor, {{1 + d, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1, 1 + d, 0}}}, false);
  auto r = triage(s);
  BOOST_REQUIRE(!r.error);
  // Exact copies (1,0,0)... are not in this scene: both are near-duplicates of the first face's.
  BOOST_TEST(count(r.mesh.findings, FindingKind::DuplicateVertex) == 2u);
  std::set<std::uint32_t> used(r.mesh.patches.indices.begin(), r.mesh.patches.indices.end());
  BOOST_TEST(used.size() == 6u);  // the two faces now share an edge
  // Farther than the tolerance: two vertices, no finding.
  const auto far = scene_of({kFloor, {{1 + 1e-6, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1 + 1e-6, 1, 0}}});
  BOOST_TEST(count(triage(far).mesh.findings, FindingKind::DuplicateVertex) == 0u);
  // warn keeps them apart.
  auto w = triage(s, with({"duplicate_vertex=warn"}));
  std::set<std::uint32_t> apart(w.mesh.patches.indices.begin(), w.mesh.patches.indices.end());
  BOOST_TEST(apart.size() == 8u);
}

BOOST_AUTO_TEST_CASE(coincident_coplanar_overlapping_faces_are_reported) {
  const Poly half{{0.5, 0.5, 0}, {1.5, 0.5, 0}, {1.5, 1.5, 0}, {0.5, 1.5, 0}};
  const Poly neighbour{{1, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1, 1, 0}};
  const Poly back{{0, 0, 0}, {0, 1, 0}, {1, 1, 0}, {1, 0, 0}};  // same square, facing down
  const auto s = scene_of({kFloor, kFloor, half, neighbour, back});
  auto r = triage(s);
  BOOST_REQUIRE(!r.error);
  std::set<std::pair<std::uint32_t, std::string>> got;
  for (const auto& f : r.mesh.findings)
    if (f.kind == FindingKind::CoplanarOverlap) got.emplace(f.face, f.detail.substr(0, 15));
  // 1 duplicates 0; 2 overlaps 0, 1 and 3 (partially); 3 only touches 0 and 1 along an edge; 4
  // is the back of 0 (a thin wall, not a finding).
  const std::set<std::pair<std::uint32_t, std::string>> want{
      {1, "overlaps face 0"}, {2, "overlaps face 0"}, {2, "overlaps face 1"}, {3, "overlaps face 2"}};
  BOOST_TEST((got == want));
  auto skip = triage(s, with({"coplanar_overlap=skip"}));
  BOOST_REQUIRE(!skip.error);
  std::set<std::uint32_t> faces(skip.mesh.patches.source_face.begin(), skip.mesh.patches.source_face.end());
  BOOST_TEST((faces == std::set<std::uint32_t>{0, 4}));
}

BOOST_AUTO_TEST_CASE(t_junctions_are_reported_and_repair_inserts_the_vertex) {
  // One big square beside two small ones: the small ones' shared corner (1, 0.5) is on the big one's edge.
  const auto s = scene_of({{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}},
                           {{1, 0, 0}, {2, 0, 0}, {2, 0.5, 0}, {1, 0.5, 0}},
                           {{1, 0.5, 0}, {2, 0.5, 0}, {2, 1, 0}, {1, 1, 0}}});
  auto r = triage(s);
  BOOST_REQUIRE(!r.error);
  const auto* f = find(r.mesh.findings, FindingKind::TJunction);
  BOOST_REQUIRE(f);
  BOOST_TEST(f->face == 0u);
  BOOST_TEST(count(r.mesh.findings, FindingKind::TJunction) == 1u);
  BOOST_TEST(r.mesh.patches.polygon_size(0) == 4u);  // warn: unchanged
  auto rep = triage(s, with({"t_junction=repair"}));
  BOOST_REQUIRE(!rep.error);
  BOOST_TEST(rep.mesh.patches.polygon_size(0) == 5u);  // the square now has the T vertex
  BOOST_TEST(all_convex(rep.mesh.patches));
  BOOST_TEST(area(rep.mesh.patches) == 2.0, boost::test_tools::tolerance(1e-14));
}

BOOST_AUTO_TEST_CASE(non_planar_quad_is_split_into_triangles) {
  const auto s = scene_of({{{0, 0, 0}, {1, 0, 0}, {1, 1, 0.1}, {0, 1, 0}}});
  auto r = triage(s);
  BOOST_REQUIRE(!r.error);
  BOOST_TEST(count(r.mesh.findings, FindingKind::NonPlanar) == 1u);
  BOOST_TEST(r.mesh.stats.non_planar_triangulated == 1u);
  BOOST_TEST(r.mesh.patches.size() == 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    BOOST_TEST(r.mesh.patches.polygon_size(i) == 3u);
    BOOST_TEST(newell(r.mesh.patches, i).z > 0);  // both triangles keep the quad's front
  }
  BOOST_TEST(triage(s, with({"non_planar=skip"})).error.has_value());  // nothing left
}

BOOST_AUTO_TEST_CASE(flipped_normal_in_a_closed_shell_is_reported_and_fixed_on_request) {
  auto faces = cube();
  std::reverse(faces[3].begin(), faces[3].end());
  const auto s = scene_of(faces);
  auto r = triage(s);
  BOOST_REQUIRE(!r.error);
  BOOST_TEST(count(r.mesh.findings, FindingKind::FlippedNormal) == 1u);
  BOOST_TEST(find(r.mesh.findings, FindingKind::FlippedNormal)->face == 3u);
  BOOST_TEST(newell(r.mesh.patches, 3).x < 0);  // warn: still flipped (not silently fixed)
  auto fixed = triage(s, with({"flipped_normal=repair"}));
  BOOST_REQUIRE(!fixed.error);
  BOOST_TEST(newell(fixed.mesh.patches, 3).x > 0);  // now outward like the other five
  // A consistent cube, and an open box with a flipped face, have no finding.
  BOOST_TEST(count(triage(scene_of(cube())).mesh.findings, FindingKind::FlippedNormal) == 0u);
  faces.pop_back();
  BOOST_TEST(count(triage(scene_of(faces)).mesh.findings, FindingKind::FlippedNormal) == 0u);
}

BOOST_AUTO_TEST_CASE(bow_tie_is_skipped_or_split_by_winding) {
  // Edges (0,0)-(3,1) and (3,0)-(0,2) cross at (2, 2/3): a counter-clockwise lobe of area 2 on the
  // left, a clockwise one of area 0.5 on the right.
  const Poly bow{{0, 0, 0}, {3, 1, 0}, {3, 0, 0}, {0, 2, 0}};
  const auto s = scene_of({kFloor, bow});
  auto r = triage(s);
  BOOST_REQUIRE(!r.error);
  BOOST_TEST(count(r.mesh.findings, FindingKind::SelfIntersecting) == 1u);
  BOOST_TEST(r.mesh.stats.dropped_self_intersecting == 1u);
  BOOST_TEST(r.mesh.patches.size() == 1u);
  auto rep = triage(s, with({"self_intersecting=repair"}));
  BOOST_REQUIRE(!rep.error);
  double up = 0, down = 0;
  for (std::size_t i = 0; i < rep.mesh.patches.size(); ++i) {
    if (rep.mesh.patches.source_face[i] != 1) continue;
    const Vec3 n = newell(rep.mesh.patches, i);
    (n.z > 0 ? up : down) += length(n);
  }
  // Each lobe faces the way its own boundary turns.
  BOOST_TEST(up == 2.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(down == 0.5, boost::test_tools::tolerance(1e-12));
  // A symmetric bow-tie has a zero Newell normal: still self-intersecting, not zero-area.
  const auto sym = scene_of({kFloor, {{0, 0, 1}, {1, 1, 1}, {1, 0, 1}, {0, 1, 1}}});
  BOOST_TEST(count(triage(sym).mesh.findings, FindingKind::SelfIntersecting) == 1u);
}

BOOST_AUTO_TEST_CASE(a_repair_too_large_to_bound_is_skipped_with_the_reason) {
  // One face of random coplanar vertices crosses itself ~n²/8 times: splitting 5000 of them grew
  // past 700 MB and 90 s. Above tol::kMaxWindingRepairVertices the repair is not attempted.
  for (std::size_t n : {std::size_t{40}, tol::kMaxWindingRepairVertices + 1, std::size_t{5000}}) {
    Poly face;
    std::uint64_t h = 12345;
    auto next = [&] { h = h * 6364136223846793005ull + 1442695040888963407ull; return double(h >> 11) / double(1ull << 53); };
    for (std::size_t k = 0; k < n; ++k) face.push_back({next(), next(), 2.0});
    const auto s = scene_of({kFloor, face});
    auto r = triage(s, with({"self_intersecting=repair"}));
    BOOST_REQUIRE(!r.error);
    const Finding* f = nullptr;
    for (const auto& x : r.mesh.findings)
      if (x.kind == FindingKind::SelfIntersecting) f = &x;
    BOOST_REQUIRE(f);
    std::size_t from_face = 0;
    for (std::size_t i = 0; i < r.mesh.patches.size(); ++i) from_face += r.mesh.patches.source_face[i] == 1;
    BOOST_TEST_INFO(n << " vertices: " << f->detail);
    if (n <= tol::kMaxWindingRepairVertices) {
      BOOST_TEST(f->action == Policy::Repair);
      BOOST_TEST(from_face > 0u);
    } else {
      BOOST_TEST(f->action == Policy::Skip);
      BOOST_TEST(f->detail.find("it is not split") != std::string::npos);
      BOOST_TEST(from_face == 0u);
    }
  }
}

BOOST_AUTO_TEST_CASE(collinear_and_repeated_vertices) {
  // A square with a repeated corner and a collinear midpoint: the repeat goes, the midpoint stays.
  const auto s = scene_of({{{0, 0, 0}, {0.5, 0, 0}, {1, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 0}}});
  auto r = triage(s);
  BOOST_REQUIRE(!r.error);
  BOOST_TEST(count(r.mesh.findings, FindingKind::RepeatedVertex) == 1u);
  BOOST_TEST(count(r.mesh.findings, FindingKind::NonConvex) == 0u);  // collinear is not reflex
  BOOST_REQUIRE(r.mesh.patches.size() == 1u);
  BOOST_TEST(r.mesh.patches.polygon_size(0) == 5u);
  BOOST_TEST(area(r.mesh.patches) == 1.0, boost::test_tools::tolerance(1e-15));
}

BOOST_AUTO_TEST_CASE(hundred_vertex_polygons) {
  Poly circle, star;
  for (int k = 0; k < 100; ++k) {
    const double a = 2 * std::numbers::pi * k / 100;
    circle.push_back({std::cos(a), std::sin(a), 0});
    const double rr = k % 2 ? 0.5 : 1.0;
    star.push_back({rr * std::cos(a), rr * std::sin(a), 2});
  }
  const auto s = scene_of({circle, star});
  auto r = triage(s);
  BOOST_REQUIRE(!r.error);
  BOOST_TEST(count(r.mesh.findings, FindingKind::NonConvex) == 1u);  // the star, split
  BOOST_TEST(r.mesh.patches.polygon_size(0) == 100u);                // the circle, whole
  BOOST_TEST(all_convex(r.mesh.patches));
  const double circle_area = 50 * std::sin(2 * std::numbers::pi / 100);
  const double star_area = 100 * 0.5 * 1.0 * 0.5 * std::sin(2 * std::numbers::pi / 100);
  BOOST_TEST(area(r.mesh.patches) == circle_area + star_area, boost::test_tools::tolerance(1e-12));
  const auto m = mesh_pieces(r.mesh.patches, 0.1);
  BOOST_TEST(all_convex(m.patches));
  BOOST_TEST(area(m.patches) == circle_area + star_area, boost::test_tools::tolerance(1e-12));
}

BOOST_AUTO_TEST_CASE(findings_are_invariant_under_translation_and_scale) {
  // Every tolerance is relative to the scene or the face, so moving or scaling the scene changes
  // no decision.
  auto faces = cube();
  std::reverse(faces[2].begin(), faces[2].end());
  faces.push_back({{0, 0, 2}, {1, 0, 2}, {1, 1, 2.1}, {0, 1, 2}});
  faces.push_back({{0, 0, 3}, {1, 0, 3}, {1, 1e-8, 3}});
  faces.push_back({{0, 0, 4}, {1, 1, 4}, {1, 0, 4}, {0, 1, 4}});
  auto kinds = [](const std::vector<Finding>& fs) {
    std::vector<std::pair<std::uint32_t, FindingKind>> out;
    for (const auto& f : fs) out.emplace_back(f.face, f.kind);
    return out;
  };
  const auto ref = kinds(triage(scene_of(faces)).mesh.findings);
  BOOST_TEST(ref.size() >= 4u);
  for (double scale : {1e-6, 1e6})
    for (double shift : {0.0, 1e7}) {
      auto moved = faces;
      for (auto& p : moved)
        for (auto& v : p) v = v * scale + Vec3{shift, shift, shift} * scale;
      BOOST_TEST_INFO("scale " << scale << " shift " << shift);
      BOOST_TEST((kinds(triage(scene_of(moved)).mesh.findings) == ref));
    }
}

BOOST_AUTO_TEST_CASE(policy_strings) {
  TriageOptions o;
  BOOST_TEST(o.set("t_junction=repair").ok());
  BOOST_TEST((o[FindingKind::TJunction] == Policy::Repair));
  BOOST_TEST(!o.set("t_junction").ok());
  BOOST_TEST(!o.set("nonsense=skip").ok());
  BOOST_TEST(!o.set("needle=fix").ok());
  BOOST_TEST(!o.set("coplanar_overlap=repair").ok());
  for (int k = 0; k < kFindingKinds; ++k) {
    const auto kind = static_cast<FindingKind>(k);
    BOOST_TEST((finding_kind(name(kind)) == kind));
    BOOST_TEST(allowed(kind, default_policy(kind)));
    BOOST_TEST(allowed(kind, Policy::Error));
  }
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(readers)

namespace {
void write_binary(const std::string& name, const std::string& bytes) {
  std::ofstream(cellrad::testing::scratch() / name, std::ios::binary) << bytes;
}
template <class T>
std::string raw(T v, bool big = false) {
  std::string s(sizeof(T), '\0');
  std::memcpy(s.data(), &v, sizeof(T));
  if (big) std::reverse(s.begin(), s.end());
  return s;
}
std::string stl_binary(const std::vector<std::array<float, 9>>& tris, std::uint32_t declared) {
  std::string s(80, ' ');
  s += raw(declared);
  for (const auto& t : tris) {
    for (int k = 0; k < 3; ++k) s += raw(0.0f);
    for (float v : t) s += raw(v);
    s += raw(std::uint16_t{0});
  }
  return s;
}
const char* kPlyHeader =
    "ply\nformat %s 1.0\ncomment a unit square\nelement vertex 4\nproperty double x\nproperty double y\n"
    "property double z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
std::string ply_header(const char* format) {
  char b[512];
  std::snprintf(b, sizeof b, kPlyHeader, format);
  return b;
}
}  // namespace

BOOST_AUTO_TEST_CASE(off_ply_stl_read_the_same_square) {
  const auto off = write_file("sq.off", "OFF\n# a comment\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  const auto ply = write_file("sq.ply", ply_header("ascii") + "0 0 0 9\n1 0 0 9\n1 1 0 9\n0 1 0 9\n4 0 1 2 3\n");
  std::string bin = ply_header("binary_big_endian");
  for (double v : {0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.}) {
    bin += raw(v, true);
    if (bin.size() % 25 == 0) {}
  }
  // Rebuild with the colour byte after each vertex.
  bin = ply_header("binary_big_endian");
  const double xyz[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  for (const auto& v : xyz) {
    for (double c : v) bin += raw(c, true);
    bin += raw(std::uint8_t{7});
  }
  bin += raw(std::uint8_t{4});
  for (std::int32_t i : {0, 1, 2, 3}) bin += raw(i, true);
  write_binary("sqb.ply", bin);
  const auto stl = write_file("sq.stl",
                              "solid sq\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   vertex 1 1 0\n"
                              "  endloop\n endfacet\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 1 0\n"
                              "   vertex 0 1 0\n  endloop\n endfacet\nendsolid sq\n");
  write_binary("sqb.stl", stl_binary({{0, 0, 0, 1, 0, 0, 1, 1, 0}, {0, 0, 0, 1, 1, 0, 0, 1, 0}}, 2));
  for (const auto& p : {off, ply, cellrad::testing::scratch() / "sqb.ply", stl, cellrad::testing::scratch() / "sqb.stl"}) {
    BOOST_TEST_INFO(p.string());
    auto s = read_scene(p, {.require_emitter = false});
    BOOST_REQUIRE_MESSAGE(s.ok(), (s.ok() ? "" : s.error().to_string()));
    BOOST_TEST(s->vertices.size() == 4u);  // STL corners shared by value
    auto t = triage(*s);
    BOOST_REQUIRE(!t.error);
    BOOST_TEST(area(t.mesh.patches) == 1.0, boost::test_tools::tolerance(1e-15));
    BOOST_TEST(newell(t.mesh.patches, 0).z > 0);
  }
  // Line numbers for text formats, element indices for binary ones.
  BOOST_TEST(read_off(off)->face_location(0) == off.string() + ":8");
  BOOST_TEST(read_stl(cellrad::testing::scratch() / "sqb.stl")->face_location(1).find("face #1") != std::string::npos);
  // Doubles stay doubles.
  auto far = write_file("far.off", "OFF\n3 1 0\n10000000.123456789 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  BOOST_TEST(read_off(far)->vertices[0].x == 10000000.123456789);
}

struct BadFile { const char* name; std::string text; int line; const char* words; };

BOOST_AUTO_TEST_CASE(malformed_files_are_errors_with_file_and_line) {
  const std::string ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                          "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const BadFile cases[] = {
      {"nan.off", "OFF\n3 1 0\n0 0 nan\n1 0 0\n0 1 0\n3 0 1 2\n", 3, "not finite"},
      {"inf.off", "OFF\n3 1 0\n0 0 0\n1 inf 0\n0 1 0\n3 0 1 2\n", 4, "not finite"},
      {"range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", 6, "out of range"},
      {"short.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", 6, "declares 4"},
      {"huge.off", "OFF\n3 2000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", 2, "more lines"},
      {"garbage.off", "OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n", 4, "cannot parse"},
      {"trailing.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\nextra\n", 7, "unexpected"},
      {"empty.off", "", 0, "empty"},
      {"nofaces.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", 2, "empty scene"},
      {"notoff.off", "PLY\n", 1, "not an OFF"},
      {"nan.ply", ply + "0 0 0\n1 0 nan\n0 1 0\n3 0 1 2\n", 11, "not finite"},
      {"range.ply", ply + "0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n", 13, "out of range"},
      {"two.ply", ply + "0 0 0\n1 0 0\n0 1 0\n2 0 1\n", 13, "at least 3"},
      {"extra.ply", ply + "0 0 0 5\n1 0 0\n0 1 0\n3 0 1 2\n", 10, "extra values"},
      {"noend.ply", "ply\nformat ascii 1.0\nelement vertex 3\n", 3, "end_header"},
      {"empty.ply", "", 1, "not a PLY"},
      {"nan.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 nan\nvertex 0 1 0\nendloop\nendfacet\nendsolid\n", 5, "not finite"},
      {"open.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n", 4, "ends inside"},
      {"empty.stl", "solid x\nendsolid x\n", 0, "empty scene"},
      {"blank.stl", "", 0, "not an STL"},
      {"bad.json", "{\n  \"meshes\": [\n    {\"file\": \"sq.off\", }\n  ]\n}\n", 3, "invalid JSON"},
      {"key.json", "{\n  \"meshes\": [\n    {\"file\": \"sq.off\"},\n    {\"file\": \"sq.off\", \"colour\": 1}\n  ]\n}\n", 4, "unknown key 'colour'"},
      {"rho.json", "{\"meshes\": [\n{\"file\": \"sq.off\", \"reflectance\": [0.5, 1.0, 0.5]}]}\n", 2, "[0, 1)"},
      {"neg.json", "{\"meshes\": [\n{\"file\": \"sq.off\", \"emission\": -1}]}\n", 2, "[0, 1e30]"},
      {"sing.json", "{\"meshes\": [\n{\"file\": \"sq.off\", \"scale\": [1, 0, 1]}]}\n", 2, "singular"},
      {"both.json", "{\"meshes\": [\n{\"file\": \"sq.off\", \"scale\": 2, \"transform\": [1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1]}]}\n", 2, "not both"},
      {"proj.json", "{\"meshes\": [\n{\"file\": \"sq.off\", \"transform\": [1,0,0,0,0,1,0,0,0,0,1,0,0,0,1,1]}]}\n", 2, "affine"},
      {"fmt.json", "{\"meshes\": [\n{\"file\": \"sq.dxf\"}]}\n", 2, "unsupported"},
      {"empty.json", "{\"meshes\": []}", 1, "empty scene"},
  };
  write_file("sq.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  for (const auto& c : cases) {
    const auto p = write_file(c.name, c.text);
    auto s = read_scene(p, {.require_emitter = false});
    BOOST_TEST_INFO(c.name << ": " << (s.ok() ? std::string("accepted") : s.error().to_string()));
    BOOST_REQUIRE(!s.ok());
    BOOST_TEST(s.error().line == c.line);
    BOOST_TEST(s.error().message.find(c.words) != std::string::npos);
    BOOST_TEST(s.error().file.find(c.name) != std::string::npos);
  }
  // Binary: the element index names the place.
  write_binary("nan.stl", stl_binary({{0, 0, 0, 1, 0, 0, 1, 1, 0}, {0, 0, 0, std::nanf(""), 1, 0, 0, 1, 0}}, 2));
  auto b = read_stl(cellrad::testing::scratch() / "nan.stl");
  BOOST_REQUIRE(!b.ok());
  BOOST_TEST(b.error().message.find("facet #1") != std::string::npos);
  write_binary("count.stl", stl_binary({{0, 0, 0, 1, 0, 0, 1, 1, 0}}, 1000));  // declares more than it has
  BOOST_TEST(!read_stl(cellrad::testing::scratch() / "count.stl").ok());
  std::string bin = ply_header("binary_little_endian");
  for (int k = 0; k < 4; ++k) { for (double c : {0.0, double(k), 0.0}) bin += raw(c); bin += raw(std::uint8_t{0}); }
  bin += raw(std::uint8_t{200});  // a list longer than the file
  write_binary("list.ply", bin);
  auto l = read_ply(cellrad::testing::scratch() / "list.ply");
  BOOST_REQUIRE(!l.ok());
  BOOST_TEST(l.error().message.find("face #0") != std::string::npos);
  // Unknown extension, and bare meshes without light in a solve.
  BOOST_TEST(read_scene(write_file("x.dxf", "0\n"), {}).error().message.find("unknown scene format") != std::string::npos);
  BOOST_TEST(read_scene(cellrad::testing::scratch() / "sq.off", {}).error().message.find("no emitter") != std::string::npos);
}

BOOST_AUTO_TEST_CASE(scene_file_combines_meshes_with_materials_and_transforms) {
  write_file("part.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  write_file("lamp.stl", "solid lamp\nfacet normal 0 0 -1\nouter loop\nvertex 0 0 0\nvertex 0 1 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid\n");
  write_file("room.mtl", "newmtl red\nKd 0.6 0.1 0.1\n");
  write_file("room.obj", "mtllib room.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\ng wall\nusemtl red\nf 1 2 3\n");
  const auto p = write_file("scene.json", R"({
  "comment": "three meshes",
  "meshes": [
    {"file": "part.off", "reflectance": [0.2, 0.3, 0.4]},
    {"file": "lamp.stl", "name": "lamp", "emission": 10, "translate": [0, 0, 2], "scale": 0.5},
    {"file": "room.obj", "transform": [[-1, 0, 0, 5], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}
  ]
})");
  auto s = read_scene(p);
  BOOST_REQUIRE_MESSAGE(s.ok(), (s.ok() ? "" : s.error().to_string()));
  BOOST_TEST(s->face_count() == 3u);
  BOOST_TEST(s->materials[s->face_material[0]].reflectance[2] == 0.4);
  BOOST_TEST(s->materials[s->face_material[1]].emission[0] == 10.0);
  BOOST_TEST(s->materials[s->face_material[2]].name == "room/red");
  BOOST_TEST(s->groups[s->face_group[1]] == "lamp");
  BOOST_TEST(s->groups[s->face_group[2]] == "room/wall");
  BOOST_TEST(s->face_location(1).find("lamp.stl:2") != std::string::npos);
  // The lamp: scaled then moved.
  BOOST_TEST(s->face_vertex(1, 1).y == 0.5);
  BOOST_TEST(s->face_vertex(1, 1).z == 2.0);
  // The mirrored OBJ keeps its front: +z before, so still +z after the reversal.
  auto t = triage(*s);
  BOOST_REQUIRE(!t.error);
  for (std::size_t i = 0; i < t.mesh.patches.size(); ++i)
    if (t.mesh.patches.source_face[i] == 2) BOOST_TEST(newell(t.mesh.patches, i).z > 0);
  BOOST_TEST(!s->materials[s->face_material[0]].obstruction);  // not asked for
}

BOOST_AUTO_TEST_CASE(scene_file_marks_obstruction_only_meshes) {
  // "obstruction": true marks every material of the entry (an OBJ's MTL materials too); a value
  // that is not a boolean is refused at the entry's line.
  write_file("part.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  write_file("room.mtl", "newmtl red\nKd 0.6 0.1 0.1\nnewmtl blue\nKd 0.1 0.1 0.6\n");
  write_file("room.obj", "mtllib room.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\nusemtl blue\nf 1 3 2\n");
  const auto p = write_file("obstruction.json", R"({"meshes": [
    {"file": "part.off", "emission": 1},
    {"file": "part.off", "name": "screen", "obstruction": true, "translate": [0, 0, 1]},
    {"file": "room.obj", "obstruction": true, "translate": [0, 0, 2]}
  ]})");
  auto s = read_scene(p);
  BOOST_REQUIRE_MESSAGE(s.ok(), (s.ok() ? "" : s.error().to_string()));
  BOOST_REQUIRE(s->face_count() == 4u);
  BOOST_TEST(!s->materials[s->face_material[0]].obstruction);
  BOOST_TEST(s->materials[s->face_material[1]].obstruction);
  BOOST_TEST(s->materials[s->face_material[1]].name == "screen");
  BOOST_TEST(s->materials[s->face_material[2]].obstruction);
  BOOST_TEST(s->materials[s->face_material[3]].obstruction);
  BOOST_TEST(s->materials[s->face_material[3]].name == "room/blue");
  const auto bad = write_file("obstruction_bad.json", "{\"meshes\": [\n  {\"file\": \"part.off\", \"emission\": 1},\n"
                                                      "  {\"file\": \"part.off\", \"obstruction\": 1}\n]}");
  auto e = read_scene(bad);
  BOOST_REQUIRE(!e.ok());
  BOOST_TEST(e.error().message.find("'obstruction' must be true or false") != std::string::npos, e.error().message);
  BOOST_TEST(e.error().line == 3);
}

// Issue 16: what a reader echoes of a bad file is short and inert; a UTF-8 byte-order mark is
// not content; magnitudes the solver's arithmetic would overflow on are refused at file:line.
BOOST_AUTO_TEST_CASE(bad_tokens_are_echoed_capped_and_escaped) {
  // A 10 000-byte token with a NUL, an escape sequence and a non-ASCII byte in it.
  std::string token = "1\x1b[31mred";
  token += std::string(1, '\0');
  token += "\xff" + std::string(10000, 'x');
  const std::string obj = "v 0 0 0\nv 1 0 " + token + "\n";
  write_binary("echo.obj", obj);
  const std::string off = "OFF\n3 1 0\n0 0 0\n1 " + token + " 0\n0 1 0\n3 0 1 2\n";
  write_binary("echo.off", off);
  write_binary("echo_mtl.obj", "mtllib echo.mtl\n");
  write_binary("echo.mtl", "newmtl a\nKd " + token + "\n");
  for (const auto& [name, line] : {std::pair{"echo.obj", 2}, {"echo.off", 4}, {"echo_mtl.obj", 2}}) {
    auto s = read_scene(cellrad::testing::scratch() / name, {.require_emitter = false});
    BOOST_REQUIRE(!s.ok());
    const std::string m = s.error().to_string();
    BOOST_TEST_INFO(name << ": " << m);
    BOOST_TEST(s.error().line == line);
    BOOST_TEST(m.size() < 400u);  // the path, the reason and 40 escaped bytes, not 10 kB
    BOOST_TEST(m.find("\\x1b[31mred\\x00\\xff") != std::string::npos);
    BOOST_TEST(m.find("(10011 bytes)") != std::string::npos);
    for (unsigned char c : m) BOOST_TEST((c >= 0x20 && c < 0x7f));
  }
}

BOOST_AUTO_TEST_CASE(a_utf8_byte_order_mark_is_not_content) {
  const std::string bom = "\xEF\xBB\xBF";
  const std::string off = "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
  const std::string ply = "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
                          "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
  const std::string stl = "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nendloop\nendfacet\nendsolid s\n";
  const std::string obj = "mtllib bom.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nusemtl lamp\nf 1 2 3\n";
  write_binary("bom.mtl", bom + "newmtl lamp\nKe 1 1 1\n");
  write_binary("plain.off", off);
  write_binary("bom.json", bom + "{\"meshes\": [{\"file\": \"plain.off\", \"emission\": 1}]}\n");
  const std::pair<std::string, std::string> files[] = {
      {"bom.off", bom + off}, {"bom.ply", bom + ply}, {"bom.stl", bom + stl}, {"bom.obj", bom + obj}};
  for (const auto& [name, text] : files) write_binary(name, text);
  for (const char* name : {"bom.off", "bom.ply", "bom.stl", "bom.obj", "bom.json"}) {
    auto s = read_scene(cellrad::testing::scratch() / name, {.require_emitter = false});
    BOOST_TEST_INFO(name << ": " << (s.ok() ? std::string("accepted") : s.error().to_string()));
    BOOST_REQUIRE(s.ok());
    BOOST_TEST(s->face_count() == 1u);
    BOOST_TEST(s->vertices[1].x == 1.0);
  }
  auto lit = read_scene(cellrad::testing::scratch() / "bom.obj", {.require_emitter = true});
  BOOST_REQUIRE(lit.ok());  // the MTL's first line, after its BOM, was read as newmtl
  BOOST_TEST(lit->materials.back().emission[0] == 1.0);
}

BOOST_AUTO_TEST_CASE(magnitudes_that_would_overflow_are_refused_where_they_are) {
  const std::string ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
                          "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  struct Case { const char* name; std::string text; int line; };
  write_binary("sq1.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  const Case cases[] = {
      {"huge.obj", "v 0 0 0\nv 1e100 0 0\nv 0 1 0\nf 1 2 3\n", 2},
      {"huge.off", "OFF\n3 1 0\n0 0 0\n-2e15 0 0\n0 1 0\n3 0 1 2\n", 4},
      {"huge.ply", ply + "0 0 0\n1 1e308 0\n0 1 0\n3 0 1 2\n", 11},
      {"huge.stl", "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 1e200\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid\n", 4},
      {"huge.json", "{\"meshes\": [\n{\"file\": \"sq1.off\", \"scale\": 1e16}]}\n", 2},
  };
  for (const auto& c : cases) {
    write_binary(c.name, c.text);
    auto s = read_scene(cellrad::testing::scratch() / c.name, {.require_emitter = false});
    BOOST_TEST_INFO(c.name << ": " << (s.ok() ? std::string("accepted") : s.error().to_string()));
    BOOST_REQUIRE(!s.ok());
    BOOST_TEST(s.error().line == c.line);
    BOOST_TEST(s.error().message.find("1e15 m") != std::string::npos);
  }
  // 1e15 itself is accepted: the limit is inclusive.
  write_binary("edge.obj", "v 0 0 0\nv 1e15 0 0\nv 0 1 0\nf 1 2 3\n");
  BOOST_TEST(read_scene(cellrad::testing::scratch() / "edge.obj", {.require_emitter = false}).ok());
  // Binary STL: the facet names the place.
  write_binary("huge_bin.stl", stl_binary({{0, 0, 0, 1e20f, 0, 0, 0, 1, 0}}, 1));
  auto b = read_scene(cellrad::testing::scratch() / "huge_bin.stl", {.require_emitter = false});
  BOOST_REQUIRE(!b.ok());
  BOOST_TEST(b.error().message.find("facet #0") != std::string::npos);
  BOOST_TEST(b.error().message.find("1e+20") != std::string::npos);

  // Emission: 1e308 overflowed the energy sums (0 shots, "converged", energies null).
  write_binary("hot.json", "{\"meshes\": [\n{\"file\": \"sq1.off\", \"emission\": 1e308}]}\n");
  auto hot = read_scene(cellrad::testing::scratch() / "hot.json", {.require_emitter = false});
  BOOST_REQUIRE(!hot.ok());
  BOOST_TEST(hot.error().line == 2);
  BOOST_TEST(hot.error().message.find("1e+308") != std::string::npos);
  write_binary("hot.obj", "mtllib hot.mtl\n");
  write_binary("hot.mtl", "newmtl a\nKe 1e31 0 0\n");
  auto hot2 = read_scene(cellrad::testing::scratch() / "hot.obj", {.require_emitter = false});
  BOOST_REQUIRE(!hot2.ok());
  BOOST_TEST(hot2.error().line == 2);
  BOOST_TEST(hot2.error().message.find("1e+31") != std::string::npos);
}

BOOST_AUTO_TEST_CASE(confine_keeps_the_files_a_scene_names_inside_its_folder) {
  namespace fs = std::filesystem;
  const fs::path dir = cellrad::testing::scratch() / "confined";
  fs::create_directories(dir / "sub");
  std::ofstream(dir / "sub" / "in.mtl") << "newmtl lamp\nKe 1 1 1\n";
  std::ofstream(cellrad::testing::scratch() / "outside.mtl") << "newmtl lamp\nKe 1 1 1\n";
  std::ofstream(cellrad::testing::scratch() / "outside.off") << "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  std::error_code ec;
  fs::remove(dir / "link.mtl", ec);
  fs::create_symlink(cellrad::testing::scratch() / "outside.mtl", dir / "link.mtl");
  const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl lamp\nf 1 2 3\n";
  std::ofstream(dir / "ok.obj") << "mtllib sub/in.mtl\n" << tri;
  std::ofstream(dir / "up.obj") << "mtllib ../outside.mtl\n" << tri;
  std::ofstream(dir / "abs.obj") << "mtllib " << (cellrad::testing::scratch() / "outside.mtl").string() << "\n" << tri;
  std::ofstream(dir / "link.obj") << "mtllib link.mtl\n" << tri;
  std::ofstream(dir / "up.json") << "{\"meshes\": [\n{\"file\": \"../outside.off\", \"emission\": 1}]}\n";
  std::ofstream(dir / "obj.json") << "{\"meshes\": [\n{\"file\": \"up.obj\"}]}\n";
  const ReadOptions confined{.require_emitter = false, .confine = true};
  BOOST_TEST(read_scene(dir / "ok.obj", confined).ok());
  for (const char* name : {"up.obj", "abs.obj", "link.obj", "up.json", "obj.json"}) {
    BOOST_TEST(read_scene(dir / name, {.require_emitter = false}).ok(), name);  // fine without --confine
    auto s = read_scene(dir / name, confined);
    BOOST_TEST_INFO(name << ": " << (s.ok() ? std::string("accepted") : s.error().to_string()));
    BOOST_REQUIRE(!s.ok());
    BOOST_TEST(s.error().message.find("is outside the scene's folder") != std::string::npos);
    BOOST_TEST(s.error().line >= 1);
  }
}

BOOST_AUTO_TEST_CASE(an_oversized_json_scene_is_refused_before_parsing) {
  // Sparse: 65 MiB by its size, no disk used. Parsing it would build a tree of ~1 GiB.
  const auto p = cellrad::testing::scratch() / "big.json";
  write_binary("big.json", "{\"meshes\": []}");
  std::filesystem::resize_file(p, (65ull << 20));
  auto s = read_scene(p, {.require_emitter = false});
  BOOST_REQUIRE(!s.ok());
  BOOST_TEST(s.error().message.find("64 MiB limit") != std::string::npos);
}

BOOST_AUTO_TEST_SUITE_END()
