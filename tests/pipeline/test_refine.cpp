// Adaptive subdivision (pipeline/refine.h): the split keeps areas, cells and faces; the energy
// ledger balances after refinement; a smooth scene adds no patches; a refined solve is closer to a
// fine exact reference than the coarse one; the result does not depend on the thread count.
#include <cellrad/pipeline/prepare.h>
#include <cellrad/pipeline/refine.h>
#include <cellrad/pipeline/refine_reference.h>
#include <cellrad/pipeline/tolerances.h>
#include <cellrad/solver/solve.h>
#include <cellrad/testing/files.h>

#include <boost/test/unit_test.hpp>

#include <tbb/global_control.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

using namespace cellrad;
namespace fs = std::filesystem;

namespace {

const fs::path& dir() {
  static const fs::path d = ::cellrad::testing::scratch("refine");
  return d;
}

/// An OBJ of axis-aligned quads (corners counter-clockwise seen from the front) with one material
/// file: "lamp" emits, the others reflect.
struct ObjWriter {
  std::ostringstream o;
  int v = 0;
  ObjWriter() { o << "mtllib r.mtl\n"; }
  void face(const char* group, const char* mat, std::initializer_list<std::array<double, 3>> cs) {
    o << "g " << group << "\nusemtl " << mat << "\n";
    for (const auto& c : cs) o << "v " << c[0] << " " << c[1] << " " << c[2] << "\n";
    o << "f";
    for (std::size_t k = 0; k < cs.size(); ++k) o << " " << ++v;
    o << "\n";
  }
  fs::path write(const std::string& name) const {
    std::ofstream(dir() / "r.mtl") << "newmtl lamp\nKd 0 0 0\nKe 10 10 10\nnewmtl white\nKd 0.7 0.7 0.7\n"
                                      "newmtl red\nKd 0.6 0.1 0.1\n";
    const fs::path p = dir() / name;
    std::ofstream(p) << o.str();
    return p;
  }
};

/// The 1 m box's four walls (faces inward, one red) and a floating plate, both sides, 0.3 m square
/// at 0.4 m height.
void walls_and_plate(ObjWriter& w) {
  w.face("walls", "red", {{0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}});
  w.face("walls", "white", {{0, 1, 0}, {1, 1, 0}, {1, 1, 1}, {0, 1, 1}});
  w.face("walls", "white", {{0, 0, 0}, {0, 1, 0}, {0, 1, 1}, {0, 0, 1}});
  w.face("walls", "white", {{1, 0, 0}, {1, 0, 1}, {1, 1, 1}, {1, 1, 0}});
  w.face("plate", "white", {{0.35, 0.35, 0.4}, {0.65, 0.35, 0.4}, {0.65, 0.65, 0.4}, {0.35, 0.65, 0.4}});
  w.face("plate", "white", {{0.35, 0.35, 0.4}, {0.35, 0.65, 0.4}, {0.65, 0.65, 0.4}, {0.65, 0.35, 0.4}});
}

/// A closed 1 m box (faces inward) with a ceiling lamp and a floating plate casting a shadow on
/// the floor: shadow boundaries and corners.
fs::path shadow_box() {
  ObjWriter w;
  w.face("floor", "white", {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}});
  w.face("ceiling", "white", {{0, 0, 1}, {0, 1, 1}, {1, 1, 1}, {1, 0, 1}});
  w.face("lamp", "lamp", {{0.4, 0.4, 0.999}, {0.4, 0.6, 0.999}, {0.6, 0.6, 0.999}, {0.6, 0.4, 0.999}});
  walls_and_plate(w);
  return w.write("shadow_box.obj");
}

/// A small lamp facing a small black-free plate 10 m away: no occluder, and the irradiance
/// varies by ~1e-4 across the plate.
fs::path far_plate() {
  ObjWriter w;
  w.face("lamp", "lamp", {{0, 0, 10}, {0, 0.1, 10}, {0.1, 0.1, 10}, {0.1, 0, 10}});
  w.face("plate", "white", {{0, 0, 0}, {0.1, 0, 0}, {0.1, 0.1, 0}, {0, 0.1, 0}});
  return w.write("far_plate.obj");
}

