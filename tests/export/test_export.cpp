#define BOOST_TEST_MODULE export
#include <cellrad/testing/scene.h>

#include "read_vtp.h"

#include <cellrad/export/atomic_file.h>
#include <cellrad/export/matrix_writer.h>
#include <cellrad/export/poly_data.h>
#include <cellrad/export/vtk_writer.h>
#include <cellrad/solver/area_form_factor.h>
#include <cellrad/solver/progressive.h>
#include <cellrad/solver/view_factor_stats.h>

#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkFieldData.h>
#include <vtkIdList.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPolyData.h>
#include <vtkStringArray.h>
#include <vtkXMLPolyDataReader.h>

#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

using namespace cellrad;
using cellrad::testing::data;
using cellrad::testing::read_vtp;
using cellrad::testing::scratch;

namespace {
bool no_temporaries_left() {
  for (const auto& e : std::filesystem::directory_iterator(scratch()))
    if (e.path().string().find(".tmp.") != std::string::npos) return false;
  return true;
}

/// Every value of cell or point array `name` in `pd`, tuple after tuple; NaN compares equal to NaN.
void check_array(vtkDataSetAttributes* attributes, const std::string& name, int components,
                 const std::vector<double>& expected) {
  auto* a = attributes->GetArray(name.c_str());
  BOOST_REQUIRE_MESSAGE(a != nullptr, name);
  BOOST_TEST(a->GetNumberOfComponents() == components, name);
  BOOST_REQUIRE_EQUAL(static_cast<std::size_t>(a->GetNumberOfValues()), expected.size());
  for (std::size_t k = 0; k < expected.size(); ++k) {
    const double v = a->GetComponent(static_cast<vtkIdType>(k) / components, static_cast<int>(k) % components);
    BOOST_TEST((v == expected[k] || (std::isnan(v) && std::isnan(expected[k]))), name << "[" << k << "]");
  }
}

/// Doubles a text or binary round trip could lose: subnormal, smallest normal, negative zero.
const std::vector<double> kAwkward = {0.1, 1.0 / 3.0, -0.0, 5e-324, 2.2250738585072014e-308, -123.456};
/// NaN and the largest double go in a 1-component array: VTK stores the L2-norm range of a
/// multi-component array in the file, which overflows to inf there and its reader cannot parse.
const std::vector<double> kExtreme = {std::numeric_limits<double>::quiet_NaN(), 1.7976931348623157e308, 0, 1, 2};

/// A 3-row matrix with exchange areas chosen so that F_IJ = G_IJ / A_I exercises awkward digits;
/// row 2 has zero area (F = 0 there).
solver::ViewFactorMatrix small_matrix() {
  solver::ViewFactorMatrix m;
  m.rows = 3;
  m.area = {0.7, 3.0, 0.0};
  const double G[3][3] = {{0.0, 0.1, 1e-300}, {0.1, 1.0 / 7.0, 0.0}, {0.0, 0.0, 0.0}};
  m.exchange.assign(9, 0.0);
  for (std::size_t I = 0; I < 3; ++I)
    for (std::size_t J = 0; J < 3; ++J) m.exchange[J * 3 + I] = G[I][J];
  return m;
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// A path whose parent is a regular file: no directory can be made there, even as root.
std::filesystem::path unwritable(const std::string& name) {
  const auto blocker = scratch() / "not_a_directory";
  std::ofstream(blocker) << "x";
  return blocker / name;
}
}  // namespace

BOOST_AUTO_TEST_SUITE(vtk)

BOOST_AUTO_TEST_CASE(vtp_reads_back_with_one_cell_per_patch) {
  const auto loaded = cellrad::testing::load(data("cornell_box.obj"), 0.08);
  const auto& s = loaded.scene;
  auto sol = solver::solve_standard(s, {.tolerance = 1e-3});
  BOOST_REQUIRE(sol.ok());
  const auto path = scratch() / "cornell.vtp";
  BOOST_REQUIRE(exporting::write_vtp(path, loaded.input, s, *sol).ok());
  BOOST_TEST(no_temporaries_left());

  vtkNew<vtkXMLPolyDataReader> reader;
  reader->SetFileName(path.c_str());
  reader->Update();
  vtkPolyData* pd = reader->GetOutput();
  BOOST_REQUIRE(pd != nullptr);
  BOOST_TEST(static_cast<std::size_t>(pd->GetNumberOfCells()) == s.size());
  auto* rad = pd->GetCellData()->GetArray("radiosity");
  BOOST_REQUIRE(rad != nullptr);
  BOOST_TEST(rad->GetNumberOfComponents() == 3);
  for (vtkIdType i = 0; i < rad->GetNumberOfTuples(); ++i)
    for (int b = 0; b < 3; ++b) {
      const double v = rad->GetComponent(i, b);
      BOOST_TEST((std::isfinite(v) && v >= 0));
      BOOST_TEST(v == sol->radiosity[b][i]);  // doubles round-trip exactly
    }
  for (const char* name : {"emission", "reflectance", "area", "source_face", "subscene"})
    BOOST_TEST(pd->GetCellData()->GetArray(name) != nullptr, name);
  auto* prad = pd->GetPointData()->GetArray("radiosity");
  BOOST_REQUIRE(prad != nullptr);
  BOOST_TEST(prad->GetNumberOfComponents() == 3);
  BOOST_TEST(prad->GetNumberOfTuples() == pd->GetNumberOfPoints());
  // Coordinates are the input's again: the box spans x in [0, 0.556].
  double bounds[6];
  pd->GetBounds(bounds);
  BOOST_TEST(bounds[0] == 0.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(bounds[1] == 0.556, boost::test_tools::tolerance(1e-12));
  // Area array sums to the scene's area.
  double total = 0, expected = 0;
  auto* area = pd->GetCellData()->GetArray("area");
  for (vtkIdType i = 0; i < area->GetNumberOfTuples(); ++i) total += area->GetComponent(i, 0);
  for (double a : s.area) expected += a;
  BOOST_TEST(total == expected, boost::test_tools::tolerance(1e-12));
}

BOOST_AUTO_TEST_CASE(non_finite_radiosity_writes_nothing) {
  const auto loaded = cellrad::testing::load(data("tests/parallel_squares.obj"), 0);
  auto sol = solver::solve_standard(loaded.scene, {.tolerance = 1e-3});
  BOOST_REQUIRE(sol.ok());
  const auto path = scratch() / "nan.vtp";
  for (auto* band : {&sol->radiosity[1], &sol->irradiance[2], &sol->unshot[0]}) {
    const double keep = (*band)[0];
    (*band)[0] = std::numeric_limits<double>::quiet_NaN();
    BOOST_TEST(!exporting::write_vtp(path, loaded.input, loaded.scene, *sol).ok());
    (*band)[0] = keep;
  }
  BOOST_TEST(!std::filesystem::exists(path));
  BOOST_TEST(no_temporaries_left());
}

BOOST_AUTO_TEST_CASE(failed_writer_leaves_no_file) {
  const auto path = scratch() / "half.json";
  auto st = exporting::write_atomically(path, [](const std::filesystem::path& tmp) -> Status {
    std::ofstream(tmp) << "{\"half\": ";  // a writer that dies half-way
    return Error{ErrorKind::Io, "simulated failure", tmp.string(), 0};
  });
  BOOST_TEST(!st.ok());
  BOOST_TEST(!std::filesystem::exists(path));
  BOOST_TEST(no_temporaries_left());
  BOOST_TEST(exporting::write_text_atomically(path, "{}\n").ok());
  BOOST_TEST(std::filesystem::file_size(path) == 3u);
}

BOOST_AUTO_TEST_CASE(polydata_round_trips_points_polygons_and_arrays) {
  exporting::PolyMesh m;
  m.points = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0.1, -0.0, 5e-324};
  m.add_polygon(std::vector<int>{0, 1, 2, 3});
  m.add_polygon(std::vector<int>{1, 4, 2});
  const std::vector<double>& rgb = kAwkward;
  m.cell_arrays = {{"rgb", 3, rgb}, {"id", 1, std::vector<std::int32_t>{-1, std::numeric_limits<std::int32_t>::max()}}};
  m.point_arrays = {{"w", 1, kExtreme}};
  m.field_strings = {{"names", {"first", "", "third one"}}};
  const auto path = scratch() / "mesh.vtp";
  BOOST_REQUIRE(exporting::write_polydata(path, m).ok());
  BOOST_TEST(no_temporaries_left());

  const auto pd = read_vtp(path);
  BOOST_REQUIRE(pd->GetNumberOfPoints() == 5);
  for (vtkIdType i = 0; i < 5; ++i) {
    double p[3];
    pd->GetPoint(i, p);
    for (int c = 0; c < 3; ++c) BOOST_TEST(p[c] == m.points[3 * static_cast<std::size_t>(i) + static_cast<std::size_t>(c)]);
  }
  BOOST_REQUIRE(pd->GetNumberOfPolys() == 2);
  vtkNew<vtkIdList> ids;
  for (vtkIdType c = 0; c < 2; ++c) {
    pd->GetCellPoints(c, ids);
    BOOST_REQUIRE(ids->GetNumberOfIds() == m.offsets[c + 1] - m.offsets[c]);
    for (vtkIdType k = 0; k < ids->GetNumberOfIds(); ++k) BOOST_TEST(ids->GetId(k) == m.corners[m.offsets[c] + k]);
  }
  check_array(pd->GetCellData(), "rgb", 3, rgb);
  check_array(pd->GetCellData(), "id", 1, {-1, std::numeric_limits<std::int32_t>::max()});
  BOOST_TEST(pd->GetCellData()->GetArray("id")->GetDataType() == VTK_INT);
  BOOST_TEST(pd->GetCellData()->GetArray("rgb")->GetDataType() == VTK_DOUBLE);
  BOOST_TEST(std::signbit(pd->GetCellData()->GetArray("rgb")->GetComponent(0, 2)));  // -0.0 kept
  check_array(pd->GetPointData(), "w", 1, kExtreme);
  BOOST_TEST(std::string(pd->GetCellData()->GetScalars()->GetName()) == "rgb");  // the first is active
  BOOST_TEST(std::string(pd->GetPointData()->GetScalars()->GetName()) == "w");
  auto* names = vtkStringArray::SafeDownCast(pd->GetFieldData()->GetAbstractArray("names"));
  BOOST_REQUIRE(names != nullptr);
  BOOST_REQUIRE(names->GetNumberOfValues() == 3);
  BOOST_TEST(names->GetValue(0) == "first");
  BOOST_TEST(names->GetValue(1) == "");
  BOOST_TEST(names->GetValue(2) == "third one");
}

BOOST_AUTO_TEST_CASE(inconsistent_polydata_writes_nothing) {
  const auto path = scratch() / "bad.vtp";
  exporting::PolyMesh m;
  m.points = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  m.add_polygon(std::vector<int>{0, 1, 2});
  m.cell_arrays = {{"two_values_for_one_cell", 1, std::vector<double>{1, 2}}};
  BOOST_TEST(!exporting::write_polydata(path, m).ok());
  m.cell_arrays.clear();
  m.add_polygon(std::vector<int>{0, 1, 3});  // no point 3
  BOOST_TEST(!exporting::write_polydata(path, m).ok());
  BOOST_TEST(!std::filesystem::exists(path));
  BOOST_TEST(no_temporaries_left());
}

BOOST_AUTO_TEST_CASE(view_factor_vtp_carries_each_rows_statistics) {
  auto in = meshing::read_obj(data("cornell_box.obj"), {.require_emitter = false});
  BOOST_REQUIRE(in.ok());
  auto mesh = meshing::mesh_scene(*in, {.patch_size = 0});
  BOOST_REQUIRE(mesh.ok());
  auto fr = partition::freeze(*in, mesh->patches);
  BOOST_REQUIRE(fr.ok());
  const auto& s = fr->scene;
  std::vector<std::uint32_t> row_of_patch(s.source_face.begin(), s.source_face.end());
  solver::ViewFactorOptions opt;
  opt.pair.order = 1;
  opt.pair.tolerance = 0;
  opt.pair.vis_samples = 0;
  auto m = solver::view_factor_matrix(s, row_of_patch, in->face_count(), opt);
  BOOST_REQUIRE(m.ok());
  const auto st = solver::row_stats(*m);
  const auto path = scratch() / "vf.vtp";
  BOOST_REQUIRE(exporting::write_view_factor_vtp(path, *in, s, row_of_patch, *m, st).ok());

  const auto pd = read_vtp(path);
  BOOST_TEST(static_cast<std::size_t>(pd->GetNumberOfPoints()) == in->vertices.size());
  auto* face = pd->GetCellData()->GetArray("face");
  BOOST_REQUIRE(face != nullptr);
  std::vector<double> row_sum, reciprocity, error, area, row;
  for (vtkIdType c = 0; c < pd->GetNumberOfCells(); ++c) {
    const auto f = static_cast<std::size_t>(face->GetComponent(c, 0));
    BOOST_REQUIRE(f < in->face_count());
    row_sum.push_back(st.row_sum[f]);
    reciprocity.push_back(st.reciprocity[f]);
    error.push_back(st.error[f]);
    area.push_back(m->area[f]);
    row.push_back(static_cast<double>(f));  // rows are faces here
  }
  BOOST_TEST(pd->GetNumberOfCells() == static_cast<vtkIdType>(st.rows_used));
  check_array(pd->GetCellData(), "row_sum", 1, row_sum);
  check_array(pd->GetCellData(), "reciprocity_error", 1, reciprocity);
  check_array(pd->GetCellData(), "error_estimate", 1, error);  // NaN: fixed order has no estimate
  check_array(pd->GetCellData(), "row_area", 1, area);
  check_array(pd->GetCellData(), "row", 1, row);
  BOOST_TEST(std::string(pd->GetCellData()->GetScalars()->GetName()) == "row_sum");
}

BOOST_AUTO_TEST_CASE(findings_vtp_marks_each_input_face) {
  auto in = meshing::read_obj(data("cornell_box.obj"), {.require_emitter = false});
  BOOST_REQUIRE(in.ok());
  using meshing::FindingKind;
  const std::vector<meshing::Finding> findings = {{FindingKind::Needle, 1, meshing::Policy::Warn, ""},
                                                  {FindingKind::NonConvex, 1, meshing::Policy::Repair, ""},
                                                  {FindingKind::FlippedNormal, 3, meshing::Policy::Repair, ""}};
  const auto path = scratch() / "check.vtp";
  BOOST_REQUIRE(exporting::write_findings_vtp(path, *in, findings).ok());

  const auto pd = read_vtp(path);
  const std::size_t F = in->face_count();
  BOOST_REQUIRE(static_cast<std::size_t>(pd->GetNumberOfCells()) == F);
  std::vector<double> first(F, -1), count(F, 0), face(F);
  first[1] = static_cast<double>(FindingKind::Needle);
  first[3] = static_cast<double>(FindingKind::FlippedNormal);
  count[1] = 2;
  count[3] = 1;
  for (std::size_t f = 0; f < F; ++f) face[f] = static_cast<double>(f);
  check_array(pd->GetCellData(), "finding", 1, first);
  check_array(pd->GetCellData(), "findings", 1, count);
  check_array(pd->GetCellData(), "source_face", 1, face);
  vtkNew<vtkIdList> ids;
  pd->GetCellPoints(2, ids);
  BOOST_REQUIRE(static_cast<std::size_t>(ids->GetNumberOfIds()) == in->face_size(2));
  for (vtkIdType k = 0; k < ids->GetNumberOfIds(); ++k)
    BOOST_TEST(ids->GetId(k) == in->face_indices[in->face_offsets[2] + static_cast<std::size_t>(k)]);
  auto* kinds = vtkStringArray::SafeDownCast(pd->GetFieldData()->GetAbstractArray("finding_kinds"));
  BOOST_REQUIRE(kinds != nullptr);
  BOOST_REQUIRE(kinds->GetNumberOfValues() == meshing::kFindingKinds);
  for (int k = 0; k < meshing::kFindingKinds; ++k)
    BOOST_TEST(kinds->GetValue(k) == std::string(meshing::name(static_cast<FindingKind>(k))));
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(matrix)

BOOST_AUTO_TEST_CASE(csv_round_trips_every_positive_factor_exactly) {
  const auto m = small_matrix();
  const auto path = scratch() / "vf.csv";
  BOOST_REQUIRE(exporting::write_view_factor_csv(path, m).ok());
  BOOST_TEST(no_temporaries_left());
  std::istringstream text(slurp(path));
  std::string line;
  std::getline(text, line);
  BOOST_TEST(line == "i,j,F_ij");
  std::vector<std::pair<std::size_t, std::size_t>> seen;
  while (std::getline(text, line)) {
    std::size_t I = 0, J = 0;
    double F = 0;
    const char* p = line.data();
    const char* end = line.data() + line.size();
    auto r = std::from_chars(p, end, I);
    BOOST_REQUIRE((r.ec == std::errc() && *r.ptr == ','));
    r = std::from_chars(r.ptr + 1, end, J);
    BOOST_REQUIRE((r.ec == std::errc() && *r.ptr == ','));
    r = std::from_chars(r.ptr + 1, end, F);
    BOOST_REQUIRE((r.ec == std::errc() && r.ptr == end));
    BOOST_TEST(F == m.F(I, J));  // bitwise: the shortest round-trip form
    seen.emplace_back(I, J);
  }
  // Exactly the F > 0 entries, row by row: (0,1), (0,2), (1,0), (1,1); row 2 has no area.
  const std::vector<std::pair<std::size_t, std::size_t>> expected = {{0, 1}, {0, 2}, {1, 0}, {1, 1}};
  BOOST_TEST((seen == expected));
}

BOOST_AUTO_TEST_CASE(npy_round_trips_the_dense_matrix_exactly) {
  const auto m = small_matrix();
  const auto path = scratch() / "vf.npy";
  BOOST_REQUIRE(exporting::write_view_factor_npy(path, m).ok());
  const std::string b = slurp(path);
  BOOST_REQUIRE(b.size() > 10);
  BOOST_TEST(b.compare(0, 8, std::string("\x93NUMPY\x01\x00", 8)) == 0);
  const std::size_t hlen = static_cast<unsigned char>(b[8]) | (static_cast<std::size_t>(static_cast<unsigned char>(b[9])) << 8);
  BOOST_TEST((10 + hlen) % 64 == 0u);  // the data starts aligned
  const std::string header = b.substr(10, hlen);
  BOOST_TEST(header.find("'descr': '<f8'") != std::string::npos);
  BOOST_TEST(header.find("'fortran_order': True") != std::string::npos);
  BOOST_TEST(header.find("'shape': (3, 3)") != std::string::npos);
  BOOST_TEST(header.back() == '\n');
  BOOST_REQUIRE(b.size() == 10 + hlen + 9 * sizeof(double));
  for (std::size_t J = 0; J < 3; ++J)
    for (std::size_t I = 0; I < 3; ++I) {  // Fortran order: column after column
      double v = 0;
      std::memcpy(&v, b.data() + 10 + hlen + (J * 3 + I) * sizeof(double), sizeof v);
      BOOST_TEST(v == m.F(I, J));
    }
}

BOOST_AUTO_TEST_CASE(pair_report_needs_pair_methods) {
  auto m = small_matrix();
  const auto path = scratch() / "pairs.csv";
  BOOST_TEST(!exporting::write_pair_report(path, m).ok());
  BOOST_TEST(!std::filesystem::exists(path));
  m.order.assign(9, 2);
  m.depth.assign(9, 1);
  m.rays.assign(9, 16);
  BOOST_REQUIRE(exporting::write_pair_report(path, m).ok());
  std::istringstream text(slurp(path));
  std::string line;
  std::getline(text, line);
  BOOST_TEST(line == "i,j,F_ij,error_estimate,order,depth,rays");
  std::getline(text, line);
  BOOST_TEST(line.starts_with("0,1,"));
  BOOST_TEST(line.ends_with(",,2,1,16"));  // no error estimate in this matrix
}

BOOST_AUTO_TEST_CASE(failed_writes_return_an_error_and_leave_no_file) {
  const auto m = small_matrix();
  exporting::PolyMesh mesh;
  mesh.points = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  mesh.add_polygon(std::vector<int>{0, 1, 2});
  const auto csv = unwritable("vf.csv"), npy = unwritable("vf.npy"), vtp = unwritable("m.vtp");
  const Status results[] = {exporting::write_view_factor_csv(csv, m), exporting::write_view_factor_npy(npy, m),
                            exporting::write_polydata(vtp, mesh)};
  for (const auto& st : results) {
    BOOST_REQUIRE(!st.ok());
    BOOST_TEST((st.error().kind == ErrorKind::Io));
  }
  for (const auto& p : {csv, npy, vtp}) BOOST_TEST(!std::filesystem::exists(p));
  // A target that is a directory: the writer runs, the rename fails, the temporary goes.
  const auto dir = scratch() / "occupied.csv";
  std::filesystem::create_directories(dir);
  BOOST_TEST(!exporting::write_view_factor_csv(dir, m).ok());
  BOOST_TEST(std::filesystem::is_directory(dir));
  BOOST_TEST(no_temporaries_left());
}

BOOST_AUTO_TEST_SUITE_END()
