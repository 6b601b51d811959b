// `solve --target-error E` (pipeline/accuracy.h): the rule chosen for E reaches E against the
// sweep's reference (exact shadows, diagonal / 40, tolerance 1e-7) on a scene the rules were not
// measured on: worst relative group absorbed power, as `cellrad sweep` measures it.
#include <cellrad/pipeline/accuracy.h>
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/solve.h>
#include <cellrad/testing/files.h>

#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

using namespace cellrad;

namespace {

/// A 2 × 1 × 1 m room (faces inward) lit by a 0.5 × 0.5 m lamp in its ceiling, with a 0.3 m box
/// on the floor: groups floor, ceiling, walls, lamp, box.
std::string corridor() {
  std::ostringstream o;
  o << "mtllib acc.mtl\n";
  int v = 0;
  auto face = [&](const char* g, const char* m, std::initializer_list<std::array<double, 3>> cs) {
    o << "g " << g << "\nusemtl " << m << "\n";
    for (const auto& c : cs) o << "v " << c[0] << " " << c[1] << " " << c[2] << "\n";
    o << "f";
    for (std::size_t k = 0; k < cs.size(); ++k) o << " " << ++v;
    o << "\n";
  };
  face("floor", "grey", {{0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {0, 1, 0}});
  face("ceiling", "white", {{0, 0, 1}, {0, 1, 1}, {2, 1, 1}, {2, 0, 1}});
  face("lamp", "lamp", {{0.25, 0.25, 0.999}, {0.25, 0.75, 0.999}, {0.75, 0.75, 0.999}, {0.75, 0.25, 0.999}});
  face("walls", "red", {{0, 0, 0}, {0, 0, 1}, {2, 0, 1}, {2, 0, 0}});
  face("walls", "white", {{0, 1, 0}, {2, 1, 0}, {2, 1, 1}, {0, 1, 1}});
  face("walls", "white", {{0, 0, 0}, {0, 1, 0}, {0, 1, 1}, {0, 0, 1}});
  face("walls", "white", {{2, 0, 0}, {2, 0, 1}, {2, 1, 1}, {2, 1, 0}});
  const double a = 1.2, b = 1.5, h = 0.3;
  face("box", "grey", {{a, 0.35, h}, {b, 0.35, h}, {b, 0.65, h}, {a, 0.65, h}});
  face("box", "grey", {{a, 0.35, 0}, {b, 0.35, 0}, {b, 0.35, h}, {a, 0.35, h}});
  face("box", "grey", {{a, 0.65, 0}, {a, 0.65, h}, {b, 0.65, h}, {b, 0.65, 0}});
  face("box", "grey", {{a, 0.35, 0}, {a, 0.35, h}, {a, 0.65, h}, {a, 0.65, 0}});
  face("box", "grey", {{b, 0.35, 0}, {b, 0.65, 0}, {b, 0.65, h}, {b, 0.35, h}});
  return o.str();
}

/// Absorbed power per group, band-averaged, W.
std::vector<double> group_power(const pipeline::PreparedScene& p, const solver::Solution& sol) {
  std::vector<double> w(p.input.groups.size(), 0.0);
  const auto& s = p.scene;
  for (std::size_t i = 0; i < s.size(); ++i)
    for (int b = 0; b < 3; ++b) {
      const int sb = s.bands == 1 ? 0 : b;
      w[p.input.face_group[s.source_face[i]]] += (1 - s.reflectance[sb][i]) * sol.irradiance[b][i] * s.area[i] / 3;
    }
  return w;
}

std::vector<double> solve_groups(const std::filesystem::path& path, double divisions, double tolerance,
                                 solver::Shadows shadows) {
  auto p = pipeline::prepare(path, {.patch_size = -1, .patch_divisions = divisions, .partitions = 1});
  BOOST_REQUIRE(p.ok());
  solver::SolveOptions o;
  o.shooting.tolerance = tolerance;
  o.shooting.shadows = shadows;
  auto sol = solver::solve(p->scene, o);
  BOOST_REQUIRE(sol.ok());
  return group_power(*p, *sol);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(accuracy)

BOOST_AUTO_TEST_CASE(rules_get_dearer_and_more_accurate) {
  const auto rules = pipeline::accuracy_rules();
  BOOST_REQUIRE(rules.size() >= 2u);
  for (std::size_t k = 0; k < rules.size(); ++k) {
    BOOST_TEST(rules[k].expected_error > 0);
    if (k > 0) BOOST_TEST((rules[k].patch_divisions >= rules[k - 1].patch_divisions));
  }
  // A target looser than every rule takes the cheapest; one tighter than all is not met.
  BOOST_TEST(pipeline::choose_accuracy(1.0).rule.patch_divisions == rules[0].patch_divisions);
  BOOST_TEST(pipeline::choose_accuracy(1.0).met);
  BOOST_TEST(!pipeline::choose_accuracy(1e-9).met);
}

BOOST_AUTO_TEST_CASE(target_error_is_met_against_the_reference) {
  testing::write_file("acc.mtl",
                      "newmtl grey\nKd 0.4 0.4 0.4\nnewmtl white\nKd 0.75 0.75 0.75\nnewmtl red\nKd 0.6 0.1 0.1\n"
                      "newmtl lamp\nKd 0 0 0\nKe 10 10 10\n");
  const auto path = testing::write_file("acc.obj", corridor());
  const auto ref = solve_groups(path, 40, 1e-7, solver::Shadows::Exact);
  for (const double E : {1e-1, 1e-2}) {
    const auto choice = pipeline::choose_accuracy(E);
    BOOST_TEST_MESSAGE("E = " << E << ": " << choice.why);
    BOOST_TEST(choice.met);
    const auto got = solve_groups(path, choice.rule.patch_divisions, choice.rule.tolerance, choice.rule.shadows);
    double worst = 0;
    for (std::size_t g = 0; g < ref.size(); ++g)
      if (ref[g] > 0) worst = std::max(worst, std::abs(got[g] - ref[g]) / ref[g]);
    BOOST_TEST(worst <= E, "E = " << E << ": worst group power error " << worst);
  }
}

BOOST_AUTO_TEST_SUITE_END()