/// A closed 1 m box whose ceiling holds the lamp (coplanar, so nothing sees its back), a
/// two-sided plate and a triangular wedge plate (triangles and quads): every shot lands.
fs::path closed_box() {
  ObjWriter w;
  w.face("floor", "white", {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}});
  w.face("lamp", "lamp", {{0.4, 0.4, 1}, {0.4, 0.6, 1}, {0.6, 0.6, 1}, {0.6, 0.4, 1}});
  w.face("ceiling", "white", {{0, 0, 1}, {0, 1, 1}, {0.4, 0.6, 1}, {0.4, 0.4, 1}});
  w.face("ceiling", "white", {{0, 1, 1}, {1, 1, 1}, {0.6, 0.6, 1}, {0.4, 0.6, 1}});
  w.face("ceiling", "white", {{1, 1, 1}, {1, 0, 1}, {0.6, 0.4, 1}, {0.6, 0.6, 1}});
  w.face("ceiling", "white", {{1, 0, 1}, {0, 0, 1}, {0.4, 0.4, 1}, {0.6, 0.4, 1}});
  walls_and_plate(w);
  w.face("wedge", "white", {{0.1, 0.1, 0.2}, {0.3, 0.1, 0.2}, {0.1, 0.3, 0.2}});
  w.face("wedge", "white", {{0.1, 0.1, 0.2}, {0.1, 0.3, 0.2}, {0.3, 0.1, 0.2}});
  return w.write("closed_box.obj");
}

pipeline::PreparedScene prepared(const fs::path& path, double divisions) {
  auto p = pipeline::prepare(path, {.patch_size = -1, .patch_divisions = divisions, .partitions = 1});
  BOOST_REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().to_string()));
  return std::move(*p);
}

pipeline::LevelSolve solver_with(double tolerance, solver::Shadows shadows) {
  return [=](const partition::FrozenScene& s, double t) {
    solver::SolveOptions o;
    o.shooting.tolerance = t > 0 ? t : tolerance;
    o.shooting.shadows = shadows;
    return solver::solve(s, o);
  };
}

double newell_area(const partition::FrozenScene& s, std::size_t i) {
  const std::size_t c0 = s.corner_offset[i];
  const Vec3 p0 = s.corner(c0);
  Vec3 n;
  for (std::size_t k = 1; k + 1 < s.corners(i); ++k) n += cross(s.corner(c0 + k) - p0, s.corner(c0 + k + 1) - p0);
  return 0.5 * length(n);
}

/// Absorbed power per group (band mean), W: the sweep's group power.
std::vector<double> group_power(const meshing::InputScene& in, const partition::FrozenScene& s,
                                const solver::Solution& sol) {
  std::vector<double> w(in.groups.size(), 0.0);
  for (std::size_t i = 0; i < s.size(); ++i)
    for (int b = 0; b < 3; ++b)
      w[in.face_group[s.source_face[i]]] += (1 - s.reflectance[b][i]) * sol.irradiance[b][i] * s.area[i] / 3;
  return w;
}

double worst_group_error(const std::vector<double>& got, const std::vector<double>& ref) {
  double e = 0;
  for (std::size_t g = 0; g < ref.size(); ++g)
    if (ref[g] > 0) e = std::max(e, std::abs(got[g] - ref[g]) / ref[g]);
  return e;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(refine)

BOOST_AUTO_TEST_CASE(children_keep_area_face_and_cell) {
  auto p = prepared(shadow_box(), 5);
  const auto& s = p.scene;
  std::vector<std::uint8_t> all(s.size(), 1);
  pipeline::SplitStats st;
  const auto o = pipeline::split_patches(s, all, &st);
  BOOST_TEST(st.parents == s.size());
  BOOST_TEST(o.size() == st.children);
  BOOST_TEST(o.size() >= 4 * s.size());
  BOOST_REQUIRE(o.cells.size() == s.cells.size());
  // Children are emitted in the parent's order, each parent's children together: walk both.
  std::size_t j = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const std::size_t kids = s.corners(i) == 3 || s.corners(i) == 4 ? 4 : s.corners(i);
    double sum = 0;
    for (std::size_t k = 0; k < kids; ++k, ++j) {
      BOOST_REQUIRE(j < o.size());
      sum += o.area[j];
      BOOST_TEST(o.source_face[j] == s.source_face[i]);
      BOOST_TEST(o.reflectance[0][j] == s.reflectance[0][i]);
      BOOST_TEST(o.emission[1][j] == s.emission[1][i]);
      BOOST_TEST(o.nz[j] == s.nz[i]);
      BOOST_TEST(std::abs(o.area[j] - newell_area(o, j)) <= pipeline::tol::kSplitChildAreaRel * o.area[j]);
      BOOST_TEST(o.area[j] > 0);
    }
    BOOST_TEST(std::abs(sum - s.area[i]) <= pipeline::tol::kSplitAreaRel * s.area[i], "patch " << i);
  }
  BOOST_TEST(j == o.size());
  for (std::size_t c = 0; c < s.cells.size(); ++c) {
    BOOST_TEST(o.cells[c].begin == (c == 0 ? 0u : o.cells[c - 1].end));
    BOOST_TEST((o.cells[c].lo == s.cells[c].lo));
  }
  BOOST_TEST(o.cells.back().end == o.size());
  // An unmarked scene is the same scene.
  const auto same = pipeline::split_patches(s, std::vector<std::uint8_t>(s.size(), 0));
  BOOST_TEST(same.area == s.area);
  BOOST_TEST(same.vx == s.vx);
  BOOST_TEST(same.corner_point == s.corner_point);
}

