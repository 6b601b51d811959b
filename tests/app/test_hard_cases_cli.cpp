// The hard cases of issue 6 through the `cellrad` binary: each scene is solved (or refused) and
// the documented outcome asserted; where a solve runs, the energy ledger must balance and no
// output array may hold a NaN or a negative value. The meshing-level view of the same cases is
// tests/meshing/test_hard_cases.cpp.
#include <boost/test/unit_test.hpp>

#include <nlohmann/json.hpp>

#include <cellrad/testing/cli.h>

#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkNew.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataReader.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <vector>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const fs::path& dir() {
  static const fs::path d = ::cellrad::testing::scratch("hard");
  return d;
}

fs::path put(const std::string& name, const std::string& text) {
  std::ofstream(dir() / name, std::ios::binary) << text;
  return dir() / name;
}

using cellrad::testing::Run;
using cellrad::testing::slurp;

Run run_cli(const std::string& args) { return ::cellrad::testing::run_cellrad(dir(), args); }

const char* kMtl =
    "newmtl light\nKd 0.5 0.5 0.5\nKe 10 10 10\n"
    "newmtl white\nKd 0.7 0.7 0.7\n"
    "newmtl red\nKd 0.6 0.1 0.1\n"
    "newmtl black\nKd 0 0 0\n";

/// An OBJ from vertex lines and "material: f ..." face lines.
std::string obj(const std::vector<std::array<double, 3>>& v, const std::vector<std::pair<std::string, std::string>>& faces) {
  std::ostringstream o;
  o.precision(17);
  o << "mtllib m.mtl\n";
  for (const auto& p : v) o << "v " << p[0] << ' ' << p[1] << ' ' << p[2] << '\n';
  for (const auto& [m, f] : faces) o << "usemtl " << m << "\nf " << f << '\n';
  return o.str();
}

/// A floor (1x1 at y = 0, facing up) lit by a small light at y = 1 facing down, then `extra`.
std::vector<std::array<double, 3>> lit_floor_vertices() {
  return {{0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}, {0.4, 1, 0.4}, {0.6, 1, 0.4}, {0.6, 1, 0.6}, {0.4, 1, 0.6}};
}
std::vector<std::pair<std::string, std::string>> lit_floor_faces() { return {{"white", "1 2 3 4"}, {"light", "5 6 7 8"}}; }

struct Solved {
  json report;
  std::vector<double> radiosity, area;  // per patch: band 0 of radiosity, area
  std::vector<int> face;
};

/// Every cell array finite and >= 0, the ledger balanced; returns what was read.
Solved check_outputs(const fs::path& vtp, const fs::path& report) {
  Solved s;
  s.report = json::parse(slurp(report));
  const auto& e = s.report["energy_W"];
  const double emitted = e["emitted"].get<double>();
  BOOST_TEST(emitted > 0);
  const double sum = e["absorbed"].get<double>() + e["escaped"].get<double>() + e["unshot"].get<double>() +
                     e.value("in_flight", 0.0);
  BOOST_TEST(std::fabs(sum - emitted) <= 1e-9 * emitted, "ledger: emitted " << emitted << " vs sum " << sum);
  BOOST_TEST(std::fabs(e["imbalance"].get<double>()) <= 1e-9 * emitted);
  for (const char* k : {"absorbed", "escaped", "unshot"}) BOOST_TEST(e[k].get<double>() >= -1e-12 * emitted, k);
  vtkNew<vtkXMLPolyDataReader> r;
  r->SetFileName(vtp.c_str());
  r->Update();
  auto* pd = r->GetOutput();
  BOOST_REQUIRE(pd->GetNumberOfCells() > 0);
  auto* cd = pd->GetCellData();
  for (int a = 0; a < cd->GetNumberOfArrays(); ++a) {
    auto* arr = cd->GetArray(a);
    if (!arr) continue;
    bool ok = true;
    for (vtkIdType i = 0; i < arr->GetNumberOfTuples() && ok; ++i)
      for (int c = 0; c < arr->GetNumberOfComponents(); ++c) {
        const double x = arr->GetComponent(i, c);
        ok = ok && std::isfinite(x) && x >= 0;
      }
    BOOST_TEST(ok, "cell array " << arr->GetName() << " holds a NaN or a negative value");
  }
  auto* B = cd->GetArray("radiosity");
  auto* A = cd->GetArray("area");
  auto* F = cd->GetArray("source_face");
  BOOST_REQUIRE(B && A && F);
  for (vtkIdType i = 0; i < pd->GetNumberOfCells(); ++i) {
    s.radiosity.push_back(B->GetComponent(i, 0));
    s.area.push_back(A->GetTuple1(i));
    s.face.push_back(static_cast<int>(F->GetTuple1(i)));
  }
  return s;
}

