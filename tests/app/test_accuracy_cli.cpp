// The CLI of issue 14: `solve` prints and reports its effect analysis (--force-effects), `solve
// --target-error` says which setting it chose, `sweep` writes its CSV with a reference and a front.
#include <boost/test/unit_test.hpp>

#include <nlohmann/json.hpp>

#include <cellrad/testing/cli.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace fs = std::filesystem;
using ::cellrad::testing::Run;
using ::cellrad::testing::slurp;

namespace {

const fs::path& dir() {
  static const fs::path d = ::cellrad::testing::scratch("accuracy");
  return d;
}

Run run_cli(const std::string& args) { return ::cellrad::testing::run_cellrad(dir(), args); }
std::string cornell() { return ::cellrad::testing::data("cornell_box.obj").string(); }

}  // namespace

BOOST_AUTO_TEST_SUITE(accuracy_cli)

BOOST_AUTO_TEST_CASE(solve_reports_its_effects_and_forcing_changes_nothing_here) {
  // The Cornell box needs every effect (occluders, colour, reflection, every face lit): the forced
  // solve is the same solve.
  for (const std::string force : {"", " --force-effects"}) {
    const fs::path vtp = dir() / (force.empty() ? "e.vtp" : "f.vtp");
    const auto r = run_cli("solve " + cornell() + " --patch-size 0.15 --tolerance 1e-2 -o " + vtp.string() + force);
    BOOST_REQUIRE_MESSAGE(r.code == 0, r.err);
    BOOST_TEST(r.out.find("occlusion         on") != std::string::npos, r.out);
    BOOST_TEST(r.out.find("near_field        off") != std::string::npos, r.out);
    const auto j = nlohmann::json::parse(slurp(fs::path(vtp).replace_extension(".json")));
    BOOST_TEST(j["effects"]["list"].size() == 6u);  // and shadow_boundaries, off without --adaptive
    BOOST_TEST(j["error_estimate"]["total"].get<double>() > 0);
    BOOST_TEST(j["effects"]["forced"].get<bool>() == !force.empty());
    for (const auto& e : j["effects"]["list"])
      if (e["name"] != "near_field" && e["name"] != "spectral_bands" && e["name"] != "shadow_boundaries")
        BOOST_TEST(e["on"].get<bool>(), e.dump());
  }
  BOOST_TEST(slurp(dir() / "e.json").size() > 0u);
}

BOOST_AUTO_TEST_CASE(adaptive_reports_its_levels_and_an_error_estimate) {
  const fs::path vtp = dir() / "a.vtp";
  const auto r = run_cli("solve " + cornell() + " --patch-size 0.2 --adaptive --adaptive-levels 2 -o " + vtp.string());
  BOOST_REQUIRE_MESSAGE(r.code == 0, r.err);
  BOOST_TEST(r.out.find("level 1") != std::string::npos, r.out);
  const auto j = nlohmann::json::parse(slurp(fs::path(vtp).replace_extension(".json")));
  const auto& levels = j["adaptive"]["levels"];
  BOOST_REQUIRE(levels.size() >= 1u);
  BOOST_TEST(levels[0]["split_shadow_boundary"].get<int>() > 0);  // the blocks' shadows
  BOOST_TEST(j["patches"].get<std::size_t>() == levels.back()["patches_after"].get<std::size_t>());
  BOOST_TEST(j["patches"].get<std::size_t>() > levels[0]["patches_before"].get<std::size_t>());
  bool found = false;
  for (const auto& e : j["effects"]["list"])
    if (e["name"] == "shadow_boundaries") {
      found = true;
      BOOST_TEST(e["on"].get<bool>());
      BOOST_TEST(e["work"]["patches_added"].get<std::size_t>() > 0u);
    }
  BOOST_TEST(found);
  const auto& est = j["error_estimate"];
  BOOST_TEST(est["total"].get<double>() >= est["discretisation"].get<double>());
  BOOST_TEST(run_cli("solve " + cornell() + " --adaptive-target 0.01 -o " + vtp.string()).code == 2);  // needs --adaptive
  // The default a-priori mode marks from the direct light (no solve before the final one), and
  // its first level also splits the patches at concave edges; resolve solves after each level.
  BOOST_TEST(j["adaptive"]["mode"] == "a-priori");
  BOOST_TEST(levels[0]["direct"].get<bool>());
  BOOST_TEST(levels[0]["shots"].get<int>() == 0);
  BOOST_TEST(levels[0]["split_corner"].get<int>() > 0);
  const auto re = run_cli("solve " + cornell() + " --patch-size 0.2 --adaptive --adaptive-mode resolve -o " + vtp.string());
  BOOST_REQUIRE_MESSAGE(re.code == 0, re.err);
  const auto k = nlohmann::json::parse(slurp(fs::path(vtp).replace_extension(".json")));
  BOOST_TEST(!k["adaptive"]["levels"][0]["direct"].get<bool>());
  BOOST_TEST(k["adaptive"]["levels"][0]["shots"].get<int>() > 0);
  BOOST_TEST(run_cli("solve " + cornell() + " --adaptive --adaptive-mode sideways -o " + vtp.string()).code == 2);
}