BOOST_AUTO_TEST_CASE(a_flat_marked_patch_stays_whole_and_no_centroid_is_nan) {
  // A marked quadrilateral whose corners all lie on one line (a sliver folded flat) would give
  // children of no area, whose centroids divide by zero: it must stay whole, and nothing is NaN.
  auto p = prepared(shadow_box(), 5);
  auto t = p.scene;
  std::size_t i = 0;
  while (i < t.size() && t.corners(i) != 4) ++i;
  BOOST_REQUIRE(i < t.size());
  const auto* c = &t.corner_point[t.corner_offset[i]];
  const auto at = [&](std::uint32_t id) { return Vec3{t.px[id], t.py[id], t.pz[id]}; };
  const Vec3 a = at(c[0]), b = at(c[2]);
  for (const auto& [id, w] : {std::pair{c[1], 0.25}, std::pair{c[3], 0.75}}) {
    const Vec3 q = a + (b - a) * w;
    t.px[id] = q.x;
    t.py[id] = q.y;
    t.pz[id] = q.z;
  }
  std::vector<std::uint8_t> one(t.size(), 0);
  one[i] = 1;
  pipeline::SplitStats st;
  const auto o = pipeline::split_patches(t, one, &st);
  BOOST_TEST(st.kept_flat == 1u);
  BOOST_TEST(st.parents == 0u);
  BOOST_TEST(o.size() == t.size());
  for (std::size_t j = 0; j < o.size(); ++j)
    BOOST_TEST((std::isfinite(o.cx[j]) && std::isfinite(o.cy[j]) && std::isfinite(o.cz[j]) && std::isfinite(o.area[j])),
               "patch " << j);
}

// A patch too small to split keeps its error in its group's remainder: the group is not within
// budget for having met it. The far plate, its first smallest patch split until four children lie
// below 4x the smallest area (diag / 640 squared); hand-set spreads: each child twice the group's
// budget (the largest errors, marked first, none splittable), one whole patch 0.75 of it (within
// the budget alone, not with the children's error left).
BOOST_AUTO_TEST_CASE(a_patch_at_the_smallest_size_leaves_its_error_in_the_budget) {
  auto p = prepared(far_plate(), 2);
  std::uint32_t plate = 0;
  while (p.input.groups[plate] != "plate") ++plate;
  auto s = p.scene;
  const double min_area = std::pow(s.diagonal / pipeline::tol::kMinDivision, 2);
  const auto on_plate = [&](std::size_t i) { return p.input.face_group[s.source_face[i]] == plate; };
  for (;;) {
    std::size_t smallest = s.size();
    for (std::size_t i = 0; i < s.size(); ++i)
      if (on_plate(i) && (smallest == s.size() || s.area[i] < s.area[smallest])) smallest = i;
    BOOST_REQUIRE(smallest < s.size());
    if (s.area[smallest] < 4 * min_area) break;
    std::vector<std::uint8_t> one(s.size(), 0);
    one[smallest] = 1;
    s = pipeline::split_patches(s, one);
  }
  const auto absorbing = [&](std::size_t i) {
    return s.area[i] * (3.0 - s.reflectance[0][i] - s.reflectance[1][i] - s.reflectance[2][i]) / 3.0;
  };
  const double target = 0.1;
  double budget = 0;
  pipeline::Variation v;
  v.centre.assign(s.size(), 0.0);
  v.spread.assign(s.size(), 0.0);
  v.vis_power.assign(s.size(), 0.0);
  v.shadow.assign(s.size(), 0);
  for (std::size_t i = 0; i < s.size(); ++i) {
    v.group.push_back(p.input.face_group[s.source_face[i]]);
    if (!on_plate(i)) continue;
    v.centre[i] = 1.0;  // the budget: target x the sampled power (the solution below has none)
    budget += target * absorbing(i);
  }
  std::size_t tiny = 0, whole = s.size();
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (!on_plate(i)) continue;
    if (s.area[i] < 4 * min_area) {
      v.spread[i] = 2 * budget / absorbing(i);
      ++tiny;
    } else if (whole == s.size()) {
      whole = i;
      v.spread[i] = 0.75 * budget / absorbing(i);
    }
  }
  BOOST_REQUIRE(tiny == 4u);
  BOOST_REQUIRE(whole < s.size());
  const auto mk = pipeline::mark_patches(s, pipeline::emitters_only(s), v, target);
  BOOST_TEST(mk.at_min_size == 4u);
  BOOST_TEST(mk.split[whole] == 1);  // counting the children as fixed would leave it whole
  BOOST_TEST(mk.gradient == 1u);
}