/// Solves `scene` and checks the outputs; `args` are extra options.
Solved solve(const fs::path& scene, const std::string& args = "") {
  const auto vtp = fs::path(scene).replace_extension(".vtp"), rep = fs::path(scene).replace_extension(".json.out");
  const auto r = run_cli("solve " + scene.string() + " -q -o " + vtp.string() + " --report " + rep.string() + " " + args);
  BOOST_TEST_INFO(scene.filename().string() << ": " << r.err);
  BOOST_REQUIRE(r.code == 0);
  return check_outputs(vtp, rep);
}

json check(const fs::path& scene, const std::string& args = "", int expect = 0) {
  const auto rep = fs::path(scene).replace_extension(".check.json");
  const auto r = run_cli("check " + scene.string() + " -q --report " + rep.string() + " " + args);
  BOOST_TEST_INFO(scene.filename().string() << ": " << r.err);
  BOOST_REQUIRE(r.code == expect);
  return json::parse(slurp(rep));
}

std::size_t count(const json& report, const char* kind) { return report["counts"][kind].get<std::size_t>(); }

/// Area-weighted radiosity per input face.
std::map<int, double> per_face(const Solved& s) {
  std::map<int, std::pair<double, double>> acc;
  for (std::size_t i = 0; i < s.face.size(); ++i) {
    acc[s.face[i]].first += s.radiosity[i] * s.area[i];
    acc[s.face[i]].second += s.area[i];
  }
  std::map<int, double> out;
  for (const auto& [f, v] : acc) out[f] = v.first / v.second;
  return out;
}

void refused(const fs::path& scene, const std::string& words) {
  const auto vtp = fs::path(scene).replace_extension(".vtp"), rep = fs::path(scene).replace_extension(".json.out");
  const auto r = run_cli("solve " + scene.string() + " -q -o " + vtp.string() + " --report " + rep.string());
  BOOST_TEST_INFO(scene.filename().string() << ": " << r.err);
  BOOST_TEST(r.code == 2);
  BOOST_TEST(r.err.find(words) != std::string::npos);
  BOOST_TEST(!fs::exists(vtp));
  BOOST_TEST(!fs::exists(rep));
}

struct Setup {
  Setup() { put("m.mtl", kMtl); }
};

}  // namespace

BOOST_AUTO_TEST_SUITE(hard_cases_cli)

BOOST_FIXTURE_TEST_CASE(two_patches_sharing_an_edge_match_the_catalog_factor, Setup) {
  // Perpendicular unit squares with a common edge: the form factor has a log singularity along
  // the edge. Black receiver: absorbed = E·A·F12 (catalog C-14, W = H = 1).
  put("edge.mtl", "newmtl light\nKd 0 0 0\nKe 1 1 1\nnewmtl black\nKd 0 0 0\n");
  put("edge.obj", "mtllib edge.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\n"
                  "usemtl light\nf 1 2 3 4\nusemtl black\nf 1 5 6 2\n");
  const double pi = std::numbers::pi, r2 = std::sqrt(2.0);
  const double F = (pi / 2 - r2 * std::atan(1 / r2) + 0.25 * std::log(4.0 / 3.0 * 0.75 * 0.75)) / pi;
  for (double L : {0.1, 0.05}) {
    const auto s = solve(dir() / "edge.obj", "--patch-size " + std::to_string(L) + " --tolerance 1e-12");
    const double absorbed = s.report["energy_W"]["absorbed"].get<double>();
    BOOST_TEST(std::fabs(absorbed - F) <= (L > 0.07 ? 1e-3 : 3e-4) * F, "L " << L << ": " << absorbed << " vs " << F);
  }
}

