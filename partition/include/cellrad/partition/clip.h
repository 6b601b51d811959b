#pragma once
// Exact clipping of convex pieces into the cells of a uniform grid (CGAL exact rationals inside).
#include <cellrad/meshing/mesher.h>
#include <cellrad/partition/grid.h>

namespace cellrad::partition {

struct ClipStats {
  std::size_t clipped_faces = 0;    // input faces with at least one piece cut by a cell plane
  std::size_t pieces_in = 0, pieces_out = 0;
  std::size_t in_plane_pieces = 0;  // pieces lying exactly in a cell plane (assigned by the rule)
  std::size_t dropped_slivers = 0;  // pieces whose rounded area fell below the degeneracy bound
};

struct ClipResult {
  meshing::PolygonSoup pieces;     // each piece inside exactly one cell
  std::vector<std::uint32_t> cell;  // per piece: the grid cell it lies in
  ClipStats stats;
};

/// Cuts every convex piece by the grid's interior planes. The side of each vertex against each
/// plane is decided exactly (coordinates compared as doubles, which is exact); new vertices are
/// constructed in exact rational arithmetic through all cuts and rounded to double once, so a
/// vertex shared by neighbouring pieces rounds to the same doubles and the same index.
/// A piece lying exactly in a cell plane goes to the cell its front side faces.
[[nodiscard]] ClipResult clip_to_grid(const meshing::PolygonSoup& convex, const Grid& grid, double diagonal);

}  // namespace cellrad::partition