BOOST_AUTO_TEST_CASE(the_ledger_balances_after_refinement) {
  auto p = prepared(shadow_box(), 5);
  auto r = pipeline::solve_adaptive(p.input, p.scene, {.target = 5e-3, .max_levels = 2},
                                    solver_with(1e-4, solver::Shadows::Ray));
  BOOST_REQUIRE(r.ok());
  BOOST_REQUIRE(!r->levels.empty());
  BOOST_TEST(r->levels[0].marks.shadow_boundary > 0u);  // the plate's shadow on the floor
  BOOST_TEST(r->scene.size() > p.scene.size());
  const auto& e = r->solution.energy;
  BOOST_TEST(std::abs(e.imbalance()) <= 1e-9 * e.emitted);
  BOOST_TEST(r->solution.converged);
  double a0 = 0, a1 = 0;
  for (const double a : p.scene.area) a0 += a;
  for (const double a : r->scene.area) a1 += a;
  BOOST_TEST(std::abs(a1 - a0) <= 1e-12 * a0);
  // The estimate on the refined scene is smaller than on the coarse one.
  auto coarse = solver_with(1e-4, solver::Shadows::Ray)(p.scene, 0);
  BOOST_REQUIRE(coarse.ok());
  auto v0 = pipeline::irradiance_variation(p.input, p.scene, *coarse);
  BOOST_REQUIRE(v0.ok());
  const auto e0 = pipeline::estimate_error(p.input, p.scene, *coarse, *v0);
  const auto e1 = pipeline::estimate_error(p.input, r->scene, r->solution, r->variation);
  BOOST_TEST(e1.discretisation < e0.discretisation);
  BOOST_TEST(e1.total > 0);
}

BOOST_AUTO_TEST_CASE(a_smooth_scene_adds_no_patches) {
  auto p = prepared(far_plate(), 2);
  auto r = pipeline::solve_adaptive(p.input, p.scene, {.target = 5e-3, .max_levels = 3},
                                    solver_with(1e-3, solver::Shadows::Ray));
  BOOST_REQUIRE(r.ok());
  BOOST_REQUIRE(r->levels.size() == 1u);
  BOOST_TEST(r->stopped_smooth);
  BOOST_TEST(r->scene.size() == p.scene.size());
  BOOST_TEST(r->levels[0].marks.shadow_boundary + r->levels[0].marks.gradient == 0u);
  BOOST_TEST(r->levels[0].marks.smooth == p.scene.size());  // the skip is counted
  BOOST_TEST(r->levels[0].rays > 0u);                        // and it was looked at
}

BOOST_AUTO_TEST_CASE(a_refined_solve_is_closer_to_a_fine_reference) {
  const auto path = shadow_box();
  auto fine = prepared(path, 40);
  auto ref = solver_with(1e-6, solver::Shadows::Exact)(fine.scene, 0);
  BOOST_REQUIRE(ref.ok());
  const auto want = group_power(fine.input, fine.scene, *ref);
  auto p = prepared(path, 5);
  auto coarse = solver_with(1e-4, solver::Shadows::Ray)(p.scene, 0);
  BOOST_REQUIRE(coarse.ok());
  const double e0 = worst_group_error(group_power(p.input, p.scene, *coarse), want);
  auto r = pipeline::solve_adaptive(p.input, p.scene, {.target = 5e-3, .max_levels = 3},
                                    solver_with(1e-4, solver::Shadows::Ray));
  BOOST_REQUIRE(r.ok());
  const double e1 = worst_group_error(group_power(p.input, r->scene, r->solution), want);
  BOOST_TEST_MESSAGE("coarse " << p.scene.size() << " patches: " << e0 << "; refined " << r->scene.size() << ": " << e1);
  BOOST_TEST(e1 < 0.5 * e0);
  // The solve's own estimate bounds its error here.
  const auto est = pipeline::estimate_error(p.input, r->scene, r->solution, r->variation);
  BOOST_TEST(est.total >= e1);
}

