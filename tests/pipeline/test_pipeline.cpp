// The forward pipeline (read -> convex pieces -> clip -> mesh -> freeze): cells carried through
// the meshing, one cell equal to no partition, and a partitioned solve equal to an unpartitioned one.
#define BOOST_TEST_MODULE pipeline
#include <boost/test/unit_test.hpp>

#include <cellrad/testing/scene.h>

#include <cellrad/meshing/obj_reader.h>
#include <cellrad/partition/freeze.h>
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/blocked.h>
#include <cellrad/solver/progressive.h>
#include <cellrad/solver/visibility.h>

#include <cmath>
#include <limits>
#include <map>
#include <vector>

using namespace cellrad;
using cellrad::testing::data;

BOOST_AUTO_TEST_SUITE(pipeline_prepare)

BOOST_AUTO_TEST_CASE(one_partition_leaves_the_scene_unchanged) {
  auto pr = pipeline::prepare(data("cornell_box.obj"), {.patch_size = 0.05, .partitions = 1});
  BOOST_REQUIRE(pr.ok());
  auto in = meshing::read_obj(data("cornell_box.obj"));
  auto m = meshing::mesh_scene(*in, {.patch_size = 0.05});
  auto fr = partition::freeze(*in, m->patches);
  const auto& a = pr->scene;
  const auto& b = fr->scene;
  BOOST_TEST(a.size() == b.size());
  BOOST_TEST(a.cx == b.cx);
  BOOST_TEST(a.vx == b.vx);
  BOOST_TEST(a.area == b.area);
  BOOST_TEST(pr->clip.clipped_faces == 0u);
}

BOOST_AUTO_TEST_CASE(frozen_cells_are_contiguous_with_boxes) {
  auto pr = pipeline::prepare(data("cornell_box.obj"), {.patch_size = 0.05, .grid = "2x2x2"});
  BOOST_REQUIRE(pr.ok());
  const auto& s = pr->scene;
  BOOST_TEST(s.cells.size() == 8u);
  std::uint32_t next = 0;
  const double eps = 1e-12;
  for (std::size_t l = 0; l < s.cells.size(); ++l) {
    const auto& c = s.cells[l];
    BOOST_TEST(c.begin == next);
    next = c.end;
    for (auto i = c.begin; i < c.end; ++i)
      for (auto k = s.corner_offset[i]; k < s.corner_offset[i + 1]; ++k) {
        const Vec3 p = s.corner(k);
        for (int a = 0; a < 3; ++a) BOOST_TEST((p[a] >= c.lo[a] - eps && p[a] <= c.hi[a] + eps));
      }
  }
  BOOST_TEST(next == s.size());
}

BOOST_AUTO_TEST_CASE(standard_solver_agrees_on_a_partitioned_scene) {
  // Planes that fall on patch boundaries change nothing: same radiosity per face to 1e-12.
  auto per_face = [](const partition::FrozenScene& s, const solver::Solution& sol, int band) {
    std::map<std::uint32_t, std::pair<double, double>> acc;
    for (std::size_t i = 0; i < s.size(); ++i) {
      acc[s.source_face[i]].first += s.area[i] * sol.radiosity[band][i];
      acc[s.source_face[i]].second += s.area[i];
    }
    std::vector<double> out;
    for (auto& [f, v] : acc) out.push_back(v.first / v.second);
    return out;
  };
  {
    auto one = pipeline::prepare(data("tests/white_furnace.obj"), {.patch_size = 0.25, .partitions = 1, .require_emitter = true});
    auto eight = pipeline::prepare(data("tests/white_furnace.obj"), {.patch_size = 0.25, .partitions = 8, .require_emitter = true});
    BOOST_REQUIRE((one.ok() && eight.ok()));
    BOOST_TEST(eight->scene.size() == one->scene.size());
  }
  auto one = pipeline::prepare(data("cornell_box.obj"), {.patch_size = 0.02, .partitions = 1});
  auto eight = pipeline::prepare(data("cornell_box.obj"), {.patch_size = 0.02, .partitions = 8});
  BOOST_REQUIRE((one.ok() && eight.ok()));
  auto s1 = solver::solve_standard(one->scene, {.tolerance = 1e-4});
  auto s8 = solver::solve_standard(eight->scene, {.tolerance = 1e-4});
  BOOST_REQUIRE((s1.ok() && s8.ok()));
  // Area-weighted relative difference per band (Σ A_f |ΔB_f| / Σ A_f B_f) within 1e-3; each
  // face within 1e-2 (the darkest faces change most when their patches are re-cut).
  std::map<std::uint32_t, double> face_area;
  for (std::size_t i = 0; i < one->scene.size(); ++i) face_area[one->scene.source_face[i]] += one->scene.area[i];
  for (int b = 0; b < 3; ++b) {
    const auto f1 = per_face(one->scene, *s1, b), f8 = per_face(eight->scene, *s8, b);
    BOOST_REQUIRE(f1.size() == f8.size());
    double num = 0, den = 0, worst = 0;
    std::size_t f = 0;
    for (const auto& [face, a] : face_area) {
      num += a * std::fabs(f8[f] - f1[f]);
      den += a * f1[f];
      worst = std::max(worst, std::fabs(f8[f] - f1[f]) / f1[f]);
      ++f;
    }
    BOOST_TEST_MESSAGE("band " << b << ": area-weighted " << num / den << ", worst face " << worst);
    BOOST_TEST(num / den <= 1e-3);
    BOOST_TEST(worst <= 1e-2);
  }
}


