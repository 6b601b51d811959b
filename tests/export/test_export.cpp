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

#include <nlohmann/json.hpp>

#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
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
  // Bands held elsewhere (BandSpans): written as the interleaved tuples (R0 G0 B0, R1 G1 B1).
  const std::vector<double> red{1, kAwkward[1]}, green{-0.0, 4}, blue{5, kAwkward[5]};
  m.cell_arrays.push_back({"bands", 3, exporting::BandSpans{{red, green, blue}}});
  m.point_arrays = {{"w", 1, kExtreme}};
  m.field_strings = {{"names", {"first", "", "third one"}}};
  // Per-cell strings both ways: plain, and a table with one index per cell (a name longer than
  // std::string's in-place buffer, so a shared pointer would show).
  m.cell_strings = {{"plain", {"b", "a"}}, {"indexed", {"unused", "a name longer than sixteen", "x"}, {2, 1}}};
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
  check_array(pd->GetCellData(), "bands", 3, {1, -0.0, 5, kAwkward[1], 4, kAwkward[5]});
  BOOST_TEST(pd->GetCellData()->GetArray("bands")->GetDataType() == VTK_DOUBLE);
  BOOST_TEST(std::signbit(pd->GetCellData()->GetArray("bands")->GetComponent(0, 1)));  // -0.0 kept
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
  for (const auto* name : {"plain", "indexed"}) {
    auto* cs = vtkStringArray::SafeDownCast(pd->GetCellData()->GetAbstractArray(name));
    BOOST_REQUIRE(cs != nullptr);
    BOOST_REQUIRE(cs->GetNumberOfValues() == 2);
  }
  auto* plain = vtkStringArray::SafeDownCast(pd->GetCellData()->GetAbstractArray("plain"));
  auto* indexed = vtkStringArray::SafeDownCast(pd->GetCellData()->GetAbstractArray("indexed"));
  BOOST_TEST(plain->GetValue(0) == "b");
  BOOST_TEST(plain->GetValue(1) == "a");
  BOOST_TEST(indexed->GetValue(0) == "x");
  BOOST_TEST(indexed->GetValue(1) == "a name longer than sixteen");
}

