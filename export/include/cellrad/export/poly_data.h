#pragma once
// Polygons with named per-cell and per-point arrays, and the one VTK XML PolyData (.vtp) writer
// every command uses. Plain arrays in, so no caller sees a VTK type.
#include <cellrad/core/expected.h>

#include <cstdint>
#include <array>
#include <filesystem>
#include <span>
#include <string>
#include <variant>
#include <vector>

namespace cellrad::exporting {

/// Three per-band arrays held elsewhere (a solution's R, G, B), written as one 3-component
/// array without interleaving them into a copy first. Non-owning: the bands must outlive
/// write_polydata. The .vtp holds the same Float64 tuples as the interleaved array would.
struct BandSpans {
  std::array<std::span<const double>, 3> band;

  [[nodiscard]] std::size_t size() const { return band[0].size() + band[1].size() + band[2].size(); }
};

/// One named array: `components` values per tuple, tuples one after the other
/// (x0 y0 z0 x1 y1 z1 ... for a 3-component array), or three bands (BandSpans, `components` 3).
/// Written as Float64, Int32 or UInt8 (colours for direct display).
struct DataArray {
  std::string name;
  int components = 1;
  std::variant<std::vector<double>, std::vector<std::int32_t>, std::vector<std::uint8_t>, BandSpans> values;

  [[nodiscard]] std::size_t size() const {
    return std::visit([](const auto& v) { return v.size(); }, values);
  }
};

/// A named list of strings: field data (values for the whole file) or one string per cell.
/// With `index` empty the strings are `values`; else string k is `values[index[k]]`, so a
/// per-patch name (a material's, a group's) is a small table and one index per patch instead of
/// a string per patch. The .vtp holds the same strings either way.
struct StringArray {
  std::string name;
  std::vector<std::string> values;
  std::vector<std::uint32_t> index;

  [[nodiscard]] std::size_t size() const { return index.empty() ? values.size() : index.size(); }
  [[nodiscard]] const std::string& operator[](std::size_t k) const {
    return index.empty() ? values[k] : values[index[k]];
  }
};

/// Polygon k has the corners `corners[offsets[k] .. offsets[k+1])`, each an index into the
/// points (x, y, z per point). The first cell array and the first point array are the active
/// scalars ParaView colours by. Field arrays hold any number of tuples.
/// A point or corner index: VTK's vtkIdType when VTK is built with 64-bit ids (`long long`;
/// poly_data.cpp asserts it), so VTK reads the offsets and corners in place, without a copy or a
/// cast between distinct types.
using PointId = long long;

struct PolyMesh {
  std::vector<double> points;
  std::vector<PointId> offsets{0};
  std::vector<PointId> corners;
  std::vector<DataArray> cell_arrays, point_arrays, field_arrays;
  std::vector<StringArray> cell_strings;  // one value per polygon (ParaView colours them as categories)
  std::vector<StringArray> field_strings;

  [[nodiscard]] std::size_t point_count() const { return points.size() / 3; }
  [[nodiscard]] std::size_t polygon_count() const { return offsets.size() - 1; }
  /// Appends a polygon through the points `ids`.
  template <class Ids>
  void add_polygon(const Ids& ids) {
    for (auto id : ids) corners.push_back(static_cast<PointId>(id));
    offsets.push_back(static_cast<PointId>(corners.size()));
  }
};

/// Writes `mesh` as binary, zlib-compressed VTK XML PolyData through a temporary file renamed
/// into place (write_atomically). An inconsistent mesh (an array whose length is not components
/// times the cell or point count, a corner naming no point, a string index past its table) is an
/// Error and writes nothing. The numeric arrays, points, offsets and corners are handed to VTK
/// without a copy (VTK reads the mesh's own buffers); only the strings are copied.
[[nodiscard]] Status write_polydata(const std::filesystem::path& path, const PolyMesh& mesh);

}  // namespace cellrad::exporting