BOOST_AUTO_TEST_CASE(one_and_two_threads_refine_alike) {
  auto p = prepared(shadow_box(), 5);
  std::vector<pipeline::AdaptiveResult> out;
  for (const int t : {1, 2}) {
    tbb::global_control g(tbb::global_control::max_allowed_parallelism, t);
    auto r = pipeline::solve_adaptive(p.input, p.scene, {.target = 5e-3, .max_levels = 2},
                                      solver_with(1e-3, solver::Shadows::Ray));
    BOOST_REQUIRE(r.ok());
    out.push_back(std::move(*r));
  }
  BOOST_TEST(out[0].scene.size() == out[1].scene.size());
  BOOST_TEST(out[0].scene.vx == out[1].scene.vx);
  for (int b = 0; b < 3; ++b) BOOST_TEST(out[0].solution.radiosity[b] == out[1].solution.radiosity[b]);
  BOOST_TEST(out[0].variation.spread == out[1].variation.spread);
}

BOOST_AUTO_TEST_CASE(concave_edges_are_the_box_faces_perimeters) {
  // Every patch of the box's six sides touching another side is at a concave edge; the floating
  // plate (both sides) and the lamp touch nothing, and no patch inside a side is marked.
  auto p = prepared(shadow_box(), 10);
  const auto& s = p.scene;
  const auto marked = pipeline::concave_edge_patches(s);
  std::size_t want = 0, got = 0, wrong = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto& g = p.input.groups[p.input.face_group[s.source_face[i]]];
    bool edge = false;
    const Vec3 n = s.normal(i);
    const double nn[3] = {n.x, n.y, n.z};
    for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) {
      const Vec3 q = s.corner(c) + s.origin;
      const double qq[3] = {q.x, q.y, q.z};
      for (int a = 0; a < 3; ++a)
        if (std::abs(nn[a]) < 0.5 && (std::abs(qq[a]) < 1e-9 || std::abs(qq[a] - 1) < 1e-9)) edge = true;
    }
    edge = edge && g != "plate" && g != "lamp";
    want += edge;
    got += marked[i];
    wrong += marked[i] != (edge ? 1 : 0);
  }
  BOOST_TEST_MESSAGE(want << " perimeter patches of " << s.size() << ", " << got << " marked");
  BOOST_TEST(want > 0u);
  BOOST_TEST(wrong == 0u);
}

// A priori: a lamp above a floor with a plate between them. One direct-light level splits only
// floor patches that reach into the plate's penumbra on the floor (the ring between the umbra
// [0.317, 0.683]² and the lit region outside [0.183, 0.817]², from the lamp's and the plate's
// edges), and the scene is solved once.
BOOST_AUTO_TEST_CASE(a_priori_marking_splits_the_penumbra_only_and_solves_once) {
  auto p = prepared(shadow_box(), 10);
  int solves = 0;
  const auto inner = solver_with(1e-3, solver::Shadows::Ray);
  const pipeline::LevelSolve counting = [&](const partition::FrozenScene& s, double t) {
    ++solves;
    return inner(s, t);
  };
  auto r = pipeline::solve_adaptive(p.input, p.scene,
                                    {.target = 2e-2, .max_levels = 1, .mode = pipeline::RefineMode::APriori}, counting);
  BOOST_REQUIRE(r.ok());
  BOOST_TEST(solves == 1);
  BOOST_REQUIRE(r->levels.size() == 1u);
  BOOST_TEST(r->levels[0].direct);
  BOOST_TEST(r->levels[0].shots == 0);
  std::uint32_t floor = 0;
  while (p.input.groups[floor] != "floor") ++floor;
  // Floor patches before and after: the parents are the ones whose area shrank.
  double parent_area = 0;
  std::size_t before = 0, straddling = 0;
  const double lo_out = 0.183, lo_in = 0.317, hi_in = 0.683, hi_out = 0.817;
  for (std::size_t i = 0; i < p.scene.size(); ++i) {
    if (p.input.face_group[p.scene.source_face[i]] != floor) continue;
    ++before;
    parent_area = std::max(parent_area, p.scene.area[i]);
    double x0 = 1, x1 = 0, y0 = 1, y1 = 0;
    for (auto c = p.scene.corner_offset[i]; c < p.scene.corner_offset[i + 1]; ++c) {  // input coordinates
      const Vec3 q = p.scene.corner(c) + p.scene.origin;
      x0 = std::min(x0, q.x); x1 = std::max(x1, q.x);
      y0 = std::min(y0, q.y); y1 = std::max(y1, q.y);
    }
    const bool in_outer = x1 > lo_out && x0 < hi_out && y1 > lo_out && y0 < hi_out;
    const bool inside_umbra = x0 >= lo_in && x1 <= hi_in && y0 >= lo_in && y1 <= hi_in;
    if (in_outer && !inside_umbra) ++straddling;
  }
  std::size_t children = 0, outside = 0;
  const double h = std::sqrt(parent_area);
  for (std::size_t i = 0; i < r->scene.size(); ++i) {
    if (p.input.face_group[r->scene.source_face[i]] != floor || r->scene.area[i] > 0.5 * parent_area) continue;
    ++children;
    const Vec3 c = r->scene.centroid(i) + r->scene.origin;
    // A child's centroid lies within half a parent of its parent's box, which meets the ring.
    const bool near_outer = c.x > lo_out - h && c.x < hi_out + h && c.y > lo_out - h && c.y < hi_out + h;
    const bool deep_umbra = c.x > lo_in + h && c.x < hi_in - h && c.y > lo_in + h && c.y < hi_in - h;
    if (!near_outer || deep_umbra) ++outside;
  }
  BOOST_TEST_MESSAGE("floor " << before << " patches, " << straddling << " meet the penumbra; " << children
                              << " children after the direct level");
  BOOST_TEST(children > 0u);
  BOOST_TEST(outside == 0u);                     // nothing split away from the penumbra
  BOOST_TEST(children <= 4 * straddling);        // at most the straddling ones
  BOOST_TEST(r->levels[0].marks.shadow_boundary > 0u);
  BOOST_TEST(r->solution.converged);
}