BOOST_FIXTURE_TEST_CASE(sliver_is_warned_and_solved, Setup) {
  auto v = lit_floor_vertices();
  v.insert(v.end(), {{0, 0.5, 0}, {1, 0.5, 0}, {1, 0.5 + 1e-8, 0}});
  auto f = lit_floor_faces();
  f.push_back({"white", "9 11 10"});
  const auto p = put("sliver.obj", obj(v, f));
  BOOST_TEST(count(check(p), "needle") == 1u);
  solve(p);
  BOOST_TEST(solve(p).report["warnings"]["dropped_degenerate_faces"].get<int>() == 0);
  // Asked to, the triage drops it (check shows what a solve would do).
  BOOST_TEST(check(p, "--policy needle=skip")["findings"][0]["action"] == "skipped");
}

BOOST_FIXTURE_TEST_CASE(zero_area_faces_are_dropped_and_counted, Setup) {
  auto v = lit_floor_vertices();
  v.insert(v.end(), {{0, 0.5, 0}, {1, 0.5, 0}, {2, 0.5, 0}});
  auto f = lit_floor_faces();
  f.push_back({"white", "9 10 11"});
  f.push_back({"white", "9 9 10"});
  const auto s = solve(put("zero.obj", obj(v, f)));
  BOOST_TEST(s.report["warnings"]["dropped_degenerate_faces"].get<int>() == 2);
  for (int face : s.face) BOOST_TEST(face < 2);
}

BOOST_FIXTURE_TEST_CASE(duplicated_vertices_are_merged, Setup) {
  auto v = lit_floor_vertices();
  v.insert(v.end(), {{1, 0, 0}, {2, 0, 0}, {2, 0, 1}, {1 + 1e-12, 0, 1}});  // shares the floor's edge by copies
  auto f = lit_floor_faces();
  f.push_back({"white", "9 10 11 12"});
  const auto p = put("dups.obj", obj(v, f));
  const auto c = check(p);
  BOOST_TEST(count(c, "duplicate_vertex") == 2u);
  BOOST_TEST(c["ok"].get<bool>());
  solve(p);
}

BOOST_FIXTURE_TEST_CASE(coincident_coplanar_faces_are_reported_and_solved, Setup) {
  auto f = lit_floor_faces();
  f.push_back({"red", "1 2 3 4"});  // the floor again, in red
  const auto p = put("twice.obj", obj(lit_floor_vertices(), f));
  const auto c = check(p);
  BOOST_TEST(count(c, "coplanar_overlap") == 1u);
  BOOST_TEST(c["findings"][0]["face"].get<int>() == 2);
  solve(p);
  const auto e = check(p, "--policy coplanar_overlap=error", 2);  // refused, but the report is written
  BOOST_TEST(!e["ok"].get<bool>());
  BOOST_TEST(e["error"].get<std::string>().find("twice.obj:15") != std::string::npos);
}

BOOST_FIXTURE_TEST_CASE(t_junctions_are_reported_and_solved, Setup) {
  auto v = lit_floor_vertices();
  v.insert(v.end(), {{2, 0, 0}, {2, 0, 0.5}, {1, 0, 0.5}, {2, 0, 1}});
  auto f = lit_floor_faces();
  f.push_back({"white", "4 12 10 9"});  // two quads beside the floor, meeting at (1, 0, 0.5)
  f.push_back({"white", "12 3 11 10"});
  const auto p = put("tj.obj", obj(v, f));
  const auto c = check(p);
  BOOST_TEST(count(c, "t_junction") == 1u);
  BOOST_TEST(c["findings"][0]["face"].get<int>() == 0);
  const auto a = solve(p, "--patch-size 0.1");
  BOOST_TEST(count(check(p, "--policy t_junction=repair"), "t_junction") == 1u);
  (void)a;
}

BOOST_FIXTURE_TEST_CASE(non_planar_quad_is_triangulated, Setup) {
  auto v = lit_floor_vertices();
  v.insert(v.end(), {{0, 0.2, 2}, {1, 0.2, 2}, {1, 0.4, 3}, {0, 0.2, 3}});
  auto f = lit_floor_faces();
  f.push_back({"white", "9 12 11 10"});
  const auto s = solve(put("twist.obj", obj(v, f)));
  BOOST_TEST(s.report["warnings"]["non_planar_faces_triangulated"].get<int>() == 1);
}