BOOST_AUTO_TEST_CASE(inconsistent_polydata_writes_nothing) {
  const auto path = scratch() / "bad.vtp";
  exporting::PolyMesh m;
  m.points = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  m.add_polygon(std::vector<int>{0, 1, 2});
  m.cell_arrays = {{"two_values_for_one_cell", 1, std::vector<double>{1, 2}}};
  BOOST_TEST(!exporting::write_polydata(path, m).ok());
  m.cell_arrays.clear();
  const std::vector<double> one{1}, two{1, 2};
  m.cell_arrays = {{"unequal_bands", 3, exporting::BandSpans{{one, two, one}}}};
  BOOST_TEST(!exporting::write_polydata(path, m).ok());
  m.cell_arrays = {{"bands_as_one_component", 1, exporting::BandSpans{{one, one, one}}}};
  BOOST_TEST(!exporting::write_polydata(path, m).ok());
  m.cell_arrays.clear();
  m.cell_strings = {{"index_past_table", {"only"}, {1}}};
  BOOST_TEST(!exporting::write_polydata(path, m).ok());
  m.cell_strings = {{"two_names_for_one_cell", {"a", "b"}}};
  BOOST_TEST(!exporting::write_polydata(path, m).ok());
  m.cell_strings = {{"two_indices_for_one_cell", {"a"}, {0, 0}}};
  BOOST_TEST(!exporting::write_polydata(path, m).ok());
  m.cell_strings = {{"one_index", {"a", "b"}, {1}}};
  BOOST_TEST(exporting::write_polydata(path, m).ok());  // a table longer than the cells is fine
  std::filesystem::remove(path);
  m.cell_strings.clear();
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

/// Labels for small_matrix(): a name with a comma (quoted in CSV), one with a quote.
std::vector<exporting::MatrixRowLabel> small_labels(const solver::ViewFactorMatrix& m) {
  return {{"floor, north", "g0", "m", "box.obj:10", 0, m.area[0]},
          {"wall \"A\"", "g1", "m", "box.obj:11", 1, m.area[1]},
          {"lid", "g2", "m", "box.obj:12", 2, m.area[2]}};
}

BOOST_AUTO_TEST_CASE(csv_with_labels_names_both_rows_and_the_area) {
  const auto m = small_matrix();
  const auto path = scratch() / "named.csv";
  BOOST_REQUIRE(exporting::write_view_factor_csv(path, m, small_labels(m)).ok());
  std::istringstream text(slurp(path));
  std::string line;
  std::getline(text, line);
  BOOST_TEST(line == "i,j,F_ij,name_i,name_j,area_i_m2");
  std::getline(text, line);  // (0, 1): row 0's name holds a comma, row 1's a quote
  char F01[32];
  const std::string f01(F01, std::to_chars(F01, F01 + sizeof F01, m.F(0, 1)).ptr);
  BOOST_TEST(line == "0,1," + f01 + ",\"floor, north\",\"wall \"\"A\"\"\",0.7");
  int rows = 1;
  while (std::getline(text, line)) ++rows;
  BOOST_TEST(rows == 4);
}

BOOST_AUTO_TEST_CASE(mtx_read_back_equals_the_dense_matrix) {
  const auto m = small_matrix();
  const auto path = scratch() / "vf.mtx";
  BOOST_REQUIRE(exporting::write_view_factor_mtx(path, m, small_labels(m)).ok());
  std::istringstream text(slurp(path));
  std::string line;
  std::getline(text, line);
  BOOST_TEST(line == "%%MatrixMarket matrix coordinate real general");
  std::vector<std::string> row_comments;
  while (std::getline(text, line) && line.starts_with("%"))
    if (line.starts_with("% row ")) row_comments.push_back(line);
  BOOST_REQUIRE(row_comments.size() == 3u);
  BOOST_TEST(row_comments[0] == "% row 1: area_m2 0.7 floor, north");
  BOOST_TEST(row_comments[2] == "% row 3: area_m2 0 lid");
  std::size_t rows = 0, cols = 0, nnz = 0;
  std::istringstream(line) >> rows >> cols >> nnz;
  BOOST_TEST(rows == 3u);
  BOOST_TEST(cols == 3u);
  BOOST_TEST(nnz == 4u);
  double dense[3][3] = {};
  std::size_t read = 0;
  while (std::getline(text, line)) {
    std::size_t I = 0, J = 0;
    double F = 0;
    const char* end = line.data() + line.size();
    auto r = std::from_chars(line.data(), end, I);
    BOOST_REQUIRE((r.ec == std::errc() && *r.ptr == ' '));
    r = std::from_chars(r.ptr + 1, end, J);
    BOOST_REQUIRE((r.ec == std::errc() && *r.ptr == ' '));
    r = std::from_chars(r.ptr + 1, end, F);
    BOOST_REQUIRE((r.ec == std::errc() && r.ptr == end));
    BOOST_REQUIRE((I >= 1 && I <= 3 && J >= 1 && J <= 3));  // 1-based
    dense[I - 1][J - 1] = F;
    ++read;
  }
  BOOST_TEST(read == nnz);
  for (std::size_t I = 0; I < 3; ++I)
    for (std::size_t J = 0; J < 3; ++J) BOOST_TEST(dense[I][J] == m.F(I, J));  // bitwise
}

/// Little-endian unsigned integer of `n` bytes at `at`.
std::uint64_t read_le(const std::string& b, std::size_t at, int n) {
  std::uint64_t v = 0;
  for (int k = n - 1; k >= 0; --k) v = (v << 8) | static_cast<unsigned char>(b.at(at + static_cast<std::size_t>(k)));
  return v;
}

/// CRC-32 (IEEE), bit by bit: an implementation independent of the writer's table.
std::uint32_t crc32_bitwise(std::string_view s) {
  std::uint32_t c = ~0u;
  for (unsigned char byte : s) {
    c ^= byte;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return ~c;
}

BOOST_AUTO_TEST_CASE(npz_holds_scipy_csr_arrays_in_a_stored_zip) {
  const auto m = small_matrix();
  const auto path = scratch() / "vf.npz";
  BOOST_REQUIRE(exporting::write_view_factor_npz(path, m).ok());
  const std::string b = slurp(path);
  // Walk the local file headers: every entry stored (method 0), its CRC right.
  std::map<std::string, std::string> entries;
  std::size_t at = 0;
  while (read_le(b, at, 4) == 0x04034b50) {
    BOOST_TEST(read_le(b, at + 8, 2) == 0u);  // stored
    const auto crc = static_cast<std::uint32_t>(read_le(b, at + 14, 4));
    const std::size_t size = read_le(b, at + 18, 4), name_len = read_le(b, at + 26, 2), extra = read_le(b, at + 28, 2);
    BOOST_TEST(read_le(b, at + 22, 4) == size);
    const std::string name = b.substr(at + 30, name_len), data = b.substr(at + 30 + name_len + extra, size);
    BOOST_TEST(crc32_bitwise(data) == crc, name);
    entries[name] = data;
    at += 30 + name_len + extra + size;
  }
  BOOST_TEST(read_le(b, at, 4) == 0x02014b50u);  // the central directory follows
  const std::size_t eocd = b.size() - 22;
  BOOST_REQUIRE(read_le(b, eocd, 4) == 0x06054b50u);
  BOOST_TEST(read_le(b, eocd + 10, 2) == 5u);
  BOOST_TEST(read_le(b, eocd + 16, 4) == at);
  // Each entry an .npy: the dtype and shape scipy.sparse.load_npz expects.
  auto array = [&](const std::string& name, const std::string& descr, const std::string& shape) {
    const std::string& e = entries.at(name);
    BOOST_REQUIRE(e.compare(0, 8, std::string("\x93NUMPY\x01\x00", 8)) == 0);
    const std::size_t hlen = read_le(e, 8, 2);
    BOOST_TEST((10 + hlen) % 64 == 0u);
    const std::string h = e.substr(10, hlen);
    BOOST_TEST(h.find("'descr': '" + descr + "'") != std::string::npos, name << ": " << h);
    BOOST_TEST(h.find("'shape': " + shape) != std::string::npos, name << ": " << h);
    return e.substr(10 + hlen);
  };
  BOOST_TEST(array("format.npy", "|S3", "()") == "csr");
  const std::string shape = array("shape.npy", "<i8", "(2,)");
  BOOST_TEST(read_le(shape, 0, 8) == 3u);
  BOOST_TEST(read_le(shape, 8, 8) == 3u);
  const std::string indptr = array("indptr.npy", "<i4", "(4,)"), indices = array("indices.npy", "<i4", "(4,)"),
                    data = array("data.npy", "<f8", "(4,)");
  double dense[3][3] = {};
  for (std::size_t I = 0; I < 3; ++I)
    for (auto k = read_le(indptr, 4 * I, 4); k < read_le(indptr, 4 * (I + 1), 4); ++k) {
      double v = 0;
      std::memcpy(&v, data.data() + 8 * k, 8);
      dense[I][read_le(indices, 4 * k, 4)] = v;
    }
  for (std::size_t I = 0; I < 3; ++I)
    for (std::size_t J = 0; J < 3; ++J) BOOST_TEST(dense[I][J] == m.F(I, J));
}

BOOST_AUTO_TEST_CASE(the_extension_chooses_the_format_and_a_sidecar_names_the_rows) {
  const auto m = small_matrix();
  const auto labels = small_labels(m);
  const auto bad = scratch() / "vf.txt";
  const auto st = exporting::write_view_factor_matrix(bad, m, labels);
  BOOST_REQUIRE(!st.ok());
  BOOST_TEST((st.error().kind == ErrorKind::BadInput));
  for (const char* ext : {".csv", ".npy", ".mtx", ".npz"}) BOOST_TEST(st.error().message.find(ext) != std::string::npos);
  BOOST_TEST(!std::filesystem::exists(bad));
  BOOST_TEST(!std::filesystem::exists(exporting::matrix_sidecar_path(bad)));
  const auto npy = scratch() / "named.npy";
  BOOST_REQUIRE(exporting::write_view_factor_matrix(npy, m, labels).ok());
  BOOST_TEST(slurp(npy).compare(0, 6, "\x93NUMPY") == 0);
  BOOST_TEST(exporting::matrix_sidecar_path(npy).filename() == "named.npy.json");
  const auto j = nlohmann::json::parse(slurp(exporting::matrix_sidecar_path(npy)));
  BOOST_TEST(j["rows"].get<int>() == 3);
  BOOST_REQUIRE(j["surfaces"].size() == 3u);
  BOOST_TEST(j["surfaces"][1]["name"].get<std::string>() == "wall \"A\"");
  BOOST_TEST(j["surfaces"][1]["area_m2"].get<double>() == 3.0);
  BOOST_TEST(j["surfaces"][1]["location"].get<std::string>() == "box.obj:11");
  BOOST_TEST(j["surfaces"][2]["group"].get<std::string>() == "g2");
}

BOOST_AUTO_TEST_CASE(pair_report_writes_small_estimates_in_scientific_notation) {
  auto m = small_matrix();
  m.order.assign(9, 2);
  m.depth.assign(9, 1);
  m.rays.assign(9, 0);
  m.error.assign(9, 0.0);
  m.error[1 * 3 + 0] = 7e-10;  // |error of A_0 F_01| = 7e-10 m², F_01's estimate 1e-9
  const auto path = scratch() / "pairs_sci.csv";
  BOOST_REQUIRE(exporting::write_pair_report(path, m).ok());
  std::istringstream text(slurp(path));
  std::string line;
  std::getline(text, line);
  std::getline(text, line);
  BOOST_TEST(line.starts_with("0,1,"));
  const auto fields = [&] {
    std::vector<std::string> f;
    std::istringstream l(line);
    for (std::string x; std::getline(l, x, ',');) f.push_back(x);
    return f;
  }();
  BOOST_REQUIRE(fields.size() == 7u);
  BOOST_TEST(fields[3].find('e') != std::string::npos, fields[3]);
  BOOST_TEST(std::stod(fields[3]) == 7e-10 / 0.7, boost::test_tools::tolerance(1e-3));
  std::getline(text, line);  // (0, 2): F = 1e-300 / 0.7, not 0.000000
  BOOST_TEST(line.find("e-300") != std::string::npos, line);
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