// The Cornell box against the shipped reference group powers (data/tests/cornell_box_groups.csv,
// by input group name; docs/accuracy.md says how it was made and how well it is resolved).
std::map<std::string, double> cornell_reference() {
  std::map<std::string, double> want;
  std::ifstream f(::cellrad::testing::data("tests/cornell_box_groups.csv"));
  BOOST_REQUIRE(f);
  std::string line;
  std::getline(f, line);  // kind,name,absorbed_W
  while (std::getline(f, line)) {
    const auto a = line.find(','), b = line.find(',', a + 1);
    if (line.substr(0, a) == "group") want[line.substr(a + 1, b - a - 1)] = std::stod(line.substr(b + 1));
  }
  BOOST_REQUIRE(want.size() == 8u);
  return want;
}

/// Worst relative group power error of `got` (per input group) against the named reference.
double worst_named_error(const meshing::InputScene& in, const std::vector<double>& got,
                         const std::map<std::string, double>& want) {
  double worst = 0;
  std::size_t matched = 0;
  for (std::size_t g = 0; g < in.groups.size(); ++g) {
    const auto it = want.find(in.groups[g]);
    if (it == want.end()) continue;  // a group the reference does not list (no faces of its own)
    ++matched;
    worst = std::max(worst, std::abs(got[g] - it->second) / it->second);
  }
  BOOST_REQUIRE(matched == want.size());
  return worst;
}

// The a-priori mesh from diag/20 (target 3e-3, one direct level with the concave edges) measured
// 3.3e-3 worst group power error against the reference; the assertion leaves 10 % of
// it for rounding across CPU paths and thread counts. Its own estimate must bound that error.
BOOST_AUTO_TEST_CASE(the_cornell_box_a_priori_mesh_stays_within_its_measured_error) {
  const auto want = cornell_reference();
  auto p = prepared(::cellrad::testing::data("cornell_box.obj"), 20);
  auto r = pipeline::solve_adaptive(p.input, p.scene,
                                    {.target = 3e-3, .max_levels = 1, .mode = pipeline::RefineMode::APriori,
                                     .corner_levels = 1},
                                    solver_with(1e-3, solver::Shadows::Ray));
  BOOST_REQUIRE(r.ok());
  const double worst = worst_named_error(p.input, group_power(p.input, r->scene, r->solution), want);
  const auto est = pipeline::estimate_error(p.input, r->scene, r->solution, r->variation);
  BOOST_TEST_MESSAGE("a-priori from diag/20: " << r->scene.size() << " patches, worst group power error " << worst
                                               << ", estimate " << est.total);
  BOOST_TEST(r->scene.size() > p.scene.size());
  BOOST_TEST(worst <= 1.1 * 3.3e-3);
  BOOST_TEST(est.total >= worst);
}

/// A plain ray-shadow solve of `p` to `tolerance` and its own error estimate.
std::pair<solver::Solution, pipeline::ErrorEstimate> solve_and_estimate(const pipeline::PreparedScene& p, double tolerance) {
  auto sol = solver_with(tolerance, solver::Shadows::Ray)(p.scene, 0);
  BOOST_REQUIRE(sol.ok());
  auto v = pipeline::irradiance_variation(p.input, p.scene, *sol);
  BOOST_REQUIRE(v.ok());
  const auto est = pipeline::estimate_error(p.input, p.scene, *sol, *v);
  return {std::move(*sol), est};
}