BOOST_FIXTURE_TEST_CASE(flipped_normal_is_reported_then_fixed, Setup) {
  // A closed box lit inside, every face facing in but the floor (listed clockwise: facing out).
  const std::vector<std::array<double, 3>> v{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  const std::vector<std::pair<std::string, std::string>> f{
      {"white", "1 4 3 2"}, {"light", "5 8 7 6"}, {"white", "1 5 6 2"},
      {"white", "2 6 7 3"}, {"white", "3 7 8 4"}, {"white", "1 4 8 5"}};
  const auto p = put("flip.obj", obj(v, f));
  const auto c = check(p);
  BOOST_TEST(count(c, "flipped_normal") == 1u);
  BOOST_TEST(c["findings"][0]["face"].get<int>() == 0);
  BOOST_TEST(c["findings"][0]["action"] == "warned");
  const auto fixed = check(p, "--fix-orientation");
  BOOST_TEST(fixed["findings"][0]["action"] == "repaired");
  const auto s = solve(p, "--patch-size 0.25");
  // Warned, not fixed, in a solve: the flipped wall faces out and receives nothing.
  const auto B = per_face(s);
  BOOST_TEST(B.at(0) == 0.0);
  BOOST_TEST(B.at(2) > 0.0);
}

BOOST_FIXTURE_TEST_CASE(bow_tie_is_dropped, Setup) {
  auto v = lit_floor_vertices();
  v.insert(v.end(), {{0, 0.5, 0}, {3, 0.5, 1}, {3, 0.5, 0}, {0, 0.5, 2}});
  auto f = lit_floor_faces();
  f.push_back({"white", "9 10 11 12"});
  const auto p = put("bowtie.obj", obj(v, f));
  const auto s = solve(p);
  BOOST_TEST(s.report["warnings"]["dropped_self_intersecting_faces"].get<int>() == 1);
  BOOST_TEST(check(p, "--policy self_intersecting=repair")["findings"][0]["action"] == "repaired");
}

BOOST_FIXTURE_TEST_CASE(collinear_and_repeated_vertices, Setup) {
  auto v = lit_floor_vertices();
  v.push_back({0.5, 0, 0});
  auto f = lit_floor_faces();
  f[0] = {"white", "1 2 3 4 4 9 1"};
  const auto p = put("repeat.obj", obj(v, f));
  BOOST_TEST(count(check(p), "repeated_vertex") == 1u);
  const auto s = solve(p, "--patch-size 0");
  BOOST_TEST(s.face.size() == 2u);  // the floor stays one (pentagonal, convex) patch
}

namespace {
/// A room open at the front with a light and a block, on a 2^-20 grid so that adding 1e7 is exact.
fs::path conditioned_room(const std::string& name, double scale, double shift) {
  auto g = [](double x) { return std::round(x * 1048576.0) / 1048576.0; };
  std::vector<std::array<double, 3>> v;
  std::vector<std::pair<std::string, std::string>> f;
  auto quad = [&](const std::string& m, std::initializer_list<std::array<double, 3>> q) {
    std::string ids;
    for (const auto& p : q) {
      v.push_back({p[0] * scale + shift, p[1] * scale + shift, p[2] * scale + shift});
      ids += std::to_string(v.size()) + " ";
    }
    f.push_back({m, ids});
  };
  quad("white", {{0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}});
  quad("white", {{0, 1, 0}, {1, 1, 0}, {1, 1, 1}, {0, 1, 1}});
  quad("red", {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}});
  quad("white", {{0, 0, 0}, {0, 1, 0}, {0, 1, 1}, {0, 0, 1}});
  quad("white", {{1, 0, 0}, {1, 0, 1}, {1, 1, 1}, {1, 1, 0}});
  quad("light", {{g(0.3712), g(0.98113), g(0.38917)}, {g(0.6311), g(0.98113), g(0.38917)},
                 {g(0.6311), g(0.98113), g(0.61973)}, {g(0.3712), g(0.98113), g(0.61973)}});
  quad("white", {{g(0.2417), g(0.2631), g(0.2519)}, {g(0.2417), g(0.2631), g(0.5137)},
                 {g(0.5093), g(0.2631), g(0.5137)}, {g(0.5093), g(0.2631), g(0.2519)}});
  return put(name, obj(v, f));
}
}  // namespace

