// The only file that includes VTK: PolyMesh -> vtkPolyData -> vtkXMLPolyDataWriter.
#include <cellrad/export/atomic_file.h>
#include <cellrad/export/poly_data.h>

#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDoubleArray.h>
#include <vtkFieldData.h>
#include <vtkIdTypeArray.h>
#include <vtkIntArray.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSOADataArrayTemplate.h>
#include <vtkSmartPointer.h>
#include <vtkStringArray.h>
#include <vtkUnsignedCharArray.h>
#include <vtkObjectFactory.h>
#include <vtkXMLPolyDataWriter.h>

#include <ostream>
#include <type_traits>

namespace cellrad::exporting {
namespace {

/// A VTK array over `values` without a copy: `save` = 1, so VTK never frees or resizes the
/// buffer; the XML writer only reads it (the const_cast is for VTK's non-const signature). At 10^6
/// patches the copies were ~300 MB of the export's peak.
template <class VtkArray, class T>
vtkSmartPointer<VtkArray> view_array(const std::string& name, int components, const std::vector<T>& values) {
  static_assert(std::is_same_v<typename VtkArray::ValueType, T>, "the VTK array must hold the values' own type");
  auto v = vtkSmartPointer<VtkArray>::New();
  v->SetName(name.c_str());
  v->SetNumberOfComponents(components);
  if (!values.empty()) v->SetArray(const_cast<T*>(values.data()), static_cast<vtkIdType>(values.size()), 1);
  return v;
}

/// The three bands as one vtkSOADataArrayTemplate (one buffer per component), without a copy.
vtkSmartPointer<vtkAbstractArray> view_bands(const std::string& name, const BandSpans& b) {
  auto v = vtkSmartPointer<vtkSOADataArrayTemplate<double>>::New();
  v->SetName(name.c_str());
  v->SetNumberOfComponents(3);
  if (!b.band[0].empty())
    for (int c = 0; c < 3; ++c)
      v->SetArray(c, const_cast<double*>(b.band[static_cast<std::size_t>(c)].data()),
                  static_cast<vtkIdType>(b.band[0].size()), /*updateMaxId=*/true, /*save=*/true);
  return v;
}

vtkSmartPointer<vtkAbstractArray> make_array(const DataArray& a) {
  if (const auto* b = std::get_if<BandSpans>(&a.values)) return view_bands(a.name, *b);
  if (const auto* d = std::get_if<std::vector<double>>(&a.values)) return view_array<vtkDoubleArray>(a.name, a.components, *d);
  if (const auto* c = std::get_if<std::vector<std::uint8_t>>(&a.values))
    return view_array<vtkUnsignedCharArray>(a.name, a.components, *c);
  return view_array<vtkIntArray>(a.name, a.components, std::get<std::vector<std::int32_t>>(a.values));
}

vtkSmartPointer<vtkAbstractArray> make_array(const StringArray& s) {
  auto v = vtkSmartPointer<vtkStringArray>::New();
  v->SetName(s.name.c_str());
  v->SetNumberOfValues(static_cast<vtkIdType>(s.size()));
  for (std::size_t k = 0; k < s.size(); ++k) v->SetValue(static_cast<vtkIdType>(k), s[k]);
  return v;
}

/// Offsets and corners as VTK id arrays over the mesh's own buffers (PointId is vtkIdType);
/// vtkIdTypeArray is the type vtkCellArray::SetData uses as it is (any other is copied).
vtkSmartPointer<vtkIdTypeArray> view_ids(const std::vector<PointId>& ids) {
  static_assert(std::is_same_v<vtkIdType, PointId>, "VTK must be built with 64-bit ids (vtkIdType = long long)");
  auto v = vtkSmartPointer<vtkIdTypeArray>::New();
  if (!ids.empty()) v->SetArray(const_cast<PointId*>(ids.data()), static_cast<vtkIdType>(ids.size()), 1);
  return v;
}

Status check_arrays(const std::vector<DataArray>& arrays, std::size_t tuples, const char* what,
                    const std::filesystem::path& path) {
  for (const auto& a : arrays) {
    if (const auto* b = std::get_if<BandSpans>(&a.values))
      if (a.components != 3 || b->band[1].size() != b->band[0].size() || b->band[2].size() != b->band[0].size())
        return Error{ErrorKind::SolverFailure,
                     std::string(what) + " array '" + a.name + "' has bands of unequal length or not 3 components",
                     path.string(), 0};
    if (a.components < 1 || a.size() != tuples * static_cast<std::size_t>(a.components))
      return Error{ErrorKind::SolverFailure,
                   std::string(what) + " array '" + a.name + "' does not have components x " + what + " values",
                   path.string(), 0};
  }
  return {};
}

Status check_mesh(const PolyMesh& m, const std::filesystem::path& path) {
  auto bad = [&](const std::string& why) { return Error{ErrorKind::SolverFailure, why, path.string(), 0}; };
  if (m.points.size() % 3 != 0) return bad("point coordinates are not x, y, z triples");
  if (m.offsets.empty() || m.offsets.front() != 0 || m.offsets.back() != static_cast<PointId>(m.corners.size()))
    return bad("polygon offsets do not span the corners");
  for (std::size_t k = 1; k < m.offsets.size(); ++k)
    if (m.offsets[k] < m.offsets[k - 1]) return bad("polygon offsets decrease");
  const auto points = static_cast<PointId>(m.point_count());
  for (auto c : m.corners)
    if (c < 0 || c >= points) return bad("a polygon corner names no point");
  if (auto st = check_arrays(m.cell_arrays, m.polygon_count(), "cell", path); !st) return st;
  for (const auto& a : m.field_arrays)
    if (a.components < 1 || a.size() % static_cast<std::size_t>(a.components) != 0)
      return bad("field array '" + a.name + "' is not whole tuples");
  for (const auto* list : {&m.cell_strings, &m.field_strings})
    for (const auto& c : *list)
      for (auto k : c.index)
        if (k >= c.values.size()) return bad("string array '" + c.name + "' has an index past its table");
  for (const auto& c : m.cell_strings)
    if (c.size() != m.polygon_count()) return bad("cell string array '" + c.name + "' is not one per cell");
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
  points->SetData(view_array<vtkDoubleArray>("Points", 3, m.points));
  vtkNew<vtkCellArray> polys;
  polys->SetData(view_ids(m.offsets), view_ids(m.corners));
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
