#define BOOST_TEST_MODULE app
#include <boost/test/unit_test.hpp>

#include <nlohmann/json.hpp>

#include <cellrad/testing/cli.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

const fs::path& dir() {
  static const fs::path d = [] {
    auto p = fs::temp_directory_path() / ("cellrad_cli_" + std::to_string(::getpid()));
    fs::create_directories(p);
    return p;
  }();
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
  BOOST_TEST(line == "i,j,F_ij");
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