// The estimate bounds the measured error of plain solves too: uniform diag/20 with ray shadows at
// a loose tolerance (1e-1: the unshot light dominates) and at 1e-3 (the mesh dominates).
BOOST_AUTO_TEST_CASE(the_cornell_box_estimate_bounds_the_measured_error) {
  const auto want = cornell_reference();
  auto p = prepared(::cellrad::testing::data("cornell_box.obj"), 20);
  for (const double tolerance : {1e-1, 1e-3}) {
    const auto [sol, est] = solve_and_estimate(p, tolerance);
    const double worst = worst_named_error(p.input, group_power(p.input, p.scene, sol), want);
    BOOST_TEST_MESSAGE("uniform diag/20, tolerance " << tolerance << ": error " << worst << ", estimate " << est.total
                                                     << " (convergence " << est.convergence << ")");
    BOOST_TEST(est.total >= worst);
  }
}

// The convergence term bounds, per group, what the unshot light still changes on the same mesh
// (against a solve to 1e-7): unshot / emitted alone does not (at 1e-2 the ceiling moves 1.55e-2).
BOOST_AUTO_TEST_CASE(the_convergence_term_bounds_the_unshot_light_per_group) {
  auto p = prepared(::cellrad::testing::data("cornell_box.obj"), 20);
  auto tight = solver_with(1e-7, solver::Shadows::Ray)(p.scene, 0);
  BOOST_REQUIRE(tight.ok());
  const auto want = group_power(p.input, p.scene, *tight);
  for (const double tolerance : {1e-1, 1e-2}) {
    const auto [sol, est] = solve_and_estimate(p, tolerance);
    const double moved = worst_group_error(group_power(p.input, p.scene, sol), want);
    BOOST_TEST_MESSAGE("tolerance " << tolerance << ": unshot fraction " << sol.unshot_fraction << ", groups move "
                                    << moved << ", convergence bound " << est.convergence);
    BOOST_TEST(moved > sol.unshot_fraction);  // the old one-number term would not bound it
    BOOST_TEST(est.convergence >= moved);
  }
}

// The area-averaged receiver rule (refine_reference.h): its points integrate a linear function
// exactly (so where the irradiance across a receiver is linear it is the centroid rule), a shot's
// power lands whole in a closed box (Σ_j A_j M_ji = A_i, to the cubature), and the dense solution
// of the centroid rule's coupling is the shooting solver's.
BOOST_AUTO_TEST_CASE(receiver_points_integrate_linear_functions_exactly) {
  const auto p = prepared(closed_box(), 6);
  for (const auto& s : {p.scene, pipeline::split_patches(p.scene, std::vector<std::uint8_t>(p.scene.size(), 1))}) {
    const auto r = pipeline::receiver_points(s);
    BOOST_REQUIRE_EQUAL(r.offset.size(), s.size() + 1);
    std::map<std::size_t, std::size_t> shapes;
    double worst = 0, worst_w = 0, worst_moment = 0;
    for (std::size_t j = 0; j < s.size(); ++j) {
      ++shapes[s.corners(j)];
      // The polar moment about the centroid, exact from the fan: per triangle (c, a, b) with
      // p = a − c, q = b − c, ∫|x − c|² = area/6 (|p|² + |q|² + p·q). A rule that put its points at
      // the centroid (the first moment alone would not see it) gives 0 here.
      const Vec3 c = s.centroid(j);
      const std::size_t n = s.corners(j);
      double moment = 0, area = 0;
      for (std::size_t k = 0; k < n; ++k) {
        const Vec3 a = s.corner(s.corner_offset[j] + k) - c, b = s.corner(s.corner_offset[j] + (k + 1) % n) - c;
        const double t = length(cross(a, b)) / 2;
        moment += t / 6 * (dot(a, a) + dot(b, b) + dot(a, b));
        area += t;
      }
      double second = 0;
      Vec3 m;
      double w = 0;
      for (std::size_t k = r.offset[j]; k < r.offset[j + 1]; ++k) {
        second += r.weight[k] * dot(r.point[k] - c, r.point[k] - c);
        m += r.point[k] * r.weight[k];
        w += r.weight[k];
        BOOST_TEST(r.weight[k] > 0);
        // On the patch's plane.
        BOOST_TEST(std::abs(dot(r.point[k] - s.centroid(j), s.normal(j))) <= 1e-12 * s.diagonal);
      }
      worst = std::max(worst, length(m - s.centroid(j)));
      worst_w = std::max(worst_w, std::abs(w - 1));
      worst_moment = std::max(worst_moment, std::abs(second - moment / area) / (moment / area));
    }
    BOOST_TEST(worst_moment <= 1e-12);  // 2 × 2 (and the collapsed triangle rule) is exact for quadratics
    BOOST_TEST(shapes[3] > 0u);  // both rules met
    BOOST_TEST(shapes[4] > 0u);
    BOOST_TEST(worst <= 1e-12 * s.diagonal);
    BOOST_TEST(worst_w <= 1e-14);
  }
}

