// The only file that includes VTK: PolyMesh -> vtkPolyData -> vtkXMLPolyDataWriter.
#include <cellrad/export/atomic_file.h>
#include <cellrad/export/poly_data.h>

#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDoubleArray.h>
#include <vtkFieldData.h>
#include <vtkIntArray.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <vtkStringArray.h>
#include <vtkUnsignedCharArray.h>
#include <vtkObjectFactory.h>
#include <vtkXMLPolyDataWriter.h>

#include <ostream>

namespace cellrad::exporting {
namespace {

template <class VtkArray, class T>
vtkSmartPointer<vtkAbstractArray> make_array(const DataArray& a, const std::vector<T>& values) {
  auto v = vtkSmartPointer<VtkArray>::New();
  v->SetName(a.name.c_str());
  v->SetNumberOfComponents(a.components);
  v->SetNumberOfTuples(static_cast<vtkIdType>(values.size() / static_cast<std::size_t>(a.components)));
  for (std::size_t k = 0; k < values.size(); ++k) v->SetValue(static_cast<vtkIdType>(k), values[k]);
  return v;
}

vtkSmartPointer<vtkAbstractArray> make_array(const DataArray& a) {
  if (const auto* d = std::get_if<std::vector<double>>(&a.values)) return make_array<vtkDoubleArray>(a, *d);
  if (const auto* c = std::get_if<std::vector<std::uint8_t>>(&a.values)) return make_array<vtkUnsignedCharArray>(a, *c);
  return make_array<vtkIntArray>(a, std::get<std::vector<std::int32_t>>(a.values));
}

vtkSmartPointer<vtkAbstractArray> make_array(const StringArray& s) {
  auto v = vtkSmartPointer<vtkStringArray>::New();
  v->SetName(s.name.c_str());
  for (const auto& x : s.values) v->InsertNextValue(x);
  return v;
}

Status check_arrays(const std::vector<DataArray>& arrays, std::size_t tuples, const char* what,
                    const std::filesystem::path& path) {
  for (const auto& a : arrays)
    if (a.components < 1 || a.size() != tuples * static_cast<std::size_t>(a.components))
      return Error{ErrorKind::SolverFailure,
                   std::string(what) + " array '" + a.name + "' does not have components x " + what + " values",
                   path.string(), 0};
  return {};
}

Status check_mesh(const PolyMesh& m, const std::filesystem::path& path) {
  auto bad = [&](const std::string& why) { return Error{ErrorKind::SolverFailure, why, path.string(), 0}; };
  if (m.points.size() % 3 != 0) return bad("point coordinates are not x, y, z triples");
  if (m.offsets.empty() || m.offsets.front() != 0 || m.offsets.back() != static_cast<std::int64_t>(m.corners.size()))
    return bad("polygon offsets do not span the corners");
  for (std::size_t k = 1; k < m.offsets.size(); ++k)
    if (m.offsets[k] < m.offsets[k - 1]) return bad("polygon offsets decrease");
  const auto points = static_cast<std::int64_t>(m.point_count());
  for (auto c : m.corners)
    if (c < 0 || c >= points) return bad("a polygon corner names no point");
  if (auto st = check_arrays(m.cell_arrays, m.polygon_count(), "cell", path); !st) return st;
  for (const auto& a : m.field_arrays)
    if (a.components < 1 || a.size() % static_cast<std::size_t>(a.components) != 0)
      return bad("field array '" + a.name + "' is not whole tuples");
  for (const auto& c : m.cell_strings)
    if (c.values.size() != m.polygon_count()) return bad("cell string array '" + c.name + "' is not one per cell");
  return check_arrays(m.point_arrays, m.point_count(), "point", path);
}

/// vtkXMLPolyDataWriter onto a caller's stream: vtkXMLWriter writes to a set `Stream` as it is
/// (rewound to 0, left open), but the member has no public setter.
class StreamPolyDataWriter : public vtkXMLPolyDataWriter {
 public:
  static StreamPolyDataWriter* New();
  vtkTypeMacro(StreamPolyDataWriter, vtkXMLPolyDataWriter)
  void SetOutputStream(std::ostream* out) { this->Stream = out; }

 protected:
  StreamPolyDataWriter() = default;
};
vtkStandardNewMacro(StreamPolyDataWriter);

}  // namespace

Status write_polydata(const std::filesystem::path& path, const PolyMesh& m) {
  if (auto st = check_mesh(m, path); !st) return st;

  vtkNew<vtkPoints> points;
  points->SetDataTypeToDouble();
  points->SetNumberOfPoints(static_cast<vtkIdType>(m.point_count()));
  for (std::size_t k = 0; k < m.point_count(); ++k)
    points->SetPoint(static_cast<vtkIdType>(k), m.points[3 * k], m.points[3 * k + 1], m.points[3 * k + 2]);
  vtkNew<vtkCellArray> polys;
  for (std::size_t k = 0; k < m.polygon_count(); ++k) {
    polys->InsertNextCell(static_cast<vtkIdType>(m.offsets[k + 1] - m.offsets[k]));
    for (auto c = m.offsets[k]; c < m.offsets[k + 1]; ++c)
      polys->InsertCellPoint(static_cast<vtkIdType>(m.corners[static_cast<std::size_t>(c)]));
  }
  vtkNew<vtkPolyData> pd;
  pd->SetPoints(points);
  pd->SetPolys(polys);
  for (const auto& a : m.cell_arrays) pd->GetCellData()->AddArray(make_array(a));
  if (!m.cell_arrays.empty()) pd->GetCellData()->SetActiveScalars(m.cell_arrays.front().name.c_str());
  for (const auto& a : m.point_arrays) pd->GetPointData()->AddArray(make_array(a));
  if (!m.point_arrays.empty()) pd->GetPointData()->SetActiveScalars(m.point_arrays.front().name.c_str());
  for (const auto& s : m.cell_strings) pd->GetCellData()->AddArray(make_array(s));
  for (const auto& s : m.field_strings) pd->GetFieldData()->AddArray(make_array(s));
  for (const auto& a : m.field_arrays) pd->GetFieldData()->AddArray(make_array(a));

  // VTK writes onto write_stream_atomically's stream, which checks every write(2) (VTK's own file
  // output ignores a full disk and can crash part-way through) and holds no copy of the file
  // (writing to VTK's output string held the compressed file two or three times over: ~400 MB
  // for a 10^6-patch building).
  vtkNew<StreamPolyDataWriter> writer;
  writer->SetInputData(pd);
  writer->SetDataModeToBinary();
  writer->SetCompressorTypeToZLib();
  return write_stream_atomically(path, [&](std::ostream& out) -> Status {
    writer->SetOutputStream(&out);
    if (writer->Write() != 1) return Error{ErrorKind::Io, "VTK writer failed", path.string(), 0};
    return {};
  });
}

}  // namespace cellrad::exporting
