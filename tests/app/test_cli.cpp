#define BOOST_TEST_MODULE app
#include <boost/test/unit_test.hpp>

#include <nlohmann/json.hpp>

#include <cellrad/testing/cli.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>
#include <sys/wait.h>

namespace fs = std::filesystem;

namespace {

const fs::path& dir() {
  static const fs::path d = ::cellrad::testing::scratch("cli");
  return d;
}

void write(const std::string& name, const std::string& text) { std::ofstream(dir() / name) << text; }

using ::cellrad::testing::Run;
using ::cellrad::testing::slurp;

Run run_cli(const std::string& args) { return ::cellrad::testing::run_cellrad(dir(), args); }

const std::string kTri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";

}  // namespace

BOOST_AUTO_TEST_SUITE(cli)

BOOST_AUTO_TEST_CASE(bad_input_exits_2_names_the_line_and_writes_nothing) {
  write("ok.mtl", "newmtl light\nKe 1 1 1\nKd 0.5 0.5 0.5\n");
  write("rho.mtl", "newmtl light\nKe 1 1 1\nKd 0.5 -0.5 0.5\n");  // (Kd 1 is clamped, not refused)
  write("neg.mtl", "newmtl light\nKd 0.5 0.5 0.5\nKe 1 -2 1\n");
  struct Case { std::string name, obj, expect; };
  const Case cases[] = {
      {"unparsable", "mtllib ok.mtl\n" + kTri + "v 1 2 three\n", "unparsable.obj:5:"},
      {"range", "mtllib ok.mtl\n" + kTri + "usemtl light\nf 1 2 9\n", "range.obj:6:"},
      {"nan", "mtllib ok.mtl\nv 0 0 nan\n", "nan.obj:2:"},
      {"inf", "mtllib ok.mtl\nv 0 -inf 0\n", "inf.obj:2:"},
      {"rho", "mtllib rho.mtl\n" + kTri + "usemtl light\nf 1 2 3\n", "rho.mtl:3:"},
      {"negE", "mtllib neg.mtl\n" + kTri + "usemtl light\nf 1 2 3\n", "neg.mtl:3:"},
      {"dark", kTri + "f 1 2 3\n", "no emitter"},
      {"empty", "", "empty scene"},
  };
  for (const auto& c : cases) {
    write(c.name + ".obj", c.obj);
    const auto vtp = dir() / (c.name + ".vtp");
    const auto r = run_cli("solve " + (dir() / (c.name + ".obj")).string() + " -o " + vtp.string());
    BOOST_TEST_INFO(c.name << ": " << r.err);
    BOOST_TEST(r.code == 2);
    BOOST_TEST(r.err.find(c.expect) != std::string::npos);
    BOOST_TEST(!fs::exists(vtp));
    BOOST_TEST(!fs::exists(dir() / (c.name + ".json")));
  }
  const auto missing = run_cli("solve " + (dir() / "missing.obj").string());
  BOOST_TEST(missing.code == 2);
  BOOST_TEST(missing.err.find("missing.obj") != std::string::npos);
  const auto directory = run_cli("solve " + dir().string());  // exists but is not a file
  BOOST_TEST(directory.code == 2);
  const auto usage = run_cli("solve");
  BOOST_TEST(usage.code == 2);
  const auto option = run_cli("solve x.obj --tolerance -1");
  BOOST_TEST(option.code == 2);
}

BOOST_AUTO_TEST_CASE(solve_writes_vtp_and_report_with_the_documented_keys) {
  const auto vtp = dir() / "furnace.vtp", json = dir() / "furnace.json";
  const auto r = run_cli("solve " + ::cellrad::testing::data("tests/white_furnace.obj").string() + " --patch-size 0.25 --tolerance 1e-6 -o " +
                         vtp.string() + " --report " + json.string());
  BOOST_TEST_INFO(r.err);
  BOOST_REQUIRE(r.code == 0);
  BOOST_TEST(fs::exists(vtp));
  BOOST_TEST(r.out.find("patches") != std::string::npos);
  BOOST_TEST(r.out.find(vtp.string()) != std::string::npos);
  const auto j = nlohmann::json::parse(slurp(json));
  for (const char* k : {"input", "patches", "shots", "converged", "unshot_fraction", "bands", "timings_s", "energy_W"})
    BOOST_TEST(j.contains(k), k);
  for (const char* k : {"load", "mesh", "partition", "solve", "export", "total"})
    BOOST_TEST(j["timings_s"].contains(k), k);
  for (const char* k : {"emitted", "absorbed", "escaped", "unshot"}) BOOST_TEST(j["energy_W"].contains(k), k);
  BOOST_TEST(j["patches"].get<int>() == 96);
  BOOST_TEST(j["bands"].get<int>() == 1);
  BOOST_TEST(j["converged"].get<bool>());
  BOOST_TEST(j["unshot_fraction"].get<double>() < 1e-6);
  BOOST_TEST(j["energy_W"]["emitted"].get<double>() == 6.0, boost::test_tools::tolerance(1e-12));
}

// The blocked solver's report: each cell's memory, its parts summing to its total, its rows within
// its share, and (nothing dropped at 1024 MiB) the rows exactly the 12 bytes of every entry built.
BOOST_AUTO_TEST_CASE(memory_per_cell_in_the_blocked_report) {
  const std::string scene = ::cellrad::testing::data("tests/building_2x2.obj").string() +
                            " --patch-size 0.5 --grid 2x1x2 -q";
  auto report = [&](const std::string& name, const std::string& extra) {
    const auto r = run_cli("solve " + scene + " -o " + (dir() / (name + ".vtp")).string() + " " + extra);
    BOOST_TEST_INFO(r.err);
    BOOST_REQUIRE(r.code == 0);
    return nlohmann::json::parse(slurp(dir() / (name + ".json")));
  };
  for (const double mb : {1024.0, 0.25}) {
    const auto j = report(mb > 1 ? "cells_large" : "cells_tiny", "--solver blocked --cache-mb " + std::to_string(mb));
    BOOST_REQUIRE(j["cells"].size() == 4u);
    std::uint64_t rows = 0, patches = 0, budget = 0, dropped = 0;
    for (const auto& c : j["cells"]) {
      const auto& m = c["memory_bytes"];
      auto at = [&](const char* k) { return m[k].get<std::uint64_t>(); };
      BOOST_TEST(at("total") == at("geometry") + at("rows") + at("pair_table") + at("masks"));
      BOOST_TEST(at("rows") <= at("rows_peak"));
      BOOST_TEST(at("rows_peak") <= at("row_share"));
      BOOST_TEST(at("geometry") > 0u);
      rows += at("rows");
      budget += at("row_share") + at("pair_table");
      patches += c["patches"].get<std::uint64_t>();
      dropped += c["rows_dropped"].get<std::uint64_t>();
    }
    BOOST_TEST(patches == j["patches"].get<std::uint64_t>());
    BOOST_TEST(double(budget) <= mb * 1024 * 1024);
    BOOST_TEST(rows == j["row_cache"]["bytes"].get<std::uint64_t>());
    if (mb > 1) {
      BOOST_TEST(dropped == 0u);
      BOOST_TEST(rows == 12 * j["solver_stats"]["interactions"].get<std::uint64_t>());
    } else {
      BOOST_TEST(dropped > 0u);
    }
  }
  const auto standard = report("cells_standard", "--solver standard");
  BOOST_TEST(!standard.contains("cells"));
}

