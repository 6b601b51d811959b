#pragma once
// The uniform partition: the scene's bounding box cut into PX × PY × PZ equal, disjoint,
// axis-aligned cells. The planes per axis are fixed in advance (no recursive halving).
#include <cellrad/core/expected.h>
#include <cellrad/meshing/scene.h>

#include <array>
#include <cstddef>
#include <string>

namespace cellrad::partition {

struct Grid {
  std::array<int, 3> dims{1, 1, 1};
  meshing::Bounds box;  // input coordinates, m

  [[nodiscard]] int count() const { return dims[0] * dims[1] * dims[2]; }
  /// Coordinate of plane k (0..dims[axis]) along `axis`: plane 0 and dims[axis] are the box.
  /// Rounded once to double; both sides of the plane use this very value.
  [[nodiscard]] double plane(int axis, int k) const;
  [[nodiscard]] int index(int ix, int iy, int iz) const { return ix + dims[0] * (iy + dims[1] * iz); }
  [[nodiscard]] std::array<int, 3> coords(int cell) const {
    return {cell % dims[0], (cell / dims[0]) % dims[1], cell / (dims[0] * dims[1])};
  }
};

/// The factorisation of P into PX·PY·PZ whose cells are closest to cubes (smallest ratio of the
/// longest to the shortest cell side over the axes with extent; an axis without extent is never
/// split). Ties go to the lexicographically largest (PX, PY, PZ).
[[nodiscard]] Grid grid_for(const meshing::Bounds& box, int partitions);

/// `--grid PXxPYxPZ` as given.
[[nodiscard]] Expected<Grid> grid_from_string(const meshing::Bounds& box, const std::string& spec);

/// What `--partitions auto` decided and why.
struct AutoPartition {
  int partitions = 1;
  std::size_t l2_bytes = 0;          // L2 size per core, from sysconf (or the fallback)
  bool l2_from_system = false;       // false: sysconf gave nothing and 512 KiB was assumed
  std::size_t bytes_per_patch = 0;   // solver data per patch (frozen arrays + B and ΔB)
  std::size_t patches = 0;           // patch count the estimate used
  std::string reasoning;
};

/// Picks P so that one cell's solver data (patches/P × bytes_per_patch) fits in half the L2
/// (the other half is left for the shooter's polygon, the BVH nodes touched and the stack).
[[nodiscard]] AutoPartition auto_partitions(std::size_t patches, std::size_t bytes_per_patch);

}  // namespace cellrad::partition
