// Effect analysis (solver/effects.h): each effect a scene does not call for is found, skipping it
// gives the radiosity the forced simulation gives (to 1e-12), and the skip does less counted work.
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/effects.h>
#include <cellrad/solver/progressive.h>
#include <cellrad/testing/files.h>

#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <string>

using namespace cellrad;

namespace {

struct Obj {
  std::ostringstream o;
  int v = 0;
  std::string mtl;
  explicit Obj(std::string lib) : mtl(std::move(lib)) { o << "mtllib " << mtl << "\n"; }
  void face(const char* m, std::initializer_list<std::array<double, 3>> corners) {
    o << "usemtl " << m << "\n";
    for (const auto& c : corners) o << "v " << c[0] << " " << c[1] << " " << c[2] << "\n";
    o << "f";
    for (std::size_t k = 0; k < corners.size(); ++k) o << " " << ++v;
    o << "\n";
  }
  /// The closed unit box, faces inward, the ceiling emitting.
  void box() {
    face("floor", {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}});
    face("light", {{0, 0, 1}, {0, 1, 1}, {1, 1, 1}, {1, 0, 1}});
    face("wall", {{0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}});
    face("wall", {{0, 1, 0}, {1, 1, 0}, {1, 1, 1}, {0, 1, 1}});
    face("wall", {{0, 0, 0}, {0, 1, 0}, {0, 1, 1}, {0, 0, 1}});
    face("wall", {{1, 0, 0}, {1, 0, 1}, {1, 1, 1}, {1, 1, 0}});
  }
};

partition::FrozenScene prepare(const std::string& name, const std::string& mtl, const Obj& obj, double patch) {
  testing::write_file(obj.mtl, mtl);
  const auto path = testing::write_file(name + ".obj", obj.o.str());
  auto p = pipeline::prepare(path, {.patch_size = patch, .partitions = 1});
  BOOST_REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().to_string()));
  return std::move(p->scene);
}

const char* kGreyMtl = "newmtl floor\nKd 0.6 0.6 0.6\nnewmtl wall\nKd 0.5 0.5 0.5\nnewmtl light\nKd 0 0 0\nKe 1 1 1\n"
                       "newmtl block\nKd 0.4 0.4 0.4\n";

const solver::Effect& effect(const solver::EffectAnalysis& a, const std::string& name) {
  const auto it = std::find_if(a.effects.begin(), a.effects.end(), [&](const auto& e) { return e.name == name; });
  BOOST_REQUIRE(it != a.effects.end());
  return *it;
}

/// Solves with the analysis applied (skipped) or forced; tolerance tiny so both converge fully.
solver::Solution solve(const partition::FrozenScene& s, bool force, solver::Shadows shadows, double tolerance,
                       solver::EffectAnalysis& keep) {
  auto a = solver::analyse_effects(s, {.force = force});
  BOOST_REQUIRE(a.ok());
  keep = std::move(*a);
  solver::ShootingOptions o{.tolerance = tolerance, .shadows = shadows};
  solver::apply_effects(keep, o);
  auto sol = solver::solve_standard(s, o);
  BOOST_REQUIRE(sol.ok());
  return std::move(*sol);
}