BOOST_AUTO_TEST_CASE(ray_reuse_counters_and_timings_in_the_report) {
  const std::string scene = ::cellrad::testing::data("cornell_box.obj").string() + " --patch-size 0.08 --tolerance 1e-3";
  auto report = [&](const std::string& name, const std::string& extra) {
    const auto vtp = dir() / (name + ".vtp");
    const auto r = run_cli("solve " + scene + " -q -o " + vtp.string() + " " + extra);
    BOOST_TEST_INFO(r.err);
    BOOST_REQUIRE(r.code == 0);
    return nlohmann::json::parse(slurp(dir() / (name + ".json")));
  };
  const auto reuse = report("reuse", "--residual");
  const auto all = report("cast_all", "--no-ray-reuse");
  const auto& a = reuse["solver_stats"];
  const auto& b = all["solver_stats"];
  BOOST_TEST(a["rays_reused"].get<std::uint64_t>() > 0u);
  BOOST_TEST(b["rays_reused"].get<std::uint64_t>() == 0u);
  // Every pair's visibility is still decided: by a ray of its own or by its reverse pair's.
  BOOST_TEST(a["rays"].get<std::uint64_t>() + a["rays_reused"].get<std::uint64_t>() ==
             b["rays"].get<std::uint64_t>());
  BOOST_TEST(a["interactions"].get<std::uint64_t>() == b["interactions"].get<std::uint64_t>());
  BOOST_TEST(reuse["row_cache"]["pair_table_bytes"].get<std::uint64_t>() > 0u);
  BOOST_TEST(all["row_cache"]["pair_table_bytes"].get<std::uint64_t>() == 0u);
  BOOST_TEST(reuse["peak_rss_MiB"].get<double>() > 0);
  // The residual pass is timed but kept out of `total`, which is the sum of the stages.
  const auto& t = reuse["timings_s"];
  BOOST_TEST(t.contains("residual"));
  BOOST_TEST(reuse["mean_residual"].get<double>() > 0);
  const double stages = t["load"].get<double>() + t["mesh"].get<double>() + t["partition"].get<double>() +
                        t["solve"].get<double>() + t["export"].get<double>();
  BOOST_TEST(t["total"].get<double>() == stages, boost::test_tools::tolerance(1e-9));
  BOOST_TEST(!all["timings_s"].contains("residual"));
}

BOOST_AUTO_TEST_CASE(exact_shadows_from_the_cli) {
  const std::string scene = ::cellrad::testing::data("cornell_box.obj").string() + " --patch-size 0.15 --tolerance 1e-2";
  const auto vtp = dir() / "exact.vtp";
  const auto r = run_cli("solve " + scene + " -q --shadows exact -o " + vtp.string());
  BOOST_TEST_INFO(r.err);
  BOOST_REQUIRE(r.code == 0);
  const auto j = nlohmann::json::parse(slurp(dir() / "exact.json"));
  BOOST_TEST(j["shadows"].get<std::string>() == "exact");
  const auto& st = j["shadow_stats"];
  const auto total = st["pairs_empty_shaft"].get<std::uint64_t>() + st["pairs_unoccluded"].get<std::uint64_t>() +
                     st["pairs_covered"].get<std::uint64_t>() + st["pairs_partial"].get<std::uint64_t>();
  BOOST_TEST(total == j["solver_stats"]["pairs_tested"].get<std::uint64_t>());
  BOOST_TEST(st["pairs_covered"].get<std::uint64_t>() > 0u);  // the blocks hide shooters
  BOOST_TEST(j["solver_stats"]["rays"].get<std::uint64_t>() == 0u);
  BOOST_TEST(run_cli("solve " + scene + " -q --shadows maybe -o " + vtp.string()).code == 2);
  BOOST_TEST(run_cli("solve " + scene + " -q --shadows exact --partitions 2 -o " + vtp.string()).code == 2);  // masks
  BOOST_TEST(run_cli("solve " + scene + " -q --shadows exact --partitions 2 --visibility exact -o " + vtp.string()).code == 0);
  const auto csv = dir() / "exact_vf.csv";
  BOOST_TEST(run_cli("viewfactors " + ::cellrad::testing::data("cornell_box.obj").string() + " -q --ff-order 2 --shadows exact -o " +
                     csv.string()).code == 0);
  const auto vf = nlohmann::json::parse(slurp(dir() / "exact_vf.json"));
  BOOST_TEST(vf["method"]["shadows"].get<std::string>() == "exact");

  // --obstruction: the two blocks (OBJ groups) block but have no rows: every other row's
  // factors are those with the blocks as rows (the CSV's shortest round-trip decimals), without
  // the columns of the blocks.
  const std::string groups = ::cellrad::testing::data("cornell_box.obj").string() + " -q --by group --ff-order 2 --shadows exact";
  const auto gcsv = dir() / "groups_vf.csv", ocsv = dir() / "obstruction_vf.csv";
  BOOST_REQUIRE(run_cli("viewfactors " + groups + " -o " + gcsv.string()).code == 0);
  BOOST_REQUIRE(run_cli("viewfactors " + groups + " --obstruction short_block --obstruction tall_block -o " + ocsv.string()).code == 0);
  const auto g = nlohmann::json::parse(slurp(dir() / "groups_vf.json"));
  const auto o = nlohmann::json::parse(slurp(dir() / "obstruction_vf.json"));
  BOOST_TEST(o["rows"].get<int>() == g["rows"].get<int>() - 2);
  BOOST_TEST(o["obstruction"]["faces"].get<int>() > 0);
  BOOST_TEST(o["obstruction"]["row_group"].size() == o["rows"].get<std::size_t>());
  auto entries = [&](const fs::path& path) {
    std::map<std::pair<int, int>, std::string> m;
    std::istringstream in(slurp(path));
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      const auto a = line.find(','), b = line.find(',', a + 1);
      m[{std::stoi(line.substr(0, a)), std::stoi(line.substr(a + 1, b - a - 1))}] = line.substr(b + 1);
    }
    return m;
  };
  const auto ge = entries(gcsv), oe = entries(ocsv);
  const auto kept = o["obstruction"]["row_group"].get<std::vector<int>>();
  std::size_t to_blocks = 0, matched = 0;
  for (const auto& [ij, F] : ge) {
    const auto I = std::find(kept.begin(), kept.end(), ij.first), J = std::find(kept.begin(), kept.end(), ij.second);
    if (I == kept.end() || J == kept.end()) { ++to_blocks; continue; }
    const auto it = oe.find({int(I - kept.begin()), int(J - kept.begin())});
    matched += it != oe.end() && it->second == F;
  }
  BOOST_TEST(matched == oe.size());
  BOOST_TEST(matched + to_blocks == ge.size());
  BOOST_TEST(to_blocks > 0u);
  const auto none = dir() / "obstruction_none.csv";
  const auto unknown = run_cli("viewfactors " + groups + " --obstruction no_such_group -o " + none.string());
  BOOST_TEST(unknown.code == 2);
  BOOST_TEST(unknown.err.find("no_such_group") != std::string::npos, unknown.err);
  BOOST_TEST(run_cli("viewfactors " + groups + " --obstruction tall_block --enforce-closure -o " + none.string()).code == 2);
  BOOST_TEST(!fs::exists(none));
}

