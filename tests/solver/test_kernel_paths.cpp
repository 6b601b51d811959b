// The CPU paths of the solver kernels (solver/src/kernel): every path this CPU has gives the same
// bits as the scalar one, all agree with the libm reference point_to_polygon, and
// CELLRAD_CPU_PATH is honoured. Part of the test_solver module (BOOST_TEST_MODULE in
// test_solver.cpp).
#include <cellrad/solver/cpu_path.h>
#include <cellrad/solver/form_factor.h>
#include <cellrad/solver/tolerances.h>

#include "facing.h"
#include "kernel/dispatch.h"

#include <boost/test/unit_test.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numbers>
#include <random>
#include <string>
#include <vector>

using namespace cellrad;
using namespace cellrad::solver;

namespace {

/// ctest's SKIP_RETURN_CODE for the per-path runs (tests/CMakeLists.txt).
constexpr int kSkipReturnCode = 77;

/// A forced path the CPU lacks (CELLRAD_CPU_PATH=avx512 on an AVX2 machine) skips the whole suite
/// instead of silently testing the fallback path twice.
struct SkipWhenPathRefused {
  SkipWhenPathRefused() {
    if (!kernel::selection().refused) return;
    std::printf("test_solver: CELLRAD_CPU_PATH=%s not available on this CPU: skipped\n",
                kernel::selection().requested.c_str());
    std::exit(kSkipReturnCode);
  }
};
BOOST_TEST_GLOBAL_FIXTURE(SkipWhenPathRefused);

// The polynomial atan is within 5e-18 relative of atan before rounding; the rest is rounding in
// both paths (std::atan2 <= 1 ulp and a compensated sum in the scalar one), measured at worst
// 2.5e-13 relative for F > 1e-6 on these configurations (far receivers cancel most). 1e-9
// (dimensionless, relative to F: the solver's accuracy target is far coarser) plus the
// cancellation allowance kCancellationRel below.
constexpr double kAgreementRel = 1e-9;
// Cancellation: F is a sum of terms of both signs whose magnitudes sum to F_abs; rounding errors
// scale with F_abs, not F (dimensionless, relative to F_abs; ~100 ulp).
constexpr double kCancellationRel = 1e-14;
// Plane-side tolerance of the classification comparisons (m): that of a scene of about 1 m
// (tol::kPlaneSideRel × diagonal); only the bitwise agreement between paths is tested with it.
constexpr double kPlaneEps_m = 1e-9;

struct Polygon {
  std::vector<double> x, y, z;
  [[nodiscard]] PolygonView view() const { return {x.data(), y.data(), z.data(), x.size()}; }
};

struct Receivers {
  std::vector<double> x, y, z, nx, ny, nz;
  [[nodiscard]] PointsView view() const {
    return {x.data(), y.data(), z.data(), nx.data(), ny.data(), nz.data(), x.size()};
  }
};

/// A convex polygon of 3..14 corners (radius 10^[-2, 1] m) in a random plane through a random
/// centre, counter-clockwise about its normal, and `count` receivers that see all of it in front
/// of their tangent planes, at distances from 10^-3 to 10^3 times its radius.
struct Configuration {
  Polygon poly;
  Vec3 centre, normal;
  Receivers recv;
};

Configuration random_configuration(std::mt19937_64& rng, std::size_t count) {
  std::uniform_real_distribution<double> u(-1, 1);
  Configuration c;
  const int m = 3 + static_cast<int>(rng() % 12);
  const double radius = std::pow(10.0, 1.5 * u(rng) - 0.5);
  c.centre = {u(rng), u(rng), u(rng)};
  c.normal = normalize(Vec3{u(rng), u(rng), u(rng) + 1e-3});
  const Vec3 a = normalize(cross(c.normal, std::fabs(c.normal.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0}));
  const Vec3 b = cross(c.normal, a);
  const double phase = u(rng);
  for (int k = 0; k < m; ++k) {
    const double t = 2 * std::numbers::pi * (k + 0.3 * phase) / m;
    const Vec3 v = c.centre + (a * std::cos(t) + b * std::sin(t)) * radius;
    c.poly.x.push_back(v.x); c.poly.y.push_back(v.y); c.poly.z.push_back(v.z);
  }
  while (c.recv.x.size() < count) {
    const double dist = radius * std::pow(10.0, 3 * u(rng));
    const Vec3 p = c.centre + normalize(Vec3{u(rng), u(rng), u(rng)} + c.normal * 1.2) * dist;
    const Vec3 n = normalize((c.centre - p) + Vec3{u(rng), u(rng), u(rng)} * (0.5 * dist));
    bool whole = dot(c.normal, p - c.centre) > 0;
    for (int k = 0; k < m; ++k) whole = whole && dot(n, Vec3{c.poly.x[k], c.poly.y[k], c.poly.z[k]} - p) > 0;
    if (!whole) continue;
    c.recv.x.push_back(p.x); c.recv.y.push_back(p.y); c.recv.z.push_back(p.z);
    c.recv.nx.push_back(n.x); c.recv.ny.push_back(n.y); c.recv.nz.push_back(n.z);
  }
  return c;
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(kernel_paths)

BOOST_AUTO_TEST_CASE(every_cpu_path_gives_the_scalar_paths_bits) {
  const auto& ref = kernel::entry(kernel::Path::scalar);
  std::mt19937_64 rng(20261216);
  std::size_t configurations = 0, points = 0, paths_run = 0;
  double worst_rel = 0;
  for (kernel::Path path : kernel::kAllPaths) {
    if (!kernel::cpu_supports(path)) {
      BOOST_TEST_MESSAGE("path " << kernel::path_name(path) << ": not on this CPU, not compared");
      continue;
    }
    ++paths_run;
  }
  for (int trial = 0; trial < 3000; ++trial) {
    const std::size_t count = 1 + static_cast<std::size_t>(rng() % 23);  // every tail length of 8 lanes
    const Configuration c = random_configuration(rng, count);
    std::vector<double> F0(count), A0(count), P0(count);
    ref.form_factors_bounded(c.poly.view(), c.recv.view(), F0.data(), A0.data());
    ref.form_factors(c.poly.view(), c.recv.view(), P0.data());
    std::vector<std::uint8_t> cls0(count);
    ref.classify_receivers(c.recv.view(), c.centre, c.normal, c.poly.view(), kPlaneEps_m, cls0.data());
    for (kernel::Path path : kernel::kAllPaths) {
      if (path == kernel::Path::scalar || !kernel::cpu_supports(path)) continue;
      const auto& e = kernel::entry(path);
      std::vector<double> F(count), A(count), P(count);
      e.form_factors_bounded(c.poly.view(), c.recv.view(), F.data(), A.data());
      e.form_factors(c.poly.view(), c.recv.view(), P.data());
      std::vector<std::uint8_t> cls(count);
      e.classify_receivers(c.recv.view(), c.centre, c.normal, c.poly.view(), kPlaneEps_m, cls.data());
      BOOST_TEST_INFO_SCOPE("path " << e.name << ", trial " << trial);
      BOOST_TEST(same_bits(F, F0));
      BOOST_TEST(same_bits(A, A0));
      BOOST_TEST(same_bits(P, P0));
      BOOST_TEST((cls == cls0));
    }
    for (std::size_t k = 0; k < count; ++k) {
      const double Fs = point_to_polygon({c.recv.x[k], c.recv.y[k], c.recv.z[k]},
                                         {c.recv.nx[k], c.recv.ny[k], c.recv.nz[k]}, c.poly.view());
      const double diff = std::fabs(F0[k] - Fs);
      BOOST_TEST_INFO_SCOPE("trial " << trial << " receiver " << k << " F=" << Fs << " F_abs=" << A0[k]);
      BOOST_TEST(diff <= kAgreementRel * Fs + kCancellationRel * A0[k]);
      // Up to 8 corners both kernels sum plainly: the solver's and the bounded one agree bitwise.
      if (c.poly.x.size() <= kernel::kPlainSumCorners) BOOST_TEST(P0[k] == F0[k]);
      if (Fs > 1e-6) worst_rel = std::max(worst_rel, diff / Fs);
      BOOST_TEST((cls0[k] & detail::kFacingMask) == detail::kFacingWhole);
    }
    ++configurations;
    points += count;
  }
  BOOST_TEST_MESSAGE(paths_run << " paths, " << configurations << " polygons, " << points
                               << " receivers; worst relative difference to std::atan2 (F > 1e-6): " << worst_rel);
}

BOOST_AUTO_TEST_CASE(patch_pair_classification_is_the_same_on_every_path) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  constexpr std::size_t kPatches = 301;  // not a multiple of any lane count
  std::vector<double> cx, cy, cz, nx, ny, nz, d, r;
  for (std::size_t j = 0; j < kPatches; ++j) {
    const Vec3 c{u(rng), u(rng), u(rng)}, n = normalize(Vec3{u(rng), u(rng), u(rng) + 1e-3});
    cx.push_back(c.x); cy.push_back(c.y); cz.push_back(c.z);
    nx.push_back(n.x); ny.push_back(n.y); nz.push_back(n.z);
    d.push_back(dot(n, c));
    r.push_back(0.2 * std::fabs(u(rng)));
  }
  const detail::PatchPlanes planes{cx.data(), cy.data(), cz.data(), nx.data(), ny.data(), nz.data(),
                                   d.data(), r.data(), kPatches};
  for (std::size_t i = 0; i < kPatches; i += 7) {
    std::vector<std::uint8_t> ref(kPatches);
    kernel::entry(kernel::Path::scalar).classify_patch_pairs(planes, i, kPlaneEps_m, ref.data());
    for (kernel::Path path : kernel::kAllPaths) {
      if (!kernel::cpu_supports(path)) continue;
      std::vector<std::uint8_t> cls(kPatches);
      kernel::entry(path).classify_patch_pairs(planes, i, kPlaneEps_m, cls.data());
      BOOST_TEST_INFO_SCOPE("path " << kernel::path_name(path) << ", shooter " << i);
      BOOST_TEST((cls == ref));
    }
  }
}

BOOST_AUTO_TEST_CASE(cpu_path_switch_is_honoured) {
  const char* env = std::getenv("CELLRAD_CPU_PATH");
  const std::string requested = env ? env : "";
  BOOST_TEST_MESSAGE("CELLRAD_CPU_PATH=" << requested << ", active path " << kernel::active_path());
  BOOST_TEST(kernel::selection().requested == requested);
  if (requested.empty()) {
    // Unset: the widest path this CPU has.
    const kernel::Path best = kernel::cpu_supports(kernel::Path::avx512) ? kernel::Path::avx512
                              : kernel::cpu_supports(kernel::Path::avx2) ? kernel::Path::avx2
                                                                          : kernel::Path::sse2;
    BOOST_TEST(std::string(kernel::active_path()) == kernel::path_name(best));
    BOOST_TEST(!kernel::selection().refused);
  } else {
    // Set (and not refused, or the global fixture would have skipped): exactly that path.
    BOOST_TEST(std::string(kernel::active_path()) == requested);
    BOOST_TEST(kernel::active().lanes == kernel::entry(kernel::active().path).lanes);
  }
}

BOOST_AUTO_TEST_SUITE_END()
