#pragma once
#include <cellrad/core/expected.h>
#include <cellrad/meshing/mesher.h>
#include <cellrad/meshing/scene.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/partition/grid.h>

#include <cstdint>
#include <span>

namespace cellrad::partition {

struct FreezeStats {
  std::size_t dropped_degenerate = 0;  // patches whose frozen area fell below the tolerance
};

struct FreezeResult {
  FrozenScene scene;
  FreezeStats stats;
};

/// Freezes the meshed patches into the per-cell structure-of-arrays layout: patches sorted by
/// cell (stable, so the order within a cell is the meshing order), each cell a contiguous range
/// with its box. `patch_cell[k]` is patch k's cell in `grid` (empty: all in cell 0).
/// Fails if no patch survives or a value is not finite.
[[nodiscard]] Expected<FreezeResult> freeze(const meshing::InputScene& input, const meshing::PatchSoup& patches,
                                            std::span<const std::uint32_t> patch_cell, const Grid& grid);

/// Freezes into one cell covering the scene.
[[nodiscard]] Expected<FreezeResult> freeze(const meshing::InputScene& input,
                                            const meshing::PatchSoup& patches);

}  // namespace cellrad::partition
