#pragma once
// Progressive radiosity after the blocking transformation (the paper's Figure 3).
#include <cellrad/core/expected.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/progressive.h>

namespace cellrad::solver {

enum class CellVisibility {
  Masks,  // visibility masks: a cell only ever reads its own geometry (the paper's method)
  Exact,  // global ray casting in the blocked schedule: the reference for the masks
};

enum class MaskKind {
  Portal,      // per cell face crossed: R×R texels on the face, tested where rays cross it
  Octahedral,  // one R×R octahedral map of directions around the shooter, tested along each
               // texel's central ray (closest to the paper's directional masks)
  Polygon,     // per cell face crossed: the exact open region of the face as seen from the
               // shooter point (polygons: the face less the projections of the occluders met)
};

struct BlockedOptions {
  double tolerance = 1e-3;              // stop when (unshot + in flight) / emitted < this
  std::int64_t max_shots = 10'000'000;  // local shots over all cells
  int mask_res = 8;                     // R: texels per side of a mask (edges refined 8×8)
  CellVisibility visibility = CellVisibility::Masks;
  MaskKind mask_kind = MaskKind::Polygon;  // lossless up to named tolerances; portal and octahedral texels lose fine occluders
  bool mask_refine = true;              // portal masks: refine texels on a mask edge into 8×8
  double cache_mb = -1;                 // row cache budget in MiB; < 0: a quarter of physical RAM
  bool reuse_rays = true;               // in-cell rows: one ray for both directions of a pair
  Shadows shadows = Shadows::Ray;       // Exact needs visibility = Exact (global geometry): rows
                                        // and copies then take the standard solver's exact F·V
  const SolveMonitor* monitor = nullptr;  // progress calls and the stop token (nullptr: none)
};

/// Each iteration visits the cells in order. In cell l: first the queued copies from other
/// cells are shot into l's patches; then l's patch with the largest unshot power shoots into l's
/// own patches (its interaction list is built, within the cell, the first time). A shot whose
/// light leaves the cell is copied to the neighbour cells it enters, carrying a visibility mask:
/// a map of directions around the shooter that says which are still unoccluded. Polygon masks (the
/// default) keep the exact open region of the cell face the copy enters through; portal masks
/// parameterise those directions by where they cross the cell face the copy
/// enters through (a gnomonic map on that face), so the decision is taken exactly where the
/// light leaves the previous cell; octahedral masks parameterise the whole sphere once.
/// A cell receiving a copy shoots it into its patches with V = mask(direction) × its own ray test
/// from where the ray enters the cell, closes the texels its own patches block, and forwards
/// the rest; an all-zero mask is not forwarded. Copies, and the (shooter, mask) interaction
/// lists they build, live in the receiving cell: cell data stays self-contained.
/// With one cell this is exactly `solve_standard`.
[[nodiscard]] Expected<Solution> solve_blocked(const partition::FrozenScene& scene,
                                               const BlockedOptions& options = {});

}  // namespace cellrad::solver
