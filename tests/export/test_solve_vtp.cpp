// The solve .vtp's arrays and field data read back, the crease-angle smoothing, the per-face
// table, the tone map and the renderer.
#include <cellrad/testing/scene.h>

#include "read_vtp.h"

#include <cellrad/export/face_table.h>
#include <cellrad/export/paraview_script.h>
#include <cellrad/export/render.h>
#include <cellrad/export/tone_map.h>
#include <cellrad/export/vtk_writer.h>
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/solve.h>

#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkFieldData.h>
#include <vtkIdList.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>
#include <vtkPointData.h>
#include <vtkPolyData.h>
#include <vtkStringArray.h>
#include <vtkUnsignedCharArray.h>
#include <vtkXMLPolyDataReader.h>

#include <cmath>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <string>
#include <vector>

using namespace cellrad;
using cellrad::testing::data;
using cellrad::testing::read_vtp;
using cellrad::testing::scratch;
using cellrad::testing::write_file;

namespace {

/// Array `name` of `attr`, required to exist with `components` components and `tuples` tuples,
/// every value finite.
vtkDataArray* array(vtkFieldData* attr, const char* name, int components, vtkIdType tuples) {
  auto* a = attr->GetArray(name);
  BOOST_REQUIRE_MESSAGE(a != nullptr, name);
  BOOST_TEST(a->GetNumberOfComponents() == components, name);
  BOOST_REQUIRE_EQUAL(a->GetNumberOfTuples(), tuples);
  bool finite = true;
  for (vtkIdType i = 0; i < tuples; ++i)
    for (int c = 0; c < components; ++c) finite = finite && std::isfinite(a->GetComponent(i, c));
  BOOST_TEST(finite, name << " has a non-finite value");
  return a;
}

std::string field_string(vtkPolyData* pd, const char* name, vtkIdType k = 0) {
  auto* s = vtkStringArray::SafeDownCast(pd->GetFieldData()->GetAbstractArray(name));
  BOOST_REQUIRE_MESSAGE(s != nullptr, name);
  BOOST_REQUIRE(s->GetNumberOfValues() > k);
  return s->GetValue(k);
}

double field_number(vtkPolyData* pd, const char* name) { return array(pd->GetFieldData(), name, 1, 1)->GetComponent(0, 0); }

/// |B − E − ρH| per patch and band, largest relative to max(B, 1 W/m²), from the file.
double worst_identity_error(vtkPolyData* pd) {
  const auto n = pd->GetNumberOfCells();
  auto* cd = pd->GetCellData();
  auto *B = array(cd, "radiosity", 3, n), *E = array(cd, "emission", 3, n), *R = array(cd, "reflectance", 3, n),
       *H = array(cd, "irradiance", 3, n);
  double worst = 0;
  for (vtkIdType i = 0; i < n; ++i)
    for (int b = 0; b < 3; ++b) {
      const double err = std::fabs(B->GetComponent(i, b) - E->GetComponent(i, b) - R->GetComponent(i, b) * H->GetComponent(i, b));
      worst = std::max(worst, err / std::max(B->GetComponent(i, b), 1.0));
    }
  return worst;
}

/// Two lit unit squares sharing the edge x = y = 0 (z from 0 to 1): the floor y = 0, x in [0, 1]
/// (normal +y, material `lit`), and a second square of material `m2` continuing it into x < 0,
/// folded up by `fold_deg` about the edge (0: coplanar; 90: the wall x = 0, normal +x).
std::filesystem::path two_quads(const std::string& name, double fold_deg, const std::string& m2) {
  const double a = fold_deg * std::numbers::pi / 180.0;
  // The second quad continues the floor past x = 0 into x < 0, folded up by `fold_deg`.
  const double cx = -std::cos(a), cy = std::sin(a);
  std::ostringstream obj;
  obj.precision(17);
  obj << "mtllib " << name << ".mtl\n"
      << "v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\n"
      << "v " << cx << " " << cy << " 0\nv " << cx << " " << cy << " 1\n"
      << "usemtl lit\nf 1 4 3 2\nusemtl " << m2 << "\nf 5 6 4 1\n";
  write_file(name + ".mtl", "newmtl lit\nKd 0.5 0.5 0.5\nKe 1 1 1\nnewmtl other\nKd 0.5 0.5 0.5\nKe 1 1 1\n");
  return write_file(name + ".obj", obj.str());
}

struct Written {
  testing::Loaded loaded;
  solver::Solution sol;
  vtkSmartPointer<vtkPolyData> pd;
};

Written solve_and_write(const std::filesystem::path& obj, double patch, double crease_deg, const std::string& out) {
  Written w{testing::load(obj, patch), {}, nullptr};
  auto sol = solver::solve_standard(w.loaded.scene, {.tolerance = 1e-6});
  BOOST_REQUIRE(sol.ok());
  w.sol = std::move(*sol);
  const auto path = scratch() / out;
  BOOST_REQUIRE(exporting::write_vtp(path, w.loaded.input, w.loaded.scene, w.sol, {.crease_angle_deg = crease_deg}).ok());
  w.pd = read_vtp(path);
  return w;
}

/// Every point's cells (from the file's connectivity).
std::vector<std::vector<vtkIdType>> cells_of_points(vtkPolyData* pd) {
  std::vector<std::vector<vtkIdType>> out(static_cast<std::size_t>(pd->GetNumberOfPoints()));
  vtkNew<vtkIdList> ids;
  for (vtkIdType c = 0; c < pd->GetNumberOfCells(); ++c) {
    pd->GetCellPoints(c, ids);
    for (vtkIdType k = 0; k < ids->GetNumberOfIds(); ++k) out[static_cast<std::size_t>(ids->GetId(k))].push_back(c);
  }
  return out;
}

/// Checks that every point's radiosity is the area-weighted mean of its cells', and that its
/// cells share one material and normals within `crease_deg`; returns how many points there are.
vtkIdType check_smoothing(const Written& w, double crease_deg) {
  auto* pd = w.pd.Get();
  const auto cells = cells_of_points(pd);
  auto* pr = array(pd->GetPointData(), "radiosity", 3, pd->GetNumberOfPoints());
  auto* cr = pd->GetCellData()->GetArray("radiosity");
  auto* area = pd->GetCellData()->GetArray("area");
  auto* mat = pd->GetCellData()->GetArray("material_id");
  const auto& s = w.loaded.scene;
  const double cos_crease = std::cos(crease_deg * std::numbers::pi / 180.0);
  for (std::size_t p = 0; p < cells.size(); ++p) {
    double num[3] = {0, 0, 0}, den = 0;
    for (auto c : cells[p]) {
      const double a = area->GetComponent(c, 0);
      den += a;
      for (int b = 0; b < 3; ++b) num[b] += a * cr->GetComponent(c, b);
      for (auto d : cells[p]) {
        BOOST_TEST(mat->GetComponent(c, 0) == mat->GetComponent(d, 0));
        const auto i = static_cast<std::size_t>(c), j = static_cast<std::size_t>(d);
        BOOST_TEST((i == j || s.nx[i] * s.nx[j] + s.ny[i] * s.ny[j] + s.nz[i] * s.nz[j] > cos_crease));
      }
    }
    for (int b = 0; b < 3; ++b)
      BOOST_TEST(pr->GetComponent(static_cast<vtkIdType>(p), b) == num[b] / den, boost::test_tools::tolerance(1e-12));
  }
  return pd->GetNumberOfPoints();
}

/// Point ids at (x, y) = (0, 0): the fold edge of two_quads.
std::set<vtkIdType> edge_points(vtkPolyData* pd) {
  std::set<vtkIdType> out;
  for (vtkIdType p = 0; p < pd->GetNumberOfPoints(); ++p) {
    double x[3];
    pd->GetPoint(p, x);
    if (std::fabs(x[0]) < 1e-12 && std::fabs(x[1]) < 1e-12) out.insert(p);
  }
  return out;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(solve_vtp)

BOOST_AUTO_TEST_CASE(every_array_and_field_reads_back_and_radiosity_is_emission_plus_reflected_irradiance) {
  const auto loaded = testing::load(data("cornell_box.obj"), 0.08);
  const auto& s = loaded.scene;
  auto sol = solver::solve_standard(s, {.tolerance = 1e-3});
  BOOST_REQUIRE(sol.ok());
  const auto path = scratch() / "arrays.vtp";
  exporting::SolveVtpOptions opt;
  opt.provenance = {"9.9.9", "cellrad solve x.obj --tolerance 1e-3", {{"tolerance", "0.001"}, {"solver", "standard"}}};
  BOOST_REQUIRE(exporting::write_vtp(path, loaded.input, s, *sol, opt).ok());
  auto pd = read_vtp(path);
  const auto n = static_cast<vtkIdType>(s.size());
  BOOST_REQUIRE_EQUAL(pd->GetNumberOfCells(), n);
  auto* cd = pd->GetCellData();
  for (const char* name : {"radiosity", "irradiance", "absorbed", "unshot", "emission", "reflectance"}) array(cd, name, 3, n);
  for (const char* name : {"luminance", "area", "material_id", "group_id", "source_face", "subscene"}) array(cd, name, 1, n);
  BOOST_TEST(std::string(cd->GetScalars()->GetName()) == "luminance");  // ParaView's first colouring
  auto* color = vtkUnsignedCharArray::SafeDownCast(cd->GetArray("color"));
  BOOST_REQUIRE(color != nullptr);
  BOOST_TEST(color->GetNumberOfComponents() == 3);
  BOOST_TEST(color->GetNumberOfTuples() == n);
  const auto np = pd->GetNumberOfPoints();
  for (const char* name : {"radiosity", "irradiance"}) array(pd->GetPointData(), name, 3, np);
  array(pd->GetPointData(), "luminance", 1, np);
  BOOST_TEST(vtkUnsignedCharArray::SafeDownCast(pd->GetPointData()->GetArray("color")) != nullptr);

  // The identity the solver promises, and the arrays derived from it.
  BOOST_TEST(worst_identity_error(pd) <= 1e-9);
  auto *B = cd->GetArray("radiosity"), *H = cd->GetArray("irradiance"), *R = cd->GetArray("reflectance"),
       *A = cd->GetArray("absorbed"), *L = cd->GetArray("luminance"), *area = cd->GetArray("area");
  double absorbed_W = 0, lit = 0;
  for (vtkIdType i = 0; i < n; ++i) {
    for (int b = 0; b < 3; ++b) {
      BOOST_TEST(A->GetComponent(i, b) == (1 - R->GetComponent(i, b)) * H->GetComponent(i, b));
      absorbed_W += A->GetComponent(i, b) * area->GetComponent(i, 0) / 3.0;
    }
    BOOST_TEST(L->GetComponent(i, 0) == exporting::luminance(B->GetComponent(i, 0), B->GetComponent(i, 1), B->GetComponent(i, 2)),
               boost::test_tools::tolerance(1e-15));
    lit = std::max(lit, H->GetComponent(i, 0));
  }
  BOOST_TEST(lit > 0);
  // What the patches absorbed is what the solver's ledger says was absorbed.
  BOOST_TEST(absorbed_W == sol->energy.absorbed, boost::test_tools::tolerance(1e-9));

  // Names: the strings per cell are the input's, through the ids and the field-data tables.
  auto* mat = vtkStringArray::SafeDownCast(cd->GetAbstractArray("material"));
  auto* grp = vtkStringArray::SafeDownCast(cd->GetAbstractArray("group"));
  BOOST_REQUIRE((mat != nullptr && grp != nullptr));
  BOOST_REQUIRE_EQUAL(mat->GetNumberOfValues(), n);
  std::set<std::string> materials;
  for (vtkIdType i = 0; i < n; ++i) {
    const auto f = s.source_face[static_cast<std::size_t>(i)];
    BOOST_TEST(mat->GetValue(i) == loaded.input.materials[loaded.input.face_material[f]].name);
    BOOST_TEST(grp->GetValue(i) == loaded.input.groups[loaded.input.face_group[f]]);
    BOOST_TEST(mat->GetValue(i) == field_string(pd, "material_names", static_cast<vtkIdType>(cd->GetArray("material_id")->GetComponent(i, 0))));
    materials.insert(mat->GetValue(i));
  }
  BOOST_TEST(materials.count("light") + materials.count("red") + materials.count("green") + materials.count("white") == 4u);

  // The lamp is displayed near white; the walls mostly neither black nor clipped.
  int lamp_min = 255;
  std::size_t walls = 0, clipped = 0, dark = 0;
  for (vtkIdType i = 0; i < n; ++i) {
    const int c = std::max({color->GetValue(3 * i), color->GetValue(3 * i + 1), color->GetValue(3 * i + 2)});
    if (s.emission[0][static_cast<std::size_t>(i)] > 0) {
      lamp_min = std::min(lamp_min, c);
      continue;
    }
    ++walls;
    clipped += c == 255;
    dark += c < 40;
  }
  BOOST_TEST(lamp_min >= 240);
  BOOST_TEST(clipped * 20 < walls, clipped << " of " << walls << " wall patches clipped");
  BOOST_TEST(dark * 20 < walls, dark << " of " << walls << " wall patches nearly black");

  // Field data.
  BOOST_TEST(field_string(pd, "cellrad_version") == "9.9.9");
  BOOST_TEST(field_string(pd, "command_line") == opt.provenance.command_line);
  BOOST_TEST(field_string(pd, "settings", 1) == "solver=standard");
  BOOST_TEST(field_string(pd, "units").find("m") != std::string::npos);
  BOOST_TEST(field_string(pd, "color_tone_map").find("Reinhard") != std::string::npos);
  BOOST_TEST(field_number(pd, "shots") == static_cast<double>(sol->shots));
  BOOST_TEST(field_number(pd, "converged") == (sol->converged ? 1.0 : 0.0));
  BOOST_TEST(field_number(pd, "unshot_fraction") == sol->unshot_fraction);
  BOOST_TEST(field_number(pd, "energy_emitted_W") == sol->energy.emitted);
  BOOST_TEST(field_number(pd, "energy_absorbed_W") == sol->energy.absorbed);
  BOOST_TEST(field_number(pd, "energy_escaped_W") == sol->energy.escaped);
  BOOST_TEST(field_number(pd, "energy_unshot_W") == sol->energy.unshot);
  BOOST_TEST(field_number(pd, "energy_in_flight_W") == sol->energy.in_flight);
  BOOST_TEST(field_number(pd, "color_exposure") > 0);
  BOOST_TEST(field_number(pd, "crease_angle_deg") == 30.0);
}

BOOST_AUTO_TEST_CASE(blocked_solver_irradiance_keeps_the_identity_and_the_ledger) {
  auto p = pipeline::prepare(data("cornell_box.obj"), {.patch_size = 0.1, .grid = "2x2x2"});
  BOOST_REQUIRE(p.ok());
  auto sol = solver::solve(p->scene, {.method = solver::Method::Blocked, .shooting = {.tolerance = 1e-3}});
  BOOST_REQUIRE(sol.ok());
  const auto path = scratch() / "blocked.vtp";
  BOOST_REQUIRE(exporting::write_vtp(path, p->input, p->scene, *sol).ok());
  auto pd = read_vtp(path);
  BOOST_TEST(worst_identity_error(pd) <= 1e-9);
  double absorbed_W = 0;
  for (std::size_t i = 0; i < p->scene.size(); ++i)
    for (int b = 0; b < 3; ++b)
      absorbed_W += (1 - p->scene.reflectance[b][i]) * sol->irradiance[b][i] * p->scene.area[i] / 3.0;
  BOOST_TEST(absorbed_W == sol->energy.absorbed, boost::test_tools::tolerance(1e-9));
}

BOOST_AUTO_TEST_CASE(a_uniformly_lit_plane_has_its_cells_value_at_every_vertex) {
  // One emitting square alone: B = E on every patch; the 5 x 5 corners are all shared.
  write_file("plane.mtl", "newmtl lamp\nKd 0.3 0.3 0.3\nKe 2 3 4\n");
  const auto obj = write_file("plane.obj", "mtllib plane.mtl\nv 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nusemtl lamp\nf 1 4 3 2\n");
  const auto w = solve_and_write(obj, 0.25, 30, "plane.vtp");
  BOOST_REQUIRE_EQUAL(w.pd->GetNumberOfCells(), 16);
  BOOST_TEST(check_smoothing(w, 30) == 25);
  auto* pr = w.pd->GetPointData()->GetArray("radiosity");
  for (vtkIdType p = 0; p < w.pd->GetNumberOfPoints(); ++p)
    for (int b = 0; b < 3; ++b) BOOST_TEST(pr->GetComponent(p, b) == 2.0 + b, boost::test_tools::tolerance(1e-14));
}

BOOST_AUTO_TEST_CASE(a_crease_sharper_than_the_angle_is_not_averaged) {
  // Two lit squares folded 90° along z: each lights the other, unevenly.
  const auto obj = two_quads("fold90", 90, "lit");
  const auto sharp = solve_and_write(obj, 0.25, 30, "fold90_30.vtp");
  check_smoothing(sharp, 30);
  // Each of the 5 corner positions on the fold is two points (one per side)...
  BOOST_TEST(edge_points(sharp.pd).size() == 10u);
  // ...and with a crease angle above 90° one point, whose value mixes both sides.
  const auto soft = solve_and_write(obj, 0.25, 100, "fold90_100.vtp");
  check_smoothing(soft, 100);
  BOOST_TEST(edge_points(soft.pd).size() == 5u);
  BOOST_TEST(soft.pd->GetNumberOfPoints() == sharp.pd->GetNumberOfPoints() - 5);
  // A fold of 20° (a gentle bend) is smoothed at the default angle.
  const auto gentle = solve_and_write(two_quads("fold20", 20, "lit"), 0.25, 30, "fold20.vtp");
  check_smoothing(gentle, 30);
  BOOST_TEST(edge_points(gentle.pd).size() == 5u);
}

BOOST_AUTO_TEST_CASE(different_materials_are_never_averaged) {
  // Coplanar squares (no fold), two materials: the shared edge keeps two points per corner.
  const auto w = solve_and_write(two_quads("flat2", 0, "other"), 0.25, 180, "flat2.vtp");
  check_smoothing(w, 180);
  BOOST_TEST(edge_points(w.pd).size() == 10u);
  // Crease 0: every cell its own points.
  const auto flat = solve_and_write(two_quads("flat1", 0, "lit"), 0.25, 0, "flat1.vtp");
  BOOST_TEST(flat.pd->GetNumberOfPoints() == 4 * flat.pd->GetNumberOfCells());
}

BOOST_AUTO_TEST_CASE(face_table_sums_to_the_ledger_and_writes_csv_and_vtp) {
  const auto loaded = testing::load(data("cornell_box.obj"), 0.1);
  auto sol = solver::solve_standard(loaded.scene, {.tolerance = 1e-3});
  BOOST_REQUIRE(sol.ok());
  auto t = exporting::face_table(loaded.input, loaded.scene, *sol);
  BOOST_REQUIRE(t.ok());
  BOOST_TEST(t->faces.size() == loaded.input.face_count());  // the Cornell box drops no face
  double area = 0, absorbed = 0, garea = 0, gabsorbed = 0, patch_area = 0;
  std::size_t patches = 0;
  for (const auto& r : t->faces) {
    area += r.area_m2;
    absorbed += (r.absorbed_W[0] + r.absorbed_W[1] + r.absorbed_W[2]) / 3;
    patches += r.patches;
  }
  for (const auto& r : t->groups) {
    garea += r.area_m2;
    gabsorbed += (r.absorbed_W[0] + r.absorbed_W[1] + r.absorbed_W[2]) / 3;
  }
  for (double a : loaded.scene.area) patch_area += a;
  BOOST_TEST(patches == loaded.scene.size());
  BOOST_TEST(area == patch_area, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(garea == patch_area, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(absorbed == sol->energy.absorbed, boost::test_tools::tolerance(1e-9));
  BOOST_TEST(gabsorbed == sol->energy.absorbed, boost::test_tools::tolerance(1e-9));
  // The lamp's face: radiosity at least its emission, mean irradiance > 0.
  bool lamp = false;
  for (const auto& r : t->faces)
    if (r.material == "light") {
      lamp = true;
      BOOST_TEST(r.radiosity[0] >= loaded.input.materials[loaded.input.face_material[r.index]].emission[0]);
    }
  BOOST_TEST(lamp);

  const auto csv = scratch() / "faces.csv";
  BOOST_REQUIRE(exporting::write_face_table(csv, loaded.input, *t).ok());
  std::ifstream in(csv);
  std::string line;
  std::size_t rows = 0;
  std::getline(in, line);
  BOOST_TEST(line.rfind("kind,index,name,group,material,patches,area_m2,", 0) == 0u);
  while (std::getline(in, line)) ++rows;
  BOOST_TEST(rows == t->faces.size() + t->groups.size());

  const auto vtp = scratch() / "faces.vtp";
  BOOST_REQUIRE(exporting::write_face_table(vtp, loaded.input, *t).ok());
  auto pd = read_vtp(vtp);
  const auto nf = static_cast<vtkIdType>(t->faces.size());
  BOOST_TEST(pd->GetNumberOfCells() == nf);
  array(pd->GetCellData(), "radiosity", 3, nf);
  array(pd->GetCellData(), "absorbed_W", 3, nf);
  array(pd->GetFieldData(), "group_absorbed_W", 3, static_cast<vtkIdType>(t->groups.size()));
  BOOST_TEST(vtkStringArray::SafeDownCast(pd->GetCellData()->GetAbstractArray("name")) != nullptr);

  for (const char* bad : {"faces.txt", "faces", "faces.CSV.gz"}) {
    BOOST_TEST(!exporting::table_format(bad, "--faces-output").ok());
    BOOST_TEST(!exporting::write_face_table(scratch() / bad, loaded.input, *t).ok());
    BOOST_TEST(!std::filesystem::exists(scratch() / bad));
  }
}

BOOST_AUTO_TEST_CASE(tone_map_keeps_grey_grey_orders_values_and_exposes_the_walls) {
  BOOST_TEST(exporting::luminance(1, 1, 1) == 1.0, boost::test_tools::tolerance(1e-15));
  // Walls of luminance 1 and 4 (equal area) and a lamp of 1000: the lamp does not set the exposure.
  const std::vector<double> lum{1, 4, 1000}, area{1, 1, 1};
  const std::vector<std::uint8_t> emits{0, 0, 1};
  const auto tm = exporting::tone_map_for(lum, area, emits);
  BOOST_TEST(tm.exposure == exporting::kToneMapKey / 2.0, boost::test_tools::tolerance(1e-12));  // geometric mean 2
  const auto grey = tm({2, 2, 2});
  BOOST_TEST((grey[0] == grey[1] && grey[1] == grey[2]));
  // At the log-average: 0.18 / 1.18 linear, sRGB-encoded.
  const double v = 0.18 / 1.18;
  BOOST_TEST(grey[0] == std::lround(255 * (1.055 * std::pow(v, 1 / 2.4) - 0.055)));
  BOOST_TEST(tm({0, 0, 0})[0] == 0);
  int last = -1;
  for (double x : {0.01, 0.1, 1.0, 10.0, 100.0}) {
    const int c = tm({x, x, x})[0];
    BOOST_TEST(c > last);
    last = c;
  }
  const auto red = tm({3, 0, 0});
  BOOST_TEST((red[0] > 0 && red[1] == 0 && red[2] == 0));
}

BOOST_AUTO_TEST_CASE(auto_camera_looks_into_rooms_and_at_objects) {
  const auto cornell = testing::load(data("cornell_box.obj"), 0);
  exporting::PolyMesh m;
  const auto& s = cornell.scene;
  for (std::size_t p = 0; p < s.px.size(); ++p)
    m.points.insert(m.points.end(), {s.px[p] + s.origin.x, s.py[p] + s.origin.y, s.pz[p] + s.origin.z});
  for (std::size_t i = 0; i < s.size(); ++i)
    m.add_polygon(std::vector<std::uint32_t>(s.corner_point.begin() + s.corner_offset[i],
                                             s.corner_point.begin() + s.corner_offset[i + 1]));
  // The box is open at z = 0: the camera looks in through it from z < 0, at the centre.
  const auto cam = exporting::auto_camera(m);
  BOOST_TEST(cam.position[2] < 0);
  BOOST_TEST(cam.position[0] == 0.278, boost::test_tools::tolerance(1e-2));
  BOOST_TEST(cam.focal[2] > 0);
  // Closed by a front wall (facing in): the camera goes inside.
  const double z0 = 0;
  const auto base = static_cast<std::uint32_t>(m.point_count());
  m.points.insert(m.points.end(), {0, 0, z0, 0.556, 0, z0, 0.556, 0.549, z0, 0, 0.549, z0});
  m.add_polygon(std::vector<std::uint32_t>{base, base + 1, base + 2, base + 3});  // normal +z: inward
  const auto inside = exporting::auto_camera(m);
  for (int a = 0; a < 3; ++a) BOOST_TEST((inside.position[a] > -1e-9 && inside.position[a] < 0.56));
  // A lone square: from outside, above it.
  exporting::PolyMesh q;
  q.points = {0, 0, 0, 1, 0, 0, 1, 0, 1, 0, 0, 1};
  q.add_polygon(std::vector<int>{0, 3, 2, 1});
  const auto out = exporting::auto_camera(q);
  BOOST_TEST(out.position[1] > 0.5);
}

BOOST_AUTO_TEST_CASE(render_writes_a_png_of_the_requested_size_that_shows_the_scene) {
  const auto loaded = testing::load(data("cornell_box.obj"), 0.1);
  auto sol = solver::solve_standard(loaded.scene, {.tolerance = 1e-3});
  BOOST_REQUIRE(sol.ok());
  const auto vtp = scratch() / "render.vtp";
  BOOST_REQUIRE(exporting::write_vtp(vtp, loaded.input, loaded.scene, *sol).ok());
  for (const std::string color : {"color", "luminance"}) {
    const auto png = scratch() / ("render_" + color + ".png");
    BOOST_REQUIRE(exporting::render_png(vtp, png, {.width = 160, .height = 120, .color = color, .log_scale = color != "color"}).ok());
    vtkNew<vtkPNGReader> reader;
    reader->SetFileName(png.c_str());
    reader->Update();
    auto* img = reader->GetOutput();
    int dims[3];
    img->GetDimensions(dims);
    BOOST_TEST(dims[0] == 160);
    BOOST_TEST(dims[1] == 120);
    // Most pixels show the box, not the background (the corner pixel).
    const auto* px = static_cast<const unsigned char*>(img->GetScalarPointer());
    const int comps = img->GetNumberOfScalarComponents();
    std::size_t differ = 0;
    for (int k = 0; k < dims[0] * dims[1]; ++k)
      for (int c = 0; c < 3; ++c)
        if (px[k * comps + c] != px[c]) {
          ++differ;
          break;
        }
    BOOST_TEST(differ > static_cast<std::size_t>(dims[0] * dims[1]) / 2, color << ": " << differ);
  }
  BOOST_TEST(!exporting::render_png(vtp, scratch() / "none.png", {.color = "no_such_array"}).ok());
  BOOST_TEST(!exporting::render_png(scratch() / "missing.vtp", scratch() / "none.png", {}).ok());
  BOOST_TEST(!std::filesystem::exists(scratch() / "none.png"));
}

BOOST_AUTO_TEST_CASE(paraview_script_names_the_file_and_its_colouring) {
  const auto loaded = testing::load(data("cornell_box.obj"), 0.2);
  auto sol = solver::solve_standard(loaded.scene, {.tolerance = 1e-2});
  BOOST_REQUIRE(sol.ok());
  const auto vtp = scratch() / "pv.vtp";
  const auto script = exporting::paraview_script_path(vtp);
  BOOST_TEST(script.filename() == "pv.pvpython.py");
  BOOST_REQUIRE(exporting::write_vtp(vtp, loaded.input, loaded.scene, *sol, {.paraview_script = script}).ok());
  const auto text = testing::slurp(script);
  for (const char* needle : {"XMLPolyDataReader", "NAME = 'pv.vtp'", "('POINTS', 'color')", "MapScalars = 0",
                             "'luminance'", "UseLogScale = 1", "CameraPosition = [", "SaveScreenshot"})
    BOOST_TEST(text.find(needle) != std::string::npos, needle);
}

BOOST_AUTO_TEST_SUITE_END()