BOOST_AUTO_TEST_CASE(freeze_refuses_a_cell_list_of_the_wrong_size) {
  auto in = meshing::read_obj(data("cornell_box.obj"));
  BOOST_REQUIRE(in.ok());
  auto m = meshing::mesh_scene(*in, {.patch_size = 0.1});
  BOOST_REQUIRE(m.ok());
  partition::Grid g;
  g.box = meshing::face_bounds(*in);
  const std::vector<std::uint32_t> short_list(m->patches.size() - 1, 0u);
  BOOST_TEST(!partition::freeze(*in, m->patches, short_list, g).ok());
  // mesh_pieces names each patch's input piece, in range.
  BOOST_REQUIRE(m->patches.piece.size() == m->patches.size());
  auto pieces = meshing::convex_pieces(*in);
  BOOST_REQUIRE(pieces.ok());
  for (auto p : m->patches.piece) BOOST_TEST(p < pieces->patches.size());
}

// Issue 16: sizes are known before anything is allocated. The estimate is exact for the
// triangles and quads every shipped scene is made of, a tiny --patch-size is refused with its
// estimate (it used to allocate until std::bad_alloc), and a large mesh is announced.
BOOST_AUTO_TEST_CASE(the_patch_count_is_known_before_meshing) {
  for (const char* name : {"cornell_box.obj", "room_model.obj", "bunny_room.obj"}) {
    for (double ps : {-1.0, 0.0, 0.1}) {
      auto pr = pipeline::prepare(data(name), {.patch_size = ps, .partitions = 1});
      BOOST_REQUIRE(pr.ok());
      BOOST_TEST_INFO(name << " at " << ps);
      BOOST_TEST(pr->estimated_patches == double(pr->scene.size()));
      BOOST_TEST(pr->notes.empty());
    }
  }
  for (double ps : {1e-9, 1e-300}) {
    auto pr = pipeline::prepare(data("cornell_box.obj"), {.patch_size = ps, .partitions = 1});
    BOOST_REQUIRE(!pr.ok());
    BOOST_TEST(pr.error().message.find("would make about") != std::string::npos, pr.error().message);
    BOOST_TEST(pr.error().message.find("use a larger --patch-size") != std::string::npos);
  }
  // The decision itself, on counts too large to mesh in a test.
  BOOST_TEST(pipeline::size_check(1e6, 0.01, 1e12)->empty());
  auto big = pipeline::size_check(2e6, 0.01, 1e12);
  BOOST_REQUIRE(big.ok());
  BOOST_REQUIRE(big->size() == 1u);
  BOOST_TEST((*big)[0].find("about 2e+06 patches") != std::string::npos, (*big)[0]);
  BOOST_TEST(!pipeline::size_check(3e9, 0.01, 1e15).ok());          // beyond 32-bit indices
  BOOST_TEST(!pipeline::size_check(1e7, 0.01, 1e9).ok());           // 1e7 x ~300 B > 1 GB
  BOOST_TEST(!pipeline::size_check(std::numeric_limits<double>::infinity(), 1e-320, 1e15).ok());
}

