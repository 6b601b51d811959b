#pragma once
// The frozen scene: every patch rounded once to double and laid out as flat structure-of-arrays,
// grouped by cell. The solver reads only this. Coordinates are recentred on the scene's
// bounding-box centre (`origin`), so floating-point geometry never works with large offsets.
#include <cellrad/core/vec3.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace cellrad::partition {

/// An axis-aligned cell of the uniform partition. Its patches are the contiguous range
/// [begin, end) of the frozen arrays, so a cell's data is self-contained and can be shipped or
/// streamed as one block.
struct Cell {
  std::uint32_t begin = 0, end = 0;
  Vec3 lo, hi;                             // cell box, recentred coordinates, m
  [[nodiscard]] std::uint32_t size() const { return end - begin; }
};

struct FrozenScene {
  std::string source;
  Vec3 origin;            // add to recentred coordinates to get input coordinates, m
  double diagonal = 0;    // scene bounding-box diagonal, m
  int bands = 3;          // 1 when every material is grey, else 3

  // Per patch (size N).
  std::vector<double> cx, cy, cz;          // area centroid, m (recentred)
  std::vector<double> nx, ny, nz;          // unit front normal
  std::vector<double> area;                // m²
  std::array<std::vector<double>, 3> reflectance;  // ρ per band
  std::array<std::vector<double>, 3> emission;     // E per band, W/m²
  std::vector<std::uint32_t> source_face;  // input face index
  std::vector<std::uint32_t> corner_offset;  // size N+1, into the corner arrays

  // Per polygon corner, counter-clockwise about the patch normal (duplicated per patch so the
  // form-factor kernel streams one patch's corners contiguously).
  std::vector<double> vx, vy, vz;
  std::vector<std::uint32_t> corner_point;  // index into the shared points below

  // Shared points (for VTK connectivity and vertex-averaged radiosity), recentred.
  std::vector<double> px, py, pz;

  std::vector<Cell> cells;          // PX·PY·PZ cells, x fastest; empty cells have empty ranges
  std::array<int, 3> grid{1, 1, 1};  // PX, PY, PZ

  [[nodiscard]] std::size_t size() const { return area.size(); }
  [[nodiscard]] Vec3 centroid(std::size_t i) const { return {cx[i], cy[i], cz[i]}; }
  [[nodiscard]] Vec3 normal(std::size_t i) const { return {nx[i], ny[i], nz[i]}; }
  [[nodiscard]] Vec3 corner(std::size_t c) const { return {vx[c], vy[c], vz[c]}; }
  [[nodiscard]] std::size_t corners(std::size_t i) const { return corner_offset[i + 1] - corner_offset[i]; }
  /// Grid coordinates (x, y, z) of cell l.
  [[nodiscard]] std::array<int, 3> cell_coords(std::uint32_t l) const {
    const int c = static_cast<int>(l);
    return {c % grid[0], (c / grid[0]) % grid[1], c / (grid[0] * grid[1])};
  }
  /// The cell at grid coordinates c, or -1 when c is outside the grid.
  [[nodiscard]] std::int64_t cell_at(const std::array<int, 3>& c) const {
    for (int a = 0; a < 3; ++a)
      if (c[a] < 0 || c[a] >= grid[a]) return -1;
    return c[0] + std::int64_t{grid[0]} * (c[1] + std::int64_t{grid[1]} * c[2]);
  }
};

}  // namespace cellrad::partition
