#define BOOST_TEST_MODULE meshing
#include <cellrad/testing/files.h>

#include <cellrad/meshing/mesher.h>
#include <cellrad/meshing/obj_reader.h>
#include <cellrad/meshing/tolerances.h>

#include <boost/test/unit_test.hpp>

#include <cmath>

using namespace cellrad;
using namespace cellrad::meshing;
using cellrad::testing::data;
using cellrad::testing::write_file;

namespace {

double polygon_area(const PatchSoup& s, std::size_t i, Vec3* normal = nullptr) {
  Vec3 N;
  const Vec3 p0 = s.vertices[s.indices[s.offsets[i]]];
  for (auto k = s.offsets[i] + 1; k + 1 < s.offsets[i + 1]; ++k)
    N += cross(s.vertices[s.indices[k]] - p0, s.vertices[s.indices[k + 1]] - p0);
  if (normal) *normal = N / length(N);
  return 0.5 * length(N);
}

double face_area(const InputScene& sc, std::size_t f) {
  Vec3 N;
  for (std::size_t k = 0; k < sc.face_size(f); ++k)
    N += cross(sc.face_vertex(f, k) - sc.face_vertex(f, 0),
               sc.face_vertex(f, (k + 1) % sc.face_size(f)) - sc.face_vertex(f, 0));
  return 0.5 * length(N);
}

/// Every patch convex (each corner turns the same way as the patch normal) and front-facing
/// like its source face; per-face areas conserved.
void check_mesh(const InputScene& sc, const MeshResult& m, double L) {
  const auto& s = m.patches;
  std::vector<double> area(sc.face_count(), 0.0);
  for (std::size_t i = 0; i < s.size(); ++i) {
    Vec3 n;
    area[s.source_face[i]] += polygon_area(s, i, &n);
    const auto b = s.offsets[i], e = s.offsets[i + 1];
    const std::size_t c = e - b;
    for (std::size_t k = 0; k < c; ++k) {
      const Vec3 p0 = s.vertices[s.indices[b + k]], p1 = s.vertices[s.indices[b + (k + 1) % c]],
                 p2 = s.vertices[s.indices[b + (k + 2) % c]];
      BOOST_TEST(dot(cross(p1 - p0, p2 - p1), n) >= -1e-12 * length(p1 - p0) * length(p2 - p1));
      if (L > 0) BOOST_TEST(length(p1 - p0) <= L * (1 + 1e-12));
    }
  }
  for (std::size_t f = 0; f < sc.face_count(); ++f)
    BOOST_TEST(std::fabs(area[f] - face_area(sc, f)) <= 1e-12 * face_area(sc, f));
}

}  // namespace

BOOST_AUTO_TEST_SUITE(obj_reader)

