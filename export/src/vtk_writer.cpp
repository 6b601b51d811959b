#include <cellrad/export/atomic_file.h>
#include <cellrad/export/vtk_writer.h>

#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDoubleArray.h>
#include <vtkIntArray.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataWriter.h>

#include <cmath>
#include <map>
#include <tuple>

namespace cellrad::exporting {
namespace {

vtkNew<vtkDoubleArray> rgb_array(const char* name, const std::array<std::vector<double>, 3>& v,
                                 std::size_t n) {
  vtkNew<vtkDoubleArray> a;
  a->SetName(name);
  a->SetNumberOfComponents(3);
  a->SetNumberOfTuples(static_cast<vtkIdType>(n));
  for (std::size_t i = 0; i < n; ++i)
    for (int b = 0; b < 3; ++b) a->SetTypedComponent(static_cast<vtkIdType>(i), b, v[b][i]);
  return a;
}

}  // namespace

Status write_vtp(const std::filesystem::path& path, const partition::FrozenScene& s,
                 const solver::Solution& sol) {
  const std::size_t n = s.size();
  for (int b = 0; b < 3; ++b)
    if (sol.radiosity[b].size() != n)
      return Error{ErrorKind::SolverFailure, "solution does not match the scene", path.string(), 0};
  for (int b = 0; b < 3; ++b)
    for (double x : sol.radiosity[b])
      if (!std::isfinite(x))
        return Error{ErrorKind::SolverFailure, "refusing to write a non-finite radiosity", path.string(), 0};

  // Points are shared between patches of one smooth surface only: a corner is split where the
  // normal turns (a crease) or where emitters meet non-emitters, so the smoothed point radiosity
  // never bleeds across an edge of the geometry or from a light into its surroundings.
  std::map<std::tuple<std::uint32_t, std::int64_t, std::int64_t, std::int64_t, bool>, vtkIdType> point_id;
  std::vector<vtkIdType> corner_id(s.corner_point.size());
  std::vector<std::uint32_t> point_src;
  auto q = [](double x) { return static_cast<std::int64_t>(std::llround(x * 1e6)); };  // 1e-6 rad creases
  for (std::size_t i = 0; i < n; ++i) {
    const bool emits = s.emission[0][i] > 0 || s.emission[1][i] > 0 || s.emission[2][i] > 0;
    for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) {
      const auto key = std::make_tuple(s.corner_point[c], q(s.nx[i]), q(s.ny[i]), q(s.nz[i]), emits);
      auto it = point_id.find(key);
      if (it == point_id.end()) {
        it = point_id.emplace(key, static_cast<vtkIdType>(point_src.size())).first;
        point_src.push_back(s.corner_point[c]);
      }
      corner_id[c] = it->second;
    }
  }
  vtkNew<vtkPoints> points;
  points->SetDataTypeToDouble();
  points->SetNumberOfPoints(static_cast<vtkIdType>(point_src.size()));
  for (std::size_t k = 0; k < point_src.size(); ++k) {
    const auto p = point_src[k];
    points->SetPoint(static_cast<vtkIdType>(k), s.px[p] + s.origin.x, s.py[p] + s.origin.y, s.pz[p] + s.origin.z);
  }
  vtkNew<vtkCellArray> polys;
  for (std::size_t i = 0; i < n; ++i) {
    polys->InsertNextCell(static_cast<vtkIdType>(s.corners(i)));
    for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) polys->InsertCellPoint(corner_id[c]);
  }
  vtkNew<vtkPolyData> pd;
  pd->SetPoints(points);
  pd->SetPolys(polys);

  auto* cd = pd->GetCellData();
  cd->AddArray(rgb_array("radiosity", sol.radiosity, n));
  cd->AddArray(rgb_array("emission", s.emission, n));
  cd->AddArray(rgb_array("reflectance", s.reflectance, n));
  vtkNew<vtkDoubleArray> area;
  area->SetName("area");
  vtkNew<vtkIntArray> face, cell;
  face->SetName("source_face");
  cell->SetName("subscene");
  for (std::size_t i = 0; i < n; ++i) {
    area->InsertNextValue(s.area[i]);
    face->InsertNextValue(static_cast<int>(s.source_face[i]));
  }
  cell->SetNumberOfTuples(static_cast<vtkIdType>(n));
  for (std::size_t l = 0; l < s.cells.size(); ++l)
    for (auto i = s.cells[l].begin; i < s.cells[l].end; ++i) cell->SetValue(i, static_cast<int>(l));
  cd->AddArray(area);
  cd->AddArray(face);
  cd->AddArray(cell);
  cd->SetActiveScalars("radiosity");

  // Point radiosity: area-weighted mean over the patches that use the point (smooth shading).
  std::array<std::vector<double>, 3> pr;
  std::vector<double> w(point_src.size(), 0.0);
  for (auto& v : pr) v.assign(point_src.size(), 0.0);
  for (std::size_t i = 0; i < n; ++i)
    for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) {
      const auto p = corner_id[c];
      w[p] += s.area[i];
      for (int b = 0; b < 3; ++b) pr[b][p] += s.area[i] * sol.radiosity[b][i];
    }
  for (std::size_t p = 0; p < w.size(); ++p)
    for (int b = 0; b < 3; ++b) pr[b][p] = w[p] > 0 ? pr[b][p] / w[p] : 0.0;
  pd->GetPointData()->AddArray(rgb_array("radiosity", pr, w.size()));
  pd->GetPointData()->SetActiveScalars("radiosity");

  return write_polydata(path, pd);
}

Status write_polydata(const std::filesystem::path& path, vtkPolyData* data) {
  return write_atomically(path, [&](const std::filesystem::path& tmp) -> Status {
    vtkNew<vtkXMLPolyDataWriter> writer;
    writer->SetFileName(tmp.c_str());
    writer->SetInputData(data);
    writer->SetDataModeToBinary();
    writer->SetCompressorTypeToZLib();
    if (writer->Write() != 1) return Error{ErrorKind::Io, "VTK writer failed", tmp.string(), 0};
    return {};
  });
}

}  // namespace cellrad::exporting