BOOST_AUTO_TEST_CASE(target_error_picks_a_rule_and_refuses_manual_settings) {
  const fs::path vtp = dir() / "t.vtp";
  const auto r = run_cli("solve " + cornell() + " --target-error 0.15 -q -o " + vtp.string());
  BOOST_REQUIRE_MESSAGE(r.code == 0, r.err);
  const auto j = nlohmann::json::parse(slurp(fs::path(vtp).replace_extension(".json")));
  BOOST_TEST(j["target_error"]["met_by_a_rule"].get<bool>());
  BOOST_TEST(j["target_error"]["expected_error"].get<double>() <= 0.15);
  BOOST_TEST(j["target_error"]["patch_divisions"].get<double>() == 10.0);  // the cheapest rule, 1.45e-1
  BOOST_TEST(j["tolerance"].get<double>() == 1e-3);
  BOOST_TEST(run_cli("solve " + cornell() + " --target-error 0.1 --patch-size 0.1 -o " + vtp.string()).code == 2);
  BOOST_TEST(run_cli("solve " + cornell() + " --target-error 0 -o " + vtp.string()).code == 2);
}

BOOST_AUTO_TEST_CASE(sweep_writes_a_table_with_a_front) {
  const fs::path csv = dir() / "s.csv";
  const auto r = run_cli("sweep " + cornell() + " --divisions 0,5 --tolerances 1e-2 --shadows ray --no-residual --csv " +
                         csv.string());
  BOOST_REQUIRE_MESSAGE(r.code == 0, r.err);
  std::istringstream in(slurp(csv));
  std::string line;
  int rows = 0, front = 0, references = 0;
  std::getline(in, line);
  BOOST_TEST(line.rfind("setting,division,patch_size_m", 0) == 0u);
  while (std::getline(in, line)) {
    if (line.rfind("# reference: diag/5 tol 1e-07 exact", 0) == 0) ++references;
    if (line[0] == '#') continue;
    ++rows;
    front += line.size() >= 5 && line.compare(line.size() - 5, 5, ",true") == 0;
  }
  BOOST_TEST(rows == 2);
  BOOST_TEST(front >= 1);
  BOOST_TEST(references == 1);
  // Bad lists are refused before any solve, and nothing is written.
  const fs::path bad = dir() / "bad.csv";
  const auto b = run_cli("sweep " + cornell() + " --divisions 5,x --csv " + bad.string());
  BOOST_TEST(b.code == 2);
  BOOST_TEST(b.err.find("--divisions: 'x' is not a number") != std::string::npos, b.err);
  BOOST_TEST(!fs::exists(bad));
  BOOST_TEST(run_cli("sweep " + cornell() + " --shadows rays --csv " + bad.string()).code == 2);
}

BOOST_AUTO_TEST_SUITE_END()