BOOST_FIXTURE_TEST_CASE(translated_and_scaled_scenes_give_the_same_radiosity, Setup) {
  const std::string common = " --tolerance 1e-11 --threads 2";
  const auto ref = per_face(solve(conditioned_room("cond.obj", 1, 0), "--patch-size 0.08" + common));
  struct Case { const char* name; double scale, shift; };
  // (Embree's coherent packet mode broke the scaled cases: 6.4e-3 and 3.6e-4; the solver uses
  // incoherent packets, which give the single-ray answers.)
  const Case cases[] = {{"cond_t7.obj", 1, 1e7}, {"cond_s6.obj", 1e-6, 0}, {"cond_S6.obj", 1e6, 0}};
  for (const auto& c : cases) {
    std::ostringstream L;
    L.precision(17);
    L << 0.08 * c.scale;
    const auto got = per_face(solve(conditioned_room(c.name, c.scale, c.shift), "--patch-size " + L.str() + common));
    BOOST_REQUIRE_EQUAL(got.size(), ref.size());
    double worst = 0;
    for (const auto& [face, b] : ref) {
      BOOST_REQUIRE(got.count(face) == 1u);
      worst = std::max(worst, std::fabs(got.at(face) - b) / b);
    }
    BOOST_TEST_MESSAGE(c.name << ": worst relative per-face radiosity difference " << worst);
    BOOST_TEST(worst <= 1e-9, c.name << ": " << worst);
  }
}

BOOST_FIXTURE_TEST_CASE(nan_inf_and_empty_files_are_refused, Setup) {
  const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  refused(put("nan.obj", "mtllib m.mtl\n" + tri + "v 0 nan 0\n"), "nan.obj:5:");
  refused(put("inf.obj", "mtllib m.mtl\nv inf 0 0\n"), "inf.obj:2:");
  refused(put("nan.off", "OFF\n3 1 0\n0 0 0\n1 0 -nan\n0 1 0\n3 0 1 2\n"), "nan.off:4:");
  refused(put("inf.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
                         "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 inf 0\n3 0 1 2\n"),
          "inf.ply:12:");
  refused(put("nan.stl", "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex nan 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid\n"),
          "nan.stl:5:");
  for (const char* e : {"obj", "off", "ply", "stl", "json"}) refused(put(std::string("empty.") + e, ""), "empty");
}

BOOST_FIXTURE_TEST_CASE(a_file_with_only_a_light, Setup) {
  const auto s = solve(put("alone.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl light\nf 1 2 3 4\n"));
  const auto& e = s.report["energy_W"];
  BOOST_TEST(e["absorbed"].get<double>() == 0.0);
  BOOST_TEST(e["escaped"].get<double>() == e["emitted"].get<double>(), boost::test_tools::tolerance(1e-12));
  for (double b : s.radiosity) BOOST_TEST(b == 10.0);
}