/// max |B_a − B_b| over patches and bands, relative to the largest B.
double max_rel_diff(const solver::Solution& a, const solver::Solution& b) {
  double diff = 0, top = 0;
  for (int band = 0; band < 3; ++band)
    for (std::size_t p = 0; p < a.radiosity[band].size(); ++p) {
      diff = std::max(diff, std::abs(a.radiosity[band][p] - b.radiosity[band][p]));
      top = std::max(top, std::abs(b.radiosity[band][p]));
    }
  return diff / top;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(effects)

BOOST_AUTO_TEST_CASE(convex_enclosure_skips_visibility_with_the_same_radiosity) {
  Obj obj("convex.mtl");
  obj.box();
  const auto s = prepare("convex", kGreyMtl, obj, 0.125);
  for (const auto shadows : {solver::Shadows::Ray, solver::Shadows::Exact}) {
    solver::EffectAnalysis skip_a, force_a;
    const auto skipped = solve(s, false, shadows, 1e-13, skip_a);
    const auto forced = solve(s, true, shadows, 1e-13, force_a);
    BOOST_TEST(!skip_a.occlusion);
    BOOST_TEST(!effect(skip_a, "occlusion").on);
    BOOST_TEST(effect(force_a, "occlusion").on);
    BOOST_TEST(max_rel_diff(skipped, forced) <= 1e-12);
    // The skip casts no ray and tests no shaft; the forced solve does, for the same pairs.
    BOOST_TEST(skipped.stats.rays == 0u);
    BOOST_TEST(skipped.stats.pairs_visibility_skipped > 0u);
    BOOST_TEST(skipped.stats.pairs_visibility_skipped == forced.stats.pairs_tested);
    BOOST_TEST(forced.stats.pairs_visibility_skipped == 0u);
    if (shadows == solver::Shadows::Ray) BOOST_TEST(forced.stats.rays + forced.stats.rays_reused > 0u);
    else BOOST_TEST(forced.stats.shadow_empty_shaft == forced.stats.pairs_tested);
  }
}

BOOST_AUTO_TEST_CASE(an_occluder_keeps_visibility_on) {
  Obj obj("blocked.mtl");
  obj.box();
  const double a = 0.35, b = 0.65, h = 0.3;
  obj.face("block", {{a, a, h}, {b, a, h}, {b, b, h}, {a, b, h}});
  obj.face("block", {{a, a, 0}, {b, a, 0}, {b, a, h}, {a, a, h}});
  const auto s = prepare("blocked", kGreyMtl, obj, 0.125);
  auto an = solver::analyse_effects(s);
  BOOST_REQUIRE(an.ok());
  BOOST_TEST(an->occlusion);
  BOOST_TEST(an->interreflection);
  BOOST_TEST(an->reachable.empty());  // every face can be lit
  solver::ShootingOptions o;
  solver::apply_effects(*an, o);
  BOOST_TEST(o.occlusion);
  BOOST_TEST(o.receivers == nullptr);
  BOOST_TEST(o.tolerance == 1e-3);
}

BOOST_AUTO_TEST_CASE(black_scene_shoots_each_emitter_once_exactly) {
  Obj obj("black.mtl");
  obj.box();
  const auto s = prepare("black", "newmtl floor\nKd 0 0 0\nnewmtl wall\nKd 0 0 0\nnewmtl light\nKd 0 0 0\nKe 2 2 2\n", obj, 0.125);
  std::uint64_t emitters = 0;
  for (std::size_t p = 0; p < s.size(); ++p) emitters += s.emission[0][p] > 0;
  BOOST_REQUIRE(emitters == 64u);
  // At tolerance 0.05 the full simulation stops with 3 of the 64 emitter patches unshot (3/64 <
  // 0.05); with interreflection off the solve is exact: every emitter shoots once, nothing else.
  solver::EffectAnalysis skip_a, force_a, exact_a;
  const auto skipped = solve(s, false, solver::Shadows::Ray, 0.05, skip_a);
  const auto forced = solve(s, true, solver::Shadows::Ray, 0.05, force_a);
  const auto forced_exact = solve(s, true, solver::Shadows::Ray, 0, exact_a);
  BOOST_TEST(!skip_a.interreflection);
  BOOST_TEST(!effect(skip_a, "interreflection").on);
  BOOST_TEST(skipped.shots == std::int64_t(emitters));
  BOOST_TEST(skipped.unshot_fraction == 0.0);
  BOOST_TEST(forced.shots < std::int64_t(emitters));
  BOOST_TEST(forced.unshot_fraction > 0.0);
  BOOST_TEST(forced_exact.shots == std::int64_t(emitters));
  BOOST_TEST(max_rel_diff(skipped, forced_exact) <= 1e-12);
  // Irradiance is all a non-emitter gets, and ρ = 0 keeps its radiosity 0.
  for (std::size_t p = 0; p < s.size(); ++p)
    if (!(s.emission[0][p] > 0)) BOOST_TEST(skipped.radiosity[0][p] == 0.0);
}

BOOST_AUTO_TEST_CASE(unreachable_patches_are_skipped_with_the_same_radiosity) {
  // Below the box, a 4 m × 4 m plate facing down: nothing lit is in front of it.
  Obj obj("dark.mtl");
  obj.box();
  obj.face("block", {{-1.5, -1.5, -0.5}, {-1.5, 2.5, -0.5}, {2.5, 2.5, -0.5}, {2.5, -1.5, -0.5}});
  const auto s = prepare("dark", kGreyMtl, obj, 0.125);
  std::uint64_t plate = 0;
  for (std::size_t p = 0; p < s.size(); ++p) plate += s.source_face[p] == 6;
  BOOST_REQUIRE(plate >= 512u);  // at least one whole block of 256 receivers
  solver::EffectAnalysis skip_a, force_a;
  const auto skipped = solve(s, false, solver::Shadows::Ray, 1e-13, skip_a);
  const auto forced = solve(s, true, solver::Shadows::Ray, 1e-13, force_a);
  BOOST_TEST(skip_a.unreachable_patches == plate);
  BOOST_TEST(!effect(skip_a, "unreachable_light").on);
  for (std::size_t p = 0; p < s.size(); ++p) BOOST_TEST(skip_a.reachable[p] == (s.source_face[p] == 6 ? 0 : 1));
  BOOST_TEST(skip_a.occlusion);  // the plate puts scene points behind the box's walls
  BOOST_TEST(max_rel_diff(skipped, forced) <= 1e-12);
  BOOST_TEST(skipped.stats.receiver_blocks_skipped > 0u);
  BOOST_TEST(forced.stats.receiver_blocks_skipped == 0u);
  for (std::size_t p = 0; p < s.size(); ++p)
    if (s.source_face[p] == 6) BOOST_TEST(skipped.radiosity[0][p] == 0.0);
}

BOOST_AUTO_TEST_CASE(light_reaches_a_face_through_a_reflecting_face_only) {
  // A lamp facing down at z = 1, a wall at x = 2 facing it (-x), and a target facing down at
  // z = 0.5 beside the lamp: the lamp is behind the target's plane, the wall's lower part in front.
  // The target is lit by the wall's reflection alone: reachable when the wall reflects, dark when
  // its ρ is 0 (and then the full simulation leaves it at 0 too).
  Obj obj("relay.mtl");
  obj.face("light", {{0, 0, 1}, {0, 1, 1}, {1, 1, 1}, {1, 0, 1}});
  obj.face("relay", {{2, 0, 0}, {2, 0, 2}, {2, 1, 2}, {2, 1, 0}});
  obj.face("target", {{1.2, 0, 0.5}, {1.2, 1, 0.5}, {1.8, 1, 0.5}, {1.8, 0, 0.5}});
  for (const std::string relay : {"0.5", "0"}) {
    const auto s = prepare("relay" + relay,
                           "newmtl light\nKd 0 0 0\nKe 1 1 1\nnewmtl target\nKd 0.5 0.5 0.5\nnewmtl relay\nKd " +
                               relay + " " + relay + " " + relay + "\n",
                           obj, 0.25);
    std::uint64_t target = 0;
    for (std::size_t p = 0; p < s.size(); ++p) target += s.source_face[p] == 2;
    BOOST_REQUIRE(target > 0u);
    solver::EffectAnalysis skip_a, force_a;
    const auto skipped = solve(s, false, solver::Shadows::Ray, 1e-13, skip_a);
    const auto forced = solve(s, true, solver::Shadows::Ray, 1e-13, force_a);
    BOOST_TEST(max_rel_diff(skipped, forced) <= 1e-12);
    double lit = 0;
    for (std::size_t p = 0; p < s.size(); ++p)
      if (s.source_face[p] == 2) lit = std::max(lit, forced.radiosity[0][p]);
    if (relay == "0") {
      BOOST_TEST(skip_a.unreachable_patches == target);
      BOOST_TEST(lit == 0.0);
    } else {
      BOOST_TEST(skip_a.unreachable_patches == 0u);
      BOOST_TEST(lit > 0.0);
    }
  }
}

BOOST_AUTO_TEST_SUITE_END()
