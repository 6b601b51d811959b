#pragma once
// Internal: octahedral visibility masks. A shot carries one R×R octahedral map of the directions
// around its shooter; a texel is open while the ray along its centre has met no patch in the
// cells passed so far (closest to the paper's directional masks).
#include <map>
#include <utility>

#include "cell_visibility.h"

namespace cellrad::solver::detail {

/// Octahedral map of the sphere of directions onto R×R texels (texel t = i + R·j).
class OctahedralMap {
 public:
  explicit OctahedralMap(int R) : R_(R) {}
  [[nodiscard]] int texels() const { return R_ * R_; }
  [[nodiscard]] Vec3 direction(int t) const;
  [[nodiscard]] int texel(const Vec3& d) const;

 private:
  static void fold(double& x, double& y);
  int R_;
};

/// Cells are reached in waves: wave d holds the cells at grid (Manhattan) distance d from the
/// shooter's cell. A straight ray from the shooter steps one cell further away at every cell face
/// it crosses, so every cell a texel's ray passes before a cell of wave d lies in an earlier wave:
/// when wave d is shot, the mask already holds all the occlusion met on the way to it.
class OctahedralMasks {
 public:
  /// What one cell does with a shooter's light: the texels it blocks, and the open ones grouped
  /// by the neighbour cell they enter next.
  struct Exits {
    Mask open;                                            // origin cell: front-hemisphere texels not blocked
    Mask closed;                                          // texels this cell blocks
    std::vector<std::pair<std::uint32_t, Mask>> forward;  // next cell -> texels entering it
    bool left_scene = false;                              // some texels left the scene here
  };
  struct Wave {
    Mask mask;                           // texels unoccluded through the waves shot so far
    Mask closed;                         // texels the current wave's cells blocked
    std::map<std::uint32_t, Mask> next;  // next wave: cell -> texels entering it
  };

  OctahedralMasks(const CellContext& ctx, int mask_res) : ctx_(ctx), map_(mask_res) {}

  [[nodiscard]] Exits origin_exits(std::uint32_t l, const ShooterGeometry& g, SolveStats& stats) const;
  [[nodiscard]] std::vector<std::uint32_t> start(const Exits& e, Wave& wave) const;
  [[nodiscard]] const RayCaster& caster(std::uint32_t l) const { return ctx_.cell_rays[l]; }
  /// The mask says whether the way from the shooter to this cell is open; this cell's own
  /// patches decide the rest, from where the ray enters the cell.
  [[nodiscard]] auto plan(std::uint32_t l, const Wave& wave) const {
    return [this, &box = ctx_.s.cells[l], &mask = wave.mask](const Vec3& from, const Vec3& to, bool, Vec3& org,
                                                            Vec3& dir, double& tn, double& tf) {
      const Vec3 d = from - to;  // shooter -> receiver
      if (!mask.test(map_.texel(d))) return false;
      const SlabHit h = slab(to, d, box.lo, box.hi);
      in_cell_segment(to, d, h, ctx_.ray_offset, org, dir, tn, tf);
      return true;
    };
  }
  [[nodiscard]] Exits copy_exits(std::uint32_t l, const ShooterGeometry& g, const Wave& wave, SolveStats& stats) const;
  [[nodiscard]] CopyEnd add(const Exits& e, Wave& wave) const;
  [[nodiscard]] std::vector<std::uint32_t> advance(Wave& wave) const;

 private:
  /// Traces the texels of `open` (or, when null, every texel of the shooter's front hemisphere)
  /// whose central ray passes through cell l: those the cell's own patches block go to
  /// e.closed, the others are grouped by the neighbour cell they enter next; a texel leaving the
  /// scene's box just ends. e.open and e.closed cover only texels passing through l.
  [[nodiscard]] Exits trace_texels(std::uint32_t l, const ShooterGeometry& g, const Mask* open, SolveStats& stats) const;

  CellContext ctx_;
  OctahedralMap map_;
};

static_assert(CellVisibilityStrategy<OctahedralMasks>);

}  // namespace cellrad::solver::detail