BOOST_AUTO_TEST_CASE(viewfactors_obstruction_from_the_json_scene_and_with_vtk) {
  // Two unit squares 1 apart and a centred 0.5 x 0.5 screen midway. The screen marked
  // "obstruction": true in the scene gives the same matrix, byte for byte, as --obstruction screen
  // on the unmarked scene: 2 rows, the plate-to-plate factor the closed form's (0.0995062946, not
  // the unblocked 0.1998). --vtk now goes with it: the screen's face is written with obstruction 1.
  write("plate_lo.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  write("plate_hi.off", "OFF\n4 1 0\n0 0 1\n0 1 1\n1 1 1\n1 0 1\n4 0 1 2 3\n");
  write("screen.off", "OFF\n4 1 0\n0.25 0.25 0.5\n0.75 0.25 0.5\n0.75 0.75 0.5\n0.25 0.75 0.5\n4 0 1 2 3\n");
  const std::string plates = R"({"file": "plate_lo.off", "emission": 1}, {"file": "plate_hi.off"})";
  write("marked.json", "{\"meshes\": [" + plates + R"(, {"file": "screen.off", "obstruction": true}]})");
  write("unmarked.json", "{\"meshes\": [" + plates + R"(, {"file": "screen.off"}]})");
  const std::string opts = " -q --shadows exact --ff-tol 1e-9";
  const auto m = dir() / "marked_vf.csv", u = dir() / "unmarked_vf.csv", vtp = dir() / "marked_vf.vtp";
  const auto rm = run_cli("viewfactors " + (dir() / "marked.json").string() + opts + " -o " + m.string() + " --vtk " + vtp.string());
  BOOST_TEST_INFO(rm.err);
  BOOST_REQUIRE(rm.code == 0);
  BOOST_REQUIRE(run_cli("viewfactors " + (dir() / "unmarked.json").string() + opts + " --obstruction screen -o " + u.string()).code == 0);
  BOOST_TEST(slurp(m) == slurp(u));
  const auto j = nlohmann::json::parse(slurp(dir() / "marked_vf.json"));
  BOOST_TEST(j["rows"].get<int>() == 2);
  BOOST_TEST(j["obstruction"]["names"].get<std::vector<std::string>>() == std::vector<std::string>{"screen"});
  std::istringstream in(slurp(m));
  std::string line;
  double F01 = -1;
  std::getline(in, line);
  while (std::getline(in, line))
    if (line.rfind("0,1,", 0) == 0) F01 = std::stod(line.substr(4));
  BOOST_TEST(std::fabs(F01 - 0.0995062946) < 1e-8, F01);
  const std::string v = slurp(vtp);
  BOOST_TEST(v.find("Name=\"obstruction\"") != std::string::npos);
  BOOST_TEST(v.find("NumberOfPolys=\"3\"") != std::string::npos);  // the screen's face is in it
  // Without obstruction-only faces the .vtp has no such array (unchanged output).
  const auto plain = dir() / "unmarked_vf.vtp";
  BOOST_REQUIRE(run_cli("viewfactors " + (dir() / "unmarked.json").string() + opts + " -o " + u.string() + " --vtk " + plain.string()).code == 0);
  BOOST_TEST(slurp(plain).find("Name=\"obstruction\"") == std::string::npos);
  // --enforce-closure with a marked surface is refused as with --obstruction.
  const auto none = dir() / "marked_closure.csv";
  BOOST_TEST(run_cli("viewfactors " + (dir() / "marked.json").string() + opts + " --enforce-closure -o " + none.string()).code == 2);
  BOOST_TEST(!fs::exists(none));
}

BOOST_AUTO_TEST_CASE(viewfactors_of_the_unit_cube_match_the_catalog) {
  // Howell C-14 (perpendicular unit squares sharing an edge) and C-11 (parallel, opposite).
  const double adjacent = 0.20004377607540316, opposite = 0.19982489569838731;
  const auto csv = dir() / "cube_vf.csv", vtp = dir() / "cube_vf.vtp";
  const auto r = run_cli("viewfactors " + ::cellrad::testing::data("tests/white_furnace.obj").string() + " -q --ff-tol 1e-8 -o " +
                         csv.string() + " --vtk " + vtp.string());
  BOOST_TEST_INFO(r.err);
  BOOST_REQUIRE(r.code == 0);
  BOOST_TEST(fs::exists(vtp));
  std::istringstream in(slurp(csv));
  std::string line;
  std::getline(in, line);
  BOOST_TEST(line == "i,j,F_ij,name_i,name_j,area_i_m2");
  std::map<int, double> row_sum;
  int pairs = 0, near_catalog = 0;
  while (std::getline(in, line)) {
    int i = -1, j = -1;
    double F = -1;
    char c1 = 0, c2 = 0;
    std::istringstream l(line);
    l >> i >> c1 >> j >> c2 >> F;
    BOOST_REQUIRE((c1 == ',' && c2 == ',' && i != j));
    row_sum[i] += F;
    ++pairs;
    near_catalog += std::fabs(F - adjacent) <= 1e-6 || std::fabs(F - opposite) <= 1e-6;
  }
  BOOST_TEST(pairs == 30);
  BOOST_TEST(near_catalog == 30);
  for (const auto& [i, s] : row_sum) BOOST_TEST(s == 1.0, boost::test_tools::tolerance(1e-6));
  const auto j = nlohmann::json::parse(slurp(dir() / "cube_vf.json"));
  BOOST_TEST(j["rows"].get<int>() == 6);
  BOOST_TEST(j["reciprocity_max_rel"].get<double>() <= 1e-6);
  BOOST_TEST(j["row_sum_min"].get<double>() >= 1 - 1e-6);
  BOOST_TEST(j["row_sum_max"].get<double>() <= 1 + 1e-6);

  // --dense writes the whole matrix as NumPy .npy: magic, then 6 x 6 float64 after the header.
  const auto npy = dir() / "cube_vf.npy";
  BOOST_REQUIRE(run_cli("viewfactors " + ::cellrad::testing::data("tests/white_furnace.obj").string() + " -q --dense -o " +
                        npy.string()).code == 0);
  const std::string bytes = slurp(npy);
  BOOST_TEST(bytes.substr(0, 6) == std::string("\x93NUMPY"));
  BOOST_TEST(bytes.size() % 16 == (6 * 6 * 8) % 16);  // the header pads to a multiple of 16
  BOOST_TEST(bytes.find("(6, 6)") != std::string::npos);

  // Bad input: the same file:line message and exit code as solve, nothing written.
  write("vf_bad.obj", kTri + "f 1 2 7\n");
  const auto bad_out = dir() / "vf_bad.csv";
  const auto bad = run_cli("viewfactors " + (dir() / "vf_bad.obj").string() + " -o " + bad_out.string());
  BOOST_TEST(bad.code == 2);
  BOOST_TEST(bad.err.find("vf_bad.obj:4:") != std::string::npos, bad.err);
  BOOST_TEST(!fs::exists(bad_out));
}

/// The closed unit cube of data/tests/white_furnace.obj, fronts inward, one OBJ group per face;
/// `flip_top` reverses the top face (line 12) so that it faces out.
std::string named_cube(bool flip_top) {
  return std::string("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n") +
         "g bottom\nf 1 2 3 4\ng top\n" + (flip_top ? "f 6 7 8 5\n" : "f 5 8 7 6\n") +
         "g front\nf 1 5 6 2\ng back\nf 4 3 7 8\ng left\nf 1 4 8 5\ng right\nf 2 6 7 3\n";
}

/// The entries of a Matrix Market coordinate file as a dense row-major matrix.
std::vector<double> read_mtx(const fs::path& path, std::size_t& n) {
  std::istringstream in(slurp(path));
  std::string line;
  while (std::getline(in, line) && line.starts_with("%")) {}
  std::size_t cols = 0, nnz = 0;
  std::istringstream(line) >> n >> cols >> nnz;
  std::vector<double> F(n * n, 0.0);
  for (std::size_t k = 0; k < nnz && std::getline(in, line); ++k) {
    std::size_t i = 0, j = 0;
    double v = 0;
    std::istringstream(line) >> i >> j >> v;
    if (i >= 1 && i <= n && j >= 1 && j <= n) F[(i - 1) * n + (j - 1)] = v;
  }
  return F;
}

BOOST_AUTO_TEST_CASE(viewfactors_absolute_tolerance_bounds_every_estimate) {
  // --ff-abs-tol A: every pair's estimate is within max(EPS·F, A) plus rounding, and the report
  // says so; with --ff-order alone it still means adaptive; with --ff-tol 0 it is refused.
  const std::string cube = ::cellrad::testing::data("tests/white_furnace.obj").string();
  const auto out = dir() / "cube_abs.csv";
  const auto r = run_cli("viewfactors " + cube + " -q --ff-order 2 --ff-abs-tol 1e-3 -o " + out.string());
  BOOST_TEST_INFO(r.err);
  BOOST_REQUIRE(r.code == 0);
  const auto j = nlohmann::json::parse(slurp(dir() / "cube_abs.json"));
  BOOST_TEST(j["method"]["mode"].get<std::string>() == "adaptive");
  BOOST_TEST(j["method"]["ff_abs_tol"].get<double>() == 1e-3);
  BOOST_TEST(j["error_estimate_max"].get<double>() <= 1e-3 + 1e-12);
  // the same at the relative 1e-6 alone takes more kernel evaluations (the touching faces refine)
  const auto rel = run_cli("viewfactors " + cube + " -q --ff-order 2 --ff-tol 1e-6 -o " + (dir() / "cube_rel.csv").string());
  BOOST_REQUIRE(rel.code == 0);
  const auto jr = nlohmann::json::parse(slurp(dir() / "cube_rel.json"));
  BOOST_TEST(j["pair_stats"]["kernel_evaluations"].get<std::uint64_t>() <
             jr["pair_stats"]["kernel_evaluations"].get<std::uint64_t>());
  BOOST_TEST(jr["error_estimate_max"].get<double>() < 1e-6);
  const auto bad = run_cli("viewfactors " + cube + " -q --ff-tol 0 --ff-abs-tol 1e-3 -o " + (dir() / "cube_abs0.csv").string());
  BOOST_TEST(bad.code != 0);
  BOOST_TEST(bad.err.find("--ff-abs-tol needs the adaptive mode") != std::string::npos);
  BOOST_TEST(!fs::exists(dir() / "cube_abs0.csv"));
}

BOOST_AUTO_TEST_CASE(viewfactors_outputs_name_every_surface_and_its_area) {
  write("named_cube.obj", named_cube(false));
  const std::string scene = (dir() / "named_cube.obj").string();
  const auto csv = dir() / "named.csv";
  auto r = run_cli("viewfactors " + scene + " --ff-order 2 -o " + csv.string());
  BOOST_TEST_INFO(r.err);
  BOOST_REQUIRE(r.code == 0);
  // A fixed order has no estimate and says why, on stdout and in the report.
  BOOST_TEST(r.out.find("error estimate   none: fixed order") != std::string::npos, r.out);
  std::istringstream in(slurp(csv));
  std::string line;
  std::getline(in, line);
  BOOST_TEST(line == "i,j,F_ij,name_i,name_j,area_i_m2");
  int lines = 0;
  while (std::getline(in, line)) {
    int i = -1, j = -1;
    char c = 0;
    std::istringstream l(line);
    l >> i >> c >> j;
    BOOST_TEST(line.find(",face " + std::to_string(i) + ",face " + std::to_string(j) + ",1") != std::string::npos, line);
    BOOST_TEST(line.ends_with(",1"), line);  // unit squares
    ++lines;
  }
  BOOST_TEST(lines == 30);
  const auto side = nlohmann::json::parse(slurp(dir() / "named.csv.json"));
  BOOST_REQUIRE(side["surfaces"].size() == 6u);
  BOOST_TEST(side["surfaces"][1]["group"].get<std::string>() == "top");
  BOOST_TEST(side["surfaces"][1]["face"].get<int>() == 1);
  BOOST_TEST(side["surfaces"][1]["location"].get<std::string>().ends_with("named_cube.obj:12"));
  BOOST_TEST(side["surfaces"][1]["area_m2"].get<double>() == 1.0, boost::test_tools::tolerance(1e-12));
  const auto rep = nlohmann::json::parse(slurp(dir() / "named.json"));
  BOOST_TEST(rep["surfaces"].size() == 6u);
  BOOST_TEST(rep["surfaces"][5]["group"].get<std::string>() == "right");
  BOOST_TEST(rep["error_estimate_max"].is_null());
  BOOST_TEST(rep["error_estimate_note"].get<std::string>().find("--ff-tol") != std::string::npos);
  BOOST_TEST(rep["outputs"]["sidecar"].get<std::string>() == (dir() / "named.csv.json").string());

  // --by group: one row per group, no empty "(default)" row, names in the .mtx and its sidecar.
  const auto mtx = dir() / "groups.mtx";
  r = run_cli("viewfactors " + scene + " -q --ff-order 2 --by group -o " + mtx.string());
  BOOST_REQUIRE(r.code == 0);
  const auto groups = nlohmann::json::parse(slurp(dir() / "groups.mtx.json"));
  BOOST_REQUIRE(groups["surfaces"].size() == 6u);
  for (const auto& g : groups["surfaces"]) BOOST_TEST(g["name"].get<std::string>() != "(default)");
  BOOST_TEST(slurp(mtx).find("% row 2: area_m2 1 top\n") != std::string::npos);
  BOOST_TEST(nlohmann::json::parse(slurp(dir() / "groups.json"))["rows"].get<int>() == 6);

  // The .mtx of a run equals the .npy of the same run, entry by entry.
  const auto npy = dir() / "named.npy", faces_mtx = dir() / "named.mtx";
  BOOST_REQUIRE(run_cli("viewfactors " + scene + " -q --ff-order 2 -o " + npy.string()).code == 0);
  BOOST_REQUIRE(run_cli("viewfactors " + scene + " -q --ff-order 2 -o " + faces_mtx.string()).code == 0);
  std::size_t n = 0;
  const auto sparse = read_mtx(faces_mtx, n);
  BOOST_REQUIRE(n == 6u);
  const std::string b = slurp(npy);
  const std::size_t data = b.size() - 36 * sizeof(double);
  for (std::size_t I = 0; I < 6; ++I)
    for (std::size_t J = 0; J < 6; ++J) {
      double v = 0;
      std::memcpy(&v, b.data() + data + (J * 6 + I) * sizeof(double), sizeof v);  // Fortran order
      BOOST_TEST(sparse[I * 6 + J] == v);
    }

  // The extension decides the format: no NumPy bytes in a .csv, no unknown extension.
  const auto dense_csv = dir() / "dense.csv";
  r = run_cli("viewfactors " + scene + " -q --dense -o " + dense_csv.string());
  BOOST_TEST(r.code == 2);
  BOOST_TEST(r.err.find(".npy") != std::string::npos, r.err);
  BOOST_TEST(!fs::exists(dense_csv));
  const auto txt = dir() / "vf.txt";
  r = run_cli("viewfactors " + scene + " -q -o " + txt.string());
  BOOST_TEST(r.code == 2);
  for (const char* ext : {".csv", ".npy", ".mtx", ".npz"}) BOOST_TEST(r.err.find(ext) != std::string::npos, r.err);
  BOOST_TEST(!fs::exists(txt));
  BOOST_TEST(!fs::exists(dir() / "vf.json"));
}

BOOST_AUTO_TEST_CASE(viewfactors_runs_the_triage_first) {
  write("flipped_cube.obj", named_cube(true));
  const std::string scene = (dir() / "flipped_cube.obj").string() + " --ff-order 2 ";
  const auto csv = dir() / "flipped.csv";
  auto r = run_cli("viewfactors " + scene + "-o " + csv.string());
  BOOST_TEST_INFO(r.err);
  BOOST_REQUIRE(r.code == 0);
  BOOST_TEST(r.out.find("findings         flipped_normal 1 (warned)") != std::string::npos, r.out);
  auto j = nlohmann::json::parse(slurp(dir() / "flipped.json"));
  BOOST_TEST(j["findings"]["flipped_normal"]["warned"].get<int>() == 1);
  BOOST_TEST(j["enclosure"].get<bool>() == false);
  // --fix-orientation turns the face back: a closed cube again.
  r = run_cli("viewfactors " + scene + "-q --fix-orientation -o " + csv.string());
  BOOST_REQUIRE(r.code == 0);
  j = nlohmann::json::parse(slurp(dir() / "flipped.json"));
  BOOST_TEST(j["findings"]["flipped_normal"]["repaired"].get<int>() == 1);
  BOOST_TEST(j["enclosure"].get<bool>() == true);
  // --policy KIND=error refuses the scene, naming the face's line.
  const auto refused = dir() / "flipped_refused.csv";
  r = run_cli("viewfactors " + scene + "-q --policy flipped_normal=error -o " + refused.string());
  BOOST_TEST(r.code == 2);
  BOOST_TEST(r.err.find("flipped_cube.obj:12") != std::string::npos, r.err);
  BOOST_TEST(!fs::exists(refused));
}

// A 14400-face grid asks for 2.07·10^8 entries × 8 bytes = 1.66 GB dense: refused at once under
// 1 GiB of address space, with the size and the sparse way out, instead of std::bad_alloc.
// (AddressSanitizer reserves terabytes.) The same grid as .mtx is computed sparse: the faces are
// coplanar, no pair faces another, 0 entries, and it fits.
BOOST_AUTO_TEST_CASE(viewfactors_refuses_a_matrix_beyond_the_memory_with_its_size) {
  if (const auto why = ::cellrad::testing::why_memory_cannot_be_limited(); !why.empty()) {
    BOOST_TEST_MESSAGE("skipped: " << why);
    return;
  }
  std::ostringstream obj;
  constexpr int kSide = 120;
  for (int y = 0; y <= kSide; ++y)
    for (int x = 0; x <= kSide; ++x) obj << "v " << x * 0.01 << " " << y * 0.01 << " 0\n";
  for (int y = 0; y < kSide; ++y)
    for (int x = 0; x < kSide; ++x) {
      const int a = y * (kSide + 1) + x + 1;
      obj << "f " << a << " " << a + 1 << " " << a + kSide + 2 << " " << a + kSide + 1 << "\n";
    }
  write("grid.obj", obj.str());
  const auto out = dir() / "grid.npy";
  const auto r = ::cellrad::testing::run_cellrad_limited(
      dir(), 1ll << 30, "viewfactors " + (dir() / "grid.obj").string() + " -q -o " + out.string());
  BOOST_TEST(r.code == 2);
  BOOST_TEST(r.err.find("a 14400-row view-factor matrix asks for 1.66 GB (14400² × 8 bytes)") != std::string::npos, r.err);
  BOOST_TEST(r.err.find("a sparse output (-o F.npz or F.mtx) is computed without the N² matrix") != std::string::npos, r.err);
  BOOST_TEST(!fs::exists(out));
  const auto mtx = dir() / "grid.mtx";
  const auto s = ::cellrad::testing::run_cellrad_limited(
      dir(), 1ll << 30, "viewfactors " + (dir() / "grid.obj").string() + " -q -o " + mtx.string());
  BOOST_TEST(s.code == 0, s.err);
  BOOST_TEST(slurp(mtx).find("\n14400 14400 0\n") != std::string::npos);
  // With an option that needs the dense matrix the sparse file is refused as dense, saying why.
  const auto pr = ::cellrad::testing::run_cellrad_limited(
      dir(), 1ll << 30, "viewfactors " + (dir() / "grid.obj").string() + " -q -o " + (dir() / "grid2.mtx").string() +
                            " --pair-report " + (dir() / "grid_pairs.csv").string());
  BOOST_TEST(pr.code == 2);
  BOOST_TEST(pr.err.find("--enforce-closure, --pair-report and the grey-body options need the dense matrix") !=
                 std::string::npos, pr.err);
}

/// Two L × L plates (L = 1 m) a gap `gap` apart, each split k × k: `hot` at z = 0 facing +z,
/// `cold` at z = gap facing −z.
std::string parallel_plates(double gap, int k) {
  std::ostringstream o;
  int base = 1;
  for (int plate = 0; plate < 2; ++plate) {
    o << "g " << (plate == 0 ? "hot" : "cold") << "\n";
    for (int y = 0; y <= k; ++y)
      for (int x = 0; x <= k; ++x) o << "v " << double(x) / k << " " << double(y) / k << " " << (plate ? gap : 0.0) << "\n";
    for (int y = 0; y < k; ++y)
      for (int x = 0; x < k; ++x) {
        const int a = base + y * (k + 1) + x, b = a + 1, c = a + k + 2, d = a + k + 1;
        if (plate == 0) o << "f " << a << " " << b << " " << c << " " << d << "\n";
        else o << "f " << a << " " << d << " " << c << " " << b << "\n";
      }
    base += (k + 1) * (k + 1);
  }
  return o.str();
}

// Two facing plates split 80 × 80 (12 800 rows, every plate-to-plate pair facing: 8.2·10^7
// entries × 18 bytes = 1.47 GB sparse, by the estimate from 256 sampled rows): refused under 1 GiB
// with the estimate, before any pair is computed.
BOOST_AUTO_TEST_CASE(viewfactors_refuses_a_sparse_matrix_beyond_the_memory_with_its_estimate) {
  if (const auto why = ::cellrad::testing::why_memory_cannot_be_limited(); !why.empty()) {
    BOOST_TEST_MESSAGE("skipped: " << why);
    return;
  }
  write("plates80.obj", parallel_plates(0.5, 80));
  const auto out = dir() / "plates80.npz";
  const auto r = ::cellrad::testing::run_cellrad_limited(
      dir(), 1ll << 30, "viewfactors " + (dir() / "plates80.obj").string() + " -q --storage sparse -o " + out.string());
  BOOST_TEST(r.code == 2);
  BOOST_TEST(r.err.find("a 12800-row sparse view-factor matrix needs about 1.5 GB (about 8.192e+07 facing pairs, "
                        "counted for 256 sampled rows, × 18 bytes)") != std::string::npos, r.err);
  BOOST_TEST(!fs::exists(out));
}

// Sparse outputs (.npz, .mtx, .csv: computed sparse) are byte for byte those of the dense build
// (--pair-report keeps the dense path), on one thread and two, adaptive and at a fixed order.
BOOST_AUTO_TEST_CASE(viewfactors_sparse_outputs_equal_the_dense_ones) {
  write("plates6.obj", parallel_plates(0.3, 6));
  const std::string scene = (dir() / "plates6.obj").string();
  for (const std::string mode : {"", " --ff-order 2"})
    for (const char* ext : {".npz", ".mtx", ".csv"}) {
      const auto dense = dir() / (std::string("p6_dense") + ext);
      BOOST_REQUIRE(run_cli("viewfactors " + scene + mode + " -q -o " + dense.string() + " --pair-report " +
                            (dir() / "p6_pairs.csv").string()).code == 0);
      BOOST_TEST(nlohmann::json::parse(slurp(dir() / "p6_dense.json"))["storage"]["kind"] == "dense");
      for (int t : {1, 2}) {
        const auto sp = dir() / ("p6_sparse" + std::to_string(t) + ext);
        BOOST_REQUIRE(run_cli("viewfactors " + scene + mode + " -q --storage sparse --threads " + std::to_string(t) +
                              " -o " + sp.string()).code == 0);
        const auto rep = nlohmann::json::parse(slurp(fs::path(sp).replace_extension(".json")));
        BOOST_TEST(rep["storage"]["kind"] == "sparse");
        BOOST_TEST(rep["storage"]["entries_stored"] == 2 * 36 * 36);
        BOOST_TEST(slurp(sp) == slurp(dense), ext << mode << ", " << t << " thread(s)");
      }
    }
}

// --storage auto: the plates' matrix is half full (every plate-to-plate pair faces), so its sparse
// rows (18 bytes an entry) would take more than the dense matrix (8 bytes an entry): dense, and the
// same file; --storage sparse with an option that needs the dense matrix is refused.
BOOST_AUTO_TEST_CASE(viewfactors_storage_auto_takes_the_smaller_build) {
  write("plates6.obj", parallel_plates(0.3, 6));
  const std::string scene = (dir() / "plates6.obj").string();
  const auto sp = dir() / "p6_auto_sparse.npz", au = dir() / "p6_auto.npz";
  BOOST_REQUIRE(run_cli("viewfactors " + scene + " -q --storage sparse -o " + sp.string()).code == 0);
  BOOST_REQUIRE(run_cli("viewfactors " + scene + " -q -o " + au.string()).code == 0);
  const auto rep = nlohmann::json::parse(slurp(fs::path(au).replace_extension(".json")));
  BOOST_TEST(rep["storage"]["kind"] == "dense");
  BOOST_TEST(rep["storage"]["estimated_sparse_bytes"].get<double>() > rep["storage"]["bytes"].get<double>());
  BOOST_TEST(slurp(sp) == slurp(au));
  const auto r = run_cli("viewfactors " + scene + " -q --storage sparse -o " + (dir() / "p6_x.npz").string() +
                         " --pair-report " + (dir() / "p6_x_pairs.csv").string());
  BOOST_TEST(r.code == 2);
  BOOST_TEST(r.err.find("--storage sparse needs a sparse output") != std::string::npos, r.err);
}

/// A UV sphere of radius r (n bands, 2n sectors), fronts outward (`inner`) or inward (`outer`).
std::string uv_sphere(const std::string& group, double r, int n, bool outward, int& base) {
  std::ostringstream o;
  o << "g " << group << "\n";
  const double pi = std::acos(-1.0);
  for (int b = 0; b <= n; ++b)
    for (int s = 0; s < 2 * n; ++s) {
      const double th = pi * b / n, ph = pi * s / n;
      o << "v " << r * std::sin(th) * std::cos(ph) << " " << r * std::sin(th) * std::sin(ph) << " " << r * std::cos(th) << "\n";
    }
  auto at = [&](int b, int s) { return base + b * 2 * n + (s % (2 * n)); };
  for (int b = 0; b < n; ++b)
    for (int s = 0; s < 2 * n; ++s) {
      // Outward order about the sphere: (b, s), (b+1, s), (b+1, s+1), (b, s+1); the poles collapse
      // one edge, so emit triangles there.
      std::vector<int> f;
      if (b > 0) f.push_back(at(b, s));
      f.push_back(at(b + 1, s));
      if (b + 1 < n) f.push_back(at(b + 1, s + 1));
      f.push_back(at(b, s + 1));
      if (b == 0) f = {at(0, 0), at(1, s), at(1, s + 1)};
      if (b + 1 == n) f = {at(b, s), at(n, 0), at(b, s + 1)};
      if (!outward) std::reverse(f.begin(), f.end());
      o << "f";
      for (int v : f) o << " " << v;
      o << "\n";
    }
  base += (n + 1) * 2 * n;
  return o.str();
}

/// Net flux of row `row` from a --heat-flux CSV (column q_W_m2).
double heat_flux_of(const fs::path& csv, int row) {
  std::istringstream in(slurp(csv));
  std::string line;
  std::getline(in, line);
  BOOST_REQUIRE(line == "i,name,area_m2,emissivity,T_K,radiosity_W_m2,irradiation_W_m2,q_W_m2,Q_W");
  for (int r = 0; std::getline(in, line); ++r) {
    if (r != row) continue;
    std::vector<std::string> f;
    std::istringstream l(line);
    for (std::string x; std::getline(l, x, ',');) f.push_back(x);
    BOOST_REQUIRE(f.size() == 9u);
    return std::stod(f[7]);
  }
  BOOST_FAIL("no row " << row);
  return 0;
}

BOOST_AUTO_TEST_CASE(grey_body_flux_between_parallel_plates_tends_to_the_infinite_plates) {
  constexpr double sigma = 5.670374419e-8, e1 = 0.8, e2 = 0.5, T1 = 600, T2 = 300;
  const double q_inf = sigma * (std::pow(T1, 4) - std::pow(T2, 4)) / (1 / e1 + 1 / e2 - 1);
  double previous = 1;
  for (const double gap : {0.1, 0.02, 0.004, 0.001}) {
    write("plates.obj", parallel_plates(gap, 4));
    const auto q = dir() / "plates_q.csv", x = dir() / "plates_x.csv";
    const auto r = run_cli("viewfactors " + (dir() / "plates.obj").string() +
                           " -q --by group --ff-tol 1e-6 --emissivity hot=0.8 --emissivity cold=0.5 --temperature hot=600 "
                           "--temperature cold=300 --heat-flux " + q.string() + " --exchange-factors " + x.string() +
                           " --vtk " + (dir() / "plates.vtp").string() + " -o " + (dir() / "plates.csv").string());
    BOOST_TEST_INFO(r.err);
    BOOST_REQUIRE(r.code == 0);
    const double q_hot = heat_flux_of(q, 0), q_cold = heat_flux_of(q, 1);
    const double err = std::fabs(q_hot / q_inf - 1);
    BOOST_TEST_MESSAGE("gap " << gap << ": q_hot " << q_hot << " q_cold " << q_cold << " vs " << q_inf << " (" << err << ")");
    BOOST_TEST(err < previous);  // converges as the gap shrinks
    BOOST_TEST(-q_cold <= q_hot);  // what escapes to the 0 K surrounding is lost
    previous = err;
    const auto rep = nlohmann::json::parse(slurp(dir() / "plates.json"));
    BOOST_TEST(rep["grey_body"]["surfaces"][0]["emissivity"].get<double>() == e1);
    BOOST_TEST(slurp(dir() / "plates.vtp").find("Name=\"net_flux_W_m2\"") != std::string::npos);
  }
  BOOST_TEST(previous < 0.01);
}

BOOST_AUTO_TEST_CASE(grey_body_flux_between_concentric_spheres_matches_the_closed_form) {
  // Inner sphere r1 = 0.5 m (ε1 = 0.6, 800 K) in r2 = 1 m (ε2 = 0.3, 400 K): a closed enclosure,
  // q1 = σ(T1⁴ − T2⁴) / (1/ε1 + (A1/A2)(1/ε2 − 1)). Both spheres have the same tessellation, so
  // the polygons' A1/A2 is the spheres' (r1/r2)² = 1/4; what converges with n is the view factors.
  constexpr double sigma = 5.670374419e-8;
  double previous = 1;
  for (const int n : {4, 8}) {
    int base = 1;
    const std::string inner = uv_sphere("inner", 0.5, n, true, base);  // first: it moves `base`
    write("spheres.obj", inner + uv_sphere("outer", 1.0, n, false, base));
    const auto q = dir() / "spheres_q.csv", x = dir() / "spheres_x.mtx";
    const auto r = run_cli("viewfactors " + (dir() / "spheres.obj").string() +
                           " -q --by group --ff-order 3 --emissivity inner=0.6 --emissivity outer=0.3 "
                           "--temperature inner=800 --temperature outer=400 --heat-flux " + q.string() +
                           " --exchange-factors " + x.string() + " -o " + (dir() / "spheres.csv").string());
    BOOST_TEST_INFO(r.err);
    BOOST_REQUIRE(r.code == 0);
    const auto rep = nlohmann::json::parse(slurp(dir() / "spheres.json"));
    const double A1 = rep["surfaces"][0]["area_m2"].get<double>(), A2 = rep["surfaces"][1]["area_m2"].get<double>();
    const double q1 = sigma * (std::pow(800.0, 4) - std::pow(400.0, 4)) / (1 / 0.6 + (A1 / A2) * (1 / 0.3 - 1));
    const double sphere = sigma * (std::pow(800.0, 4) - std::pow(400.0, 4)) / (1 / 0.6 + 0.25 * (1 / 0.3 - 1));
    const double got = heat_flux_of(q, 0);
    BOOST_TEST_MESSAGE("n " << n << ": q1 " << got << " polygons " << q1 << " spheres " << sphere);
    BOOST_TEST(got == q1, boost::test_tools::tolerance(2e-3));
    // Energy: what the inner sphere loses the outer one gains; 𝓕 rows sum to ε in an enclosure.
    BOOST_TEST(std::fabs(rep["grey_body"]["net_power_sum_W"].get<double>()) <= 2e-3 * A1 * got);
    BOOST_TEST(rep["grey_body"]["exchange_row_error_max"].get<double>() <= 2e-3);
    BOOST_TEST(q1 == sphere, boost::test_tools::tolerance(1e-5));  // vertices written to 6 digits
    const double err = std::fabs(got / q1 - 1);
    BOOST_TEST(err < previous);  // 4.6e-4 at n = 4, 1.9e-4 at n = 8 (measured)
    previous = err;
  }
}

BOOST_AUTO_TEST_CASE(solve_reports_the_triage_and_takes_its_policies) {
  const std::string box = ::cellrad::testing::data("cornell_box.obj").string() + " --patch-size 0.1 --tolerance 1e-2 -q";
  const auto vtp = dir() / "triage.vtp";
  BOOST_REQUIRE(run_cli("solve " + box + " -o " + vtp.string()).code == 0);
  const auto j = nlohmann::json::parse(slurp(dir() / "triage.json"));
  // The Cornell box's blocks stand on the floor: their corners lie on the floor's edges.
  BOOST_TEST(j["findings"]["t_junction"]["found"].get<int>() == 8);
  BOOST_TEST(j["findings"]["t_junction"]["warned"].get<int>() == 8);
  // The same finding as an error refuses the scene, naming file, line and kind; nothing written.
  const auto refused_vtp = dir() / "triage_refused.vtp";
  const auto r = run_cli("solve " + box + " --policy t_junction=error -o " + refused_vtp.string());
  BOOST_TEST(r.code == 2);
  BOOST_TEST(r.err.find("cornell_box.obj:") != std::string::npos, r.err);
  BOOST_TEST(r.err.find("t_junction") != std::string::npos, r.err);
  BOOST_TEST(!fs::exists(refused_vtp));
  BOOST_TEST(!fs::exists(dir() / "triage_refused.json"));
  BOOST_TEST(run_cli("solve " + box + " --policy no_such_kind=skip -o " + refused_vtp.string()).code == 2);
}

BOOST_AUTO_TEST_CASE(help_lists_the_options) {
  const auto r = run_cli("solve --help");
  BOOST_TEST(r.code == 0);
  for (const char* opt : {"--patch-size", "--tolerance", "--max-shots", "--report", "--threads", "--cache-mb",
                          "--no-ray-reuse", "--residual", "--policy", "--fix-orientation"})
    BOOST_TEST(r.out.find(opt) != std::string::npos, opt);
}

BOOST_AUTO_TEST_SUITE_END()
