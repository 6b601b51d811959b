// `solve --shadows exact` against the discrete system it converges to: a dense solve (Eigen) of
// B = E + diag(ρ) M B with the solver's own exact-shadow coupling M (exact_shadow_coupling), and
// the invariance of the exact-shadow solution under translation and scaling of the scene.
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/progressive.h>
#include <cellrad/solver/solve.h>
#include <cellrad/testing/files.h>

#include <Eigen/Dense>
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

using namespace cellrad;

namespace {

/// A closed unit box (faces inward: white walls, an emitting ceiling) with a 0.3 × 0.3 × 0.3
/// grey block on the floor (its five faces outward), every coordinate scaled by `scale` and moved
/// by `shift` in x, y and z. Coordinates are multiples of 0.05.
std::string box_with_block(double scale, double shift) {
  std::ostringstream o;
  o.precision(17);
  o << "mtllib box.mtl\n";
  int v = 0;
  auto face = [&](const char* mtl, std::initializer_list<std::array<double, 3>> corners) {
    o << "usemtl " << mtl << "\n";
    for (const auto& c : corners) o << "v " << c[0] * scale + shift << " " << c[1] * scale + shift << " " << c[2] * scale + shift << "\n";
    o << "f";
    for (std::size_t k = 0; k < corners.size(); ++k) o << " " << ++v;
    o << "\n";
  };
  // The box, counter-clockwise seen from inside.
  face("white", {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}});      // floor, up
  face("light", {{0, 0, 1}, {0, 1, 1}, {1, 1, 1}, {1, 0, 1}});      // ceiling, down
  face("white", {{0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}});      // y = 0, +y
  face("white", {{0, 1, 0}, {1, 1, 0}, {1, 1, 1}, {0, 1, 1}});      // y = 1, -y
  face("white", {{0, 0, 0}, {0, 1, 0}, {0, 1, 1}, {0, 0, 1}});      // x = 0, +x
  face("white", {{1, 0, 0}, {1, 0, 1}, {1, 1, 1}, {1, 1, 0}});      // x = 1, -x
  // The block [0.35, 0.65] x [0.35, 0.65] x [0, 0.3], outward.
  const double a = 0.35, b = 0.65, h = 0.3;
  face("grey", {{a, a, h}, {b, a, h}, {b, b, h}, {a, b, h}});        // top, up
  face("grey", {{a, a, 0}, {b, a, 0}, {b, a, h}, {a, a, h}});        // y = a, -y
  face("grey", {{a, b, 0}, {a, b, h}, {b, b, h}, {b, b, 0}});        // y = b, +y
  face("grey", {{a, a, 0}, {a, a, h}, {a, b, h}, {a, b, 0}});        // x = a, -x
  face("grey", {{b, a, 0}, {b, b, 0}, {b, b, h}, {b, a, h}});        // x = b, +x
  return o.str();
}

partition::FrozenScene prepared(const std::string& name, double scale, double shift) {
  testing::write_file("box.mtl", "newmtl white\nKd 0.7 0.6 0.5\nnewmtl grey\nKd 0.4 0.4 0.4\nnewmtl light\nKd 0 0 0\nKe 1 1 1\n");
  const auto path = testing::write_file(name, box_with_block(scale, shift));
  auto p = pipeline::prepare(path, {.patch_size = 0.125 * scale, .partitions = 1});
  BOOST_REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().to_string()));
  return std::move(p->scene);
}

solver::Solution solved_exact(const partition::FrozenScene& s) {
  auto sol = solver::solve(s, {.method = solver::Method::Standard,
                               .shooting = {.tolerance = 1e-12, .shadows = solver::Shadows::Exact}});
  BOOST_REQUIRE_MESSAGE(sol.ok(), (sol.ok() ? std::string() : sol.error().to_string()));
  BOOST_REQUIRE(sol->converged);
  return std::move(*sol);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(exact_shadows_system)

BOOST_AUTO_TEST_CASE(shooting_with_exact_shadows_converges_to_the_dense_solution_of_its_system) {
  const auto s = prepared("box_block.obj", 1.0, 0.0);
  const std::size_t N = s.size();
  BOOST_REQUIRE(N > 100);
  auto M = solver::exact_shadow_coupling(s);
  BOOST_REQUIRE(M.ok());
  // The block really shadows: some facing pairs are cut to 0 or reduced (else this tests nothing).
  std::size_t hidden = 0;
  for (double x : *M) hidden += x == 0.0;
  BOOST_TEST(hidden > N);  // besides the diagonal and the pairs that do not face
  const auto sol = solved_exact(s);
  double worst = 0, top = 0;
  for (int b = 0; b < 3; ++b) {
    Eigen::MatrixXd A = Eigen::MatrixXd::Identity(static_cast<Eigen::Index>(N), static_cast<Eigen::Index>(N));
    Eigen::VectorXd E(static_cast<Eigen::Index>(N));
    for (std::size_t j = 0; j < N; ++j) {
      E[static_cast<Eigen::Index>(j)] = s.emission[b][j];
      for (std::size_t i = 0; i < N; ++i)
        A(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i)) -= s.reflectance[b][j] * (*M)[j * N + i];
    }
    const Eigen::VectorXd B = A.partialPivLu().solve(E);
    for (std::size_t j = 0; j < N; ++j) {
      worst = std::max(worst, std::fabs(sol.radiosity[b][j] - B[static_cast<Eigen::Index>(j)]));
      top = std::max(top, std::fabs(B[static_cast<Eigen::Index>(j)]));
    }
  }
  BOOST_TEST_MESSAGE("dense vs shooting, exact shadows: " << N << " patches, max |ΔB| " << worst << " (max B " << top << ")");
  BOOST_TEST(top >= 1.0);  // the emitter's own B
  BOOST_TEST(worst <= 1e-9);
}

BOOST_AUTO_TEST_CASE(exact_shadow_radiosity_does_not_change_under_translation_and_scaling) {
  const auto ref = prepared("box_block_ref.obj", 1.0, 0.0);
  const auto B0 = solved_exact(ref);
  for (const auto& [scale, shift] : {std::pair{1.0, 1e7}, std::pair{1e-6, 0.0}}) {
    const auto s = prepared("box_block_moved.obj", scale, shift);
    BOOST_REQUIRE_EQUAL(s.size(), ref.size());
    const auto B = solved_exact(s);
    double worst = 0;
    for (int b = 0; b < 3; ++b)
      for (std::size_t j = 0; j < s.size(); ++j) {
        // The same patch (centroids agree once the scene's own scale is taken out).
        BOOST_REQUIRE_SMALL(std::fabs((s.cx[j] + s.origin.x - shift) / scale - (ref.cx[j] + ref.origin.x)), 1e-6);
        worst = std::max(worst, std::fabs(B.radiosity[b][j] - B0.radiosity[b][j]) / std::max(1.0, B0.radiosity[b][j]));
      }
    BOOST_TEST_MESSAGE("scale " << scale << ", shift " << shift << ": max relative change of B " << worst);
    BOOST_TEST(worst <= 1e-9);
  }
}

BOOST_AUTO_TEST_SUITE_END()