BOOST_AUTO_TEST_CASE(reads_cornell_box_with_materials) {
  auto sc = read_obj(data("cornell_box.obj"));
  BOOST_REQUIRE(sc.ok());
  BOOST_TEST(sc->face_count() == 19u);
  int emitters = 0;
  for (auto m : sc->face_material) emitters += sc->materials[m].emits();
  BOOST_TEST(emitters == 1);
  const auto b = face_bounds(*sc);
  BOOST_TEST(b.hi.x - b.lo.x == 0.556, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(b.hi.y - b.lo.y == 0.5488, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(b.hi.z - b.lo.z == 0.5592, boost::test_tools::tolerance(1e-12));
}

BOOST_AUTO_TEST_CASE(face_without_material_gets_documented_default) {
  auto p = write_file("nomat.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  auto sc = read_obj(p, {.require_emitter = false});
  BOOST_REQUIRE(sc.ok());
  const auto& m = sc->materials[sc->face_material[0]];
  BOOST_TEST(m.reflectance[0] == 0.5);
  BOOST_TEST(m.reflectance[2] == 0.5);
  BOOST_TEST(m.emission[1] == 0.0);
}

BOOST_AUTO_TEST_CASE(negative_indices_and_slashes) {
  auto p = write_file("neg.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf -3/1/1 -2//1 -1/1\n");
  auto sc = read_obj(p, {.require_emitter = false});
  BOOST_REQUIRE(sc.ok());
  BOOST_TEST(sc->face_indices[0] == 0u);
  BOOST_TEST(sc->face_indices[2] == 2u);
}

struct BadCase { const char* obj; const char* mtl; int line; const char* words; };

BOOST_AUTO_TEST_CASE(errors_name_file_and_line) {
  const BadCase cases[] = {
      {"v 0 0 0\nv 1 0 x\n", nullptr, 2, "cannot parse"},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", nullptr, 4, "out of range"},
      {"v 0 0 nan\n", nullptr, 1, "not finite"},
      {"v 0 inf 0\n", nullptr, 1, "not finite"},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nfoo 1 2\n", nullptr, 4, "unknown statement"},
      {"v 0 0 0\nv 1 0 0\nf 1 2\n", nullptr, 3, "at least 3"},
      {"mtllib bad.mtl\n", "newmtl a\nKd -0.1 0.5 0.5\n", 2, "[0, 1)"},  // (Kd 1 is clamped: below)
      {"mtllib bad.mtl\n", "newmtl a\nKe 1 -1 0\n", 2, "[0, 1e30]"},
      {"v 0 0 0\nusemtl nothere\n", nullptr, 2, "unknown material"},
  };
  int n = 0;
  for (const auto& c : cases) {
    const std::string name = "bad" + std::to_string(n++);
    if (c.mtl) write_file("bad.mtl", c.mtl);
    auto sc = read_obj(write_file(name + ".obj", c.obj));
    BOOST_REQUIRE(!sc.ok());
    BOOST_TEST_INFO(sc.error().to_string());
    BOOST_TEST(sc.error().line == c.line);
    BOOST_TEST(sc.error().message.find(c.words) != std::string::npos);
    BOOST_TEST(sc.error().file.find(c.mtl ? "bad.mtl" : name) != std::string::npos);
  }
}

BOOST_AUTO_TEST_CASE(kd_of_one_is_clamped_and_ignored_mtl_statements_counted) {
  write_file("white.mtl", "newmtl w\nKa 0.1 0.1 0.1\nKd 0.2 1 0.3\nKs 0 0 0\nKs 1 1 1\nillum 2\nKe 1\n"
                          "newmtl c\nKd 255 128 0\n");
  auto sc = read_obj(write_file("white.obj", "mtllib white.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl w\nf 1 2 3\n"));
  BOOST_REQUIRE_MESSAGE(sc.ok(), (sc.ok() ? std::string() : sc.error().to_string()));
  const auto& w = sc->materials[1];
  BOOST_TEST(w.reflectance[0] == 0.2);
  BOOST_TEST(w.reflectance[1] == cellrad::tol::kMaxReflectance);  // only the band >= 1
  BOOST_TEST(w.reflectance[2] == 0.3);
  BOOST_TEST(w.reflectance[1] < 1.0);
  BOOST_TEST(sc->materials[2].reflectance[0] == cellrad::tol::kMaxReflectance);
  BOOST_TEST(sc->materials[2].reflectance[2] == 0.0);
  BOOST_REQUIRE(sc->warnings.size() == 3u);  // two clamps (file:line each), one count of the rest
  BOOST_TEST(sc->warnings[0].find("white.mtl:3: Kd 1 in material 'w'") != std::string::npos, sc->warnings[0]);
  BOOST_TEST(sc->warnings[1].find("white.mtl:9: Kd 255") != std::string::npos, sc->warnings[1]);
  BOOST_TEST(sc->warnings[1].find("255") != std::string::npos);
  BOOST_TEST(sc->warnings[2].find("ignored 4 MTL statements") != std::string::npos, sc->warnings[2]);
  BOOST_TEST(sc->warnings[2].find("Ka 1, Ks 2, illum 1") != std::string::npos, sc->warnings[2]);
}

BOOST_AUTO_TEST_CASE(empty_scene_and_no_emitter_are_errors) {
  auto e = read_obj(write_file("empty.obj", "# nothing\n"));
  BOOST_REQUIRE(!e.ok());
  BOOST_TEST(e.error().message.find("empty scene") != std::string::npos);
  auto d = read_obj(write_file("dark.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
  BOOST_REQUIRE(!d.ok());
  BOOST_TEST(d.error().message.find("no emitter") != std::string::npos);
  auto m = read_obj(cellrad::testing::scratch() / "missing.obj");
  BOOST_REQUIRE(!m.ok());
  BOOST_TEST(m.error().message.find("no such file") != std::string::npos);
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(mesher)

BOOST_AUTO_TEST_CASE(patch_size_zero_keeps_convex_faces_whole) {
  auto sc = read_obj(data("tests/white_furnace.obj"));
  BOOST_REQUIRE(sc.ok());
  auto m = mesh_scene(*sc, {.patch_size = 0});
  BOOST_REQUIRE(m.ok());
  BOOST_TEST(m->patches.size() == 6u);
  check_mesh(*sc, *m, 0);
}

BOOST_AUTO_TEST_CASE(patch_size_bounds_every_edge_and_conserves_area) {
  auto sc = read_obj(data("cornell_box.obj"));
  BOOST_REQUIRE(sc.ok());
  for (double L : {0.2, 0.05, 0.013}) {
    auto m = mesh_scene(*sc, {.patch_size = L});
    BOOST_REQUIRE(m.ok());
    check_mesh(*sc, *m, L);
    for (std::size_t i = 0; i < m->patches.size(); ++i) BOOST_TEST(m->patches.source_face[i] < sc->face_count());
  }
}

BOOST_AUTO_TEST_CASE(default_patch_size_is_diagonal_over_40) {
  auto sc = read_obj(data("tests/white_furnace.obj"));
  auto m = mesh_scene(*sc, {});
  BOOST_REQUIRE(m.ok());
  BOOST_TEST(m->stats.patch_size_m == std::sqrt(3.0) / 40.0, boost::test_tools::tolerance(1e-15));
  // ceil(1 / (sqrt(3)/40)) = 24 divisions per side, 6 faces.
  BOOST_TEST(m->patches.size() == 6u * 24u * 24u);
}

BOOST_AUTO_TEST_CASE(non_convex_faces_split_into_convex_pieces) {
  // An L-shape and a tilted pentagon (general CDT + refinement path), both planar.
  auto p = write_file("shapes.obj",
                      "v 0 0 0\nv 2 0 0\nv 2 1 0\nv 1 1 0\nv 1 2 0\nv 0 2 0\n"
                      "v 0 0 1\nv 1 0 2\nv 1.5 1 3\nv 0.5 2 2.5\nv 0 1 1.5\n"
                      "f 1 2 3 4 5 6\nf 7 8 9 10 11\n");
  auto sc = read_obj(p, {.require_emitter = false});
  BOOST_REQUIRE(sc.ok());
  for (double L : {0.0, 0.3}) {
    auto m = mesh_scene(*sc, {.patch_size = L});
    BOOST_REQUIRE(m.ok());
    BOOST_TEST(m->stats.non_convex_split == 1u);
    check_mesh(*sc, *m, L);
  }
}

BOOST_AUTO_TEST_CASE(degenerate_faces_dropped_and_counted) {
  auto p = write_file("degen.obj",
                      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\n"
                      "f 1 2 3\nf 1 2 4\nf 1 1 2\nf 1 2 3 3\n");
  auto sc = read_obj(p, {.require_emitter = false});
  BOOST_REQUIRE(sc.ok());
  auto m = mesh_scene(*sc, {.patch_size = 0});
  BOOST_REQUIRE(m.ok());
  BOOST_TEST(m->stats.dropped_degenerate == 2u);  // collinear 1 2 4 and the repeated-vertex edge
  BOOST_TEST(m->patches.size() == 2u);            // 1 2 3 and 1 2 3 3 (repeat removed)
}

BOOST_AUTO_TEST_CASE(bow_tie_dropped_as_self_intersecting) {
  auto p = write_file("bowtie.obj", "v 0 0 0\nv 2 2 0\nv 2 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3 4\nf 1 3 5\n");
  auto sc = read_obj(p, {.require_emitter = false});
  auto m = mesh_scene(*sc, {.patch_size = 0});
  BOOST_REQUIRE(m.ok());
  BOOST_TEST(m->stats.dropped_self_intersecting == 1u);
  BOOST_TEST(m->patches.size() == 1u);
  auto only = read_obj(write_file("bowtie_only.obj", "v 0 0 0\nv 2 2 0\nv 2 0 0\nv 0 1 0\nf 1 2 3 4\n"),
                       {.require_emitter = false});
  BOOST_TEST(!mesh_scene(*only, {.patch_size = 0}).ok());  // nothing survives: an error, not an empty scene
}

BOOST_AUTO_TEST_SUITE_END()