BOOST_FIXTURE_TEST_CASE(a_file_with_no_light, Setup) {
  refused(put("dark.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl white\nf 1 2 3\n"), "no emitter");
  refused(put("dark.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), "no emitter");
}

BOOST_FIXTURE_TEST_CASE(a_hundred_vertex_polygon, Setup) {
  std::vector<std::array<double, 3>> v = lit_floor_vertices();
  std::string ring;
  for (int k = 0; k < 100; ++k) {
    const double a = 2 * std::numbers::pi * k / 100;
    v.push_back({0.5 + 0.4 * std::cos(a), 0.01, 0.5 - 0.4 * std::sin(a)});
    ring += std::to_string(9 + k) + " ";
  }
  auto f = lit_floor_faces();
  f.push_back({"red", ring});
  const auto p = put("round.obj", obj(v, f));
  const double want = 50 * 0.16 * std::sin(2 * std::numbers::pi / 100);
  for (const char* L : {"0", "0.05"}) {
    const auto s = solve(p, std::string("--patch-size ") + L);
    double a = 0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < s.face.size(); ++i)
      if (s.face[i] == 2) { a += s.area[i]; ++n; }
    BOOST_TEST(a == want, boost::test_tools::tolerance(1e-12));
    if (std::string(L) == "0") BOOST_TEST(n == 1u);
  }
}

BOOST_FIXTURE_TEST_CASE(a_face_exactly_on_a_cell_plane, Setup) {
  // The 2x1x1 grid over x in [0, 1] cuts at x = 0.5, where a double-sided partition stands.
  auto v = lit_floor_vertices();
  v.insert(v.end(), {{0.5, 0, 0}, {0.5, 0.5, 0}, {0.5, 0.5, 1}, {0.5, 0, 1}});
  auto f = lit_floor_faces();
  f.push_back({"white", "9 10 11 12"});
  f.push_back({"white", "9 12 11 10"});
  const auto s = solve(put("onplane.obj", obj(v, f)), "--grid 2x1x1 --patch-size 0.1");
  BOOST_TEST(s.report["partition_detail"]["pieces_in_a_cell_plane"].get<int>() >= 2);
  BOOST_TEST(s.report["subscenes"].get<int>() == 2);
}

BOOST_FIXTURE_TEST_CASE(scene_file_combines_formats, Setup) {
  put("floor.off", "OFF\n4 1 0\n0 0 0\n0 0 1\n1 0 1\n1 0 0\n4 0 1 2 3\n");
  put("lamp.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                  "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n0.2 0 0\n0.2 0 0.2\n0 0 0.2\n4 0 1 2 3\n");
  const auto p = put("combined.json", R"({"meshes": [
    {"file": "floor.off", "reflectance": 0.7},
    {"file": "lamp.ply", "emission": [10, 10, 10], "translate": [0.4, 1, 0.4]}]})");
  const auto s = solve(p, "--patch-size 0.1");
  BOOST_TEST(s.report["input_faces"].get<int>() == 2);
  // The lamp faces -y (clockwise seen from above), down at the floor: the floor is lit.
  const auto B = per_face(s);
  BOOST_TEST(B.at(0) > 0.0);
}

BOOST_FIXTURE_TEST_CASE(check_prints_a_table_and_writes_report_and_vtk, Setup) {
  auto f = lit_floor_faces();
  f.push_back({"red", "1 2 3 4"});
  const auto p = put("checked.obj", obj(lit_floor_vertices(), f));
  const auto vtp = dir() / "checked_findings.vtp";
  const auto r = run_cli("check " + p.string() + " --report " + (dir() / "checked.json").string() + " --vtk " + vtp.string());
  BOOST_TEST_INFO(r.err);
  BOOST_REQUIRE(r.code == 0);
  for (const char* k : {"kind", "policy", "found", "coplanar_overlap", "flipped_normal", "the scene can be solved"})
    BOOST_TEST(r.out.find(k) != std::string::npos, k);
  const auto j = json::parse(slurp(dir() / "checked.json"));
  for (const char* k : {"findings", "counts", "policies", "ok", "input_faces"}) BOOST_TEST(j.contains(k), k);
  for (const char* k : {"kind", "face", "action", "detail"}) BOOST_TEST(j["findings"][0].contains(k), k);
  vtkNew<vtkXMLPolyDataReader> rd;
  rd->SetFileName(vtp.c_str());
  rd->Update();
  auto* finding = rd->GetOutput()->GetCellData()->GetArray("finding");
  BOOST_REQUIRE(finding);
  BOOST_TEST(finding->GetNumberOfTuples() == 3);
  BOOST_TEST(finding->GetTuple1(0) == -1.0);
  BOOST_TEST(finding->GetTuple1(2) == 8.0);  // coplanar_overlap, the 9th kind
  // Usage errors: exit 2, nothing written.
  const auto bad = run_cli("check " + p.string() + " --policy zero_area=repair --report " + (dir() / "bad.json").string());
  BOOST_TEST(bad.code == 2);
  BOOST_TEST(bad.err.find("does not apply") != std::string::npos);
  BOOST_TEST(!fs::exists(dir() / "bad.json"));
  BOOST_TEST(run_cli("check " + (dir() / "nothere.obj").string()).code == 2);
}

BOOST_AUTO_TEST_SUITE_END()