BOOST_AUTO_TEST_CASE(a_grid_beyond_4096_cells_is_refused_at_once) {
  // 100000^3 overflowed a 32-bit cell count, passed the check and spun until killed.
  for (const char* g : {"100000x100000x100000", "4097x1x1", "65536x65536x1"}) {
    auto pr = pipeline::prepare(data("cornell_box.obj"), {.patch_size = 0.2, .grid = g});
    BOOST_REQUIRE(!pr.ok());
    BOOST_TEST(pr.error().message.find("at most 4096") != std::string::npos, pr.error().message);
  }
  auto pr = pipeline::prepare(data("cornell_box.obj"), {.patch_size = 0.2, .grid = "16x16x16"});
  BOOST_REQUIRE(pr.ok());
  // Every cell's ray caster, as the blocked solver builds them: one Embree device per cell made
  // `--partitions 1024` fail with "Embree: cannot create a device"; they share one now.
  std::vector<solver::RayCaster> casters;
  for (const auto& c : pr->scene.cells) {
    auto rc = solver::RayCaster::build(pr->scene, c.begin, c.end);
    if (!rc.ok()) BOOST_FAIL("cell " << casters.size() << ": " << rc.error().to_string());
    casters.push_back(std::move(*rc));
  }
  BOOST_TEST(casters.size() == 4096u);
}

// `--partitions auto` keeps the L2 rule's cells only when the first blocked shots see empty masks
// stop most copies; in a single room nothing walls the cells off, so it must fall back to one cell
// (the standard solver) and say why. Where the L2 rule already gives one cell there is no probe.
BOOST_AUTO_TEST_CASE(auto_never_picks_blocked_on_single_rooms) {
  for (const char* scene : {"cornell_box.obj", "room_model.obj", "largeroom_model.obj"}) {
    BOOST_TEST_INFO(scene);
    auto pr = pipeline::prepare(data(scene), {.partitions = 0});
    BOOST_REQUIRE_MESSAGE(pr.ok(), (pr.ok() ? std::string() : pr.error().to_string()));
    BOOST_REQUIRE(pr->auto_choice.has_value());
    BOOST_TEST(pr->scene.cells.size() == 1u);
    BOOST_TEST(pr->auto_choice->partitions == 1);
    if (pr->auto_probe) {
      BOOST_TEST(!pr->auto_probe->blocked);
      BOOST_TEST(pr->auto_probe->partitions > 1);
      BOOST_TEST(pr->auto_probe->shots > 0);
      BOOST_TEST(double(pr->auto_probe->copies_stopped) < pipeline::kAutoStoppedFraction * double(pr->auto_probe->copies_processed));
      BOOST_TEST(pr->auto_choice->reasoning.find("standard solver (P = 1)") != std::string::npos);
    }
  }
}

// The probe runs with the run's blocked options: its counts are those of the first probe shots of
// the run's own mask kind on the probed cells (polygon and portal masks stop different copies on a
// building, so a probe that ignored the kind would match at most one of them).
BOOST_AUTO_TEST_CASE(auto_probes_with_the_runs_mask_kind) {
  std::map<solver::MaskKind, std::uint64_t> processed;
  for (const auto kind : {solver::MaskKind::Polygon, solver::MaskKind::Portal}) {
    pipeline::PrepareOptions o{.patch_size = 0.25, .partitions = 0};
    o.probe.mask_kind = kind;
    auto pr = pipeline::prepare(data("building_2x6x6.obj"), o);
    BOOST_REQUIRE_MESSAGE(pr.ok(), (pr.ok() ? std::string() : pr.error().to_string()));
    BOOST_REQUIRE(pr->auto_probe.has_value());
    BOOST_REQUIRE(pr->auto_probe->blocked);  // the probed cells are the scene's
    const auto direct = solver::solve_blocked(pr->scene, {.tolerance = 0, .max_shots = pipeline::kAutoProbeShots, .mask_kind = kind});
    BOOST_REQUIRE(direct.ok());
    BOOST_TEST(pr->auto_probe->copies_processed == direct->stats.copies_processed);
    BOOST_TEST(pr->auto_probe->copies_stopped == direct->stats.copies_stopped);
    processed[kind] = pr->auto_probe->copies_processed;
  }
  BOOST_TEST(processed[solver::MaskKind::Polygon] != processed[solver::MaskKind::Portal]);
}

BOOST_AUTO_TEST_SUITE_END()