BOOST_AUTO_TEST_CASE(the_averaged_rule_conserves_a_shots_power_in_a_closed_box) {
  const auto p = prepared(closed_box(), 8);
  const std::size_t N = p.scene.size();
  auto centroid = solver::exact_shadow_coupling(p.scene);
  auto averaged = pipeline::area_averaged_coupling(p.scene);
  BOOST_REQUIRE(centroid.ok());
  BOOST_REQUIRE(averaged.ok());
  // Per shooter i: received / shot = Σ_j A_j M_ji / A_i (nothing escapes a closed box).
  auto closure = [&](const std::vector<double>& M) {
    double worst = 0, mean = 0;
    for (std::size_t i = 0; i < N; ++i) {
      double got = 0;
      for (std::size_t j = 0; j < N; ++j) got += p.scene.area[j] * M[j * N + i];
      worst = std::max(worst, std::abs(got / p.scene.area[i] - 1));
      mean += std::abs(got / p.scene.area[i] - 1) / double(N);
    }
    return std::pair{worst, mean};
  };
  const auto [cw, cm] = closure(*centroid);
  const auto [aw, am] = closure(*averaged);
  BOOST_TEST_MESSAGE(N << " patches: closure error, centroid rule worst " << cw << " mean " << cm
                       << "; averaged rule worst " << aw << " mean " << am);
  BOOST_TEST(aw < 0.5 * cw);
  BOOST_TEST(am < 0.5 * cm);
  BOOST_TEST(aw <= 0.05);
}

BOOST_AUTO_TEST_CASE(the_averaged_rule_is_the_centroid_rule_to_second_order) {
  // The far plate: the lamp's irradiance across the plate is linear up to ~1e-4 of it, so the
  // two rules differ by the curvature term only, which falls as h² when the patches halve.
  double last = 0;
  for (const double h : {0.05, 0.025}) {
    auto prep = pipeline::prepare(far_plate(), {.patch_size = h, .partitions = 1});
    BOOST_REQUIRE(prep.ok());
    const auto& p = *prep;
    auto c = solver::exact_shadow_coupling(p.scene);
    auto a = pipeline::area_averaged_coupling(p.scene);
    BOOST_REQUIRE(c.ok() && a.ok());
    double worst = 0;
    for (std::size_t k = 0; k < c->size(); ++k)
      if ((*c)[k] > 0) worst = std::max(worst, std::abs((*a)[k] - (*c)[k]) / (*c)[k]);
    BOOST_TEST_MESSAGE("far plate, patches of " << h << " m: " << p.scene.size() << " patches, max relative difference " << worst);
    BOOST_TEST(worst <= 1e-5);
    if (last > 0) BOOST_TEST(worst <= 0.35 * last);  // second order: a quarter, with room for rounding
    last = worst;
  }
}

BOOST_AUTO_TEST_CASE(the_dense_solution_of_the_centroid_coupling_is_the_solvers) {
  auto p = prepared(shadow_box(), 8);
  auto M = solver::exact_shadow_coupling(p.scene);
  BOOST_REQUIRE(M.ok());
  const auto dense = pipeline::solve_dense(p.scene, *M);
  BOOST_REQUIRE(dense.converged);
  auto sol = solver_with(1e-12, solver::Shadows::Exact)(p.scene, 0);
  BOOST_REQUIRE(sol.ok());
  double worst = 0, top = 0;
  for (int b = 0; b < 3; ++b)
    for (std::size_t j = 0; j < p.scene.size(); ++j) {
      worst = std::max(worst, std::abs(dense.radiosity[b][j] - sol->radiosity[b][j]));
      top = std::max(top, dense.radiosity[b][j]);
    }
  BOOST_TEST_MESSAGE("dense vs shooting: " << dense.iterations << " iterations, max |dB| " << worst << " of " << top);
  BOOST_TEST(top >= 10.0);
  BOOST_TEST(worst <= 1e-9 * top);
}

BOOST_AUTO_TEST_SUITE_END()
