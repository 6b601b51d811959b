#pragma once
// Internal: portal visibility masks. A copy entering a cell carries, for each face it enters
// through, an R×R map on that face whose texel is open if the segment from the shooter to the
// texel's centre met no patch on the way (a gnomonic map of the shooter's directions, decided
// exactly where the light leaves the previous cell). Texels on an edge of the map are refined.
#include <map>
#include <utility>

#include "cell_visibility.h"

namespace cellrad::solver::detail {

/// A portal mask: R×R texels on one face of the receiving cell (axis, side: -1 lo, +1 hi face);
/// a texel is 1 if the segment from the shooter to its centre is unoccluded up to that face.
struct FaceMap {
  int axis = 0, side = -1;
  Mask bits;
  // Refinement where the map has an edge: texel t with fine_index[t] != kNoFine carries 8×8
  // sub-texel bits in fine_bits[fine_index[t]] (bit su + kFine·sv).
  static constexpr std::uint32_t kNoFine = ~0u;
  std::vector<std::uint32_t> fine_index;
  std::vector<std::uint64_t> fine_bits;
};

class PortalMasks : public FaceWaveSteps<FaceMap> {
 public:
  static constexpr int kFine = 8;  // sub-texels per side of a refined texel

  /// R = mask_res texels per side; `refine`: texels on an edge of a map split into kFine × kFine.
  PortalMasks(const CellContext& ctx, int mask_res, bool refine) : ctx_(ctx), R_(mask_res), refine_(refine) {}

  [[nodiscard]] Exits origin_exits(std::uint32_t l, const ShooterGeometry& g, SolveStats& stats) const {
    return exits(l, g, nullptr, stats);
  }
  [[nodiscard]] const RayCaster& caster(std::uint32_t l) const { return ctx_.cell_rays[l]; }
  /// A receiver's ray is traced if the mask of the face it enters through is open where it
  /// crosses it; this cell's own patches decide the rest, along the whole segment (a patch is a
  /// cell's by its centroid, so one straddling the cell plane, a door's reveal or threshold,
  /// reaches out of the box, and the ray may meet its outer part before it enters the box).
  [[nodiscard]] auto plan(std::uint32_t l, const Wave& wave) const {
    return [this, l, &box = ctx_.s.cells[l], in = &Waves::incoming(wave, l)](
               const Vec3& from, const Vec3& to, bool, Vec3& org, Vec3& dir, double& tn, double& tf) {
      const Vec3 d = from - to;  // shooter -> receiver
      const SlabHit h = slab(to, d, box.lo, box.hi);
      if (!open(in, l, h.in_axis, h.in_dir, to + d * h.tin)) return false;
      org = to;
      dir = d;
      tn = 0;
      tf = 1;
      return true;
    };
  }
  [[nodiscard]] Exits copy_exits(std::uint32_t l, const ShooterGeometry& g, const Wave& wave, SolveStats& stats) const {
    return exits(l, g, &Waves::incoming(wave, l), stats);
  }

 private:
  /// Is the way from the shooter open up to point p, where it enters cell l through the face
  /// (axis, side)? `in` are the masks the cell received; null in the shooter's own cell.
  [[nodiscard]] bool open(const std::vector<FaceMap>* in, std::uint32_t l, int axis, int side, const Vec3& p) const;
  /// The masks cell l sends on: one per face leading one cell further from the shooter's cell
  /// (an all-closed map is not sent).
  [[nodiscard]] Exits exits(std::uint32_t l, const ShooterGeometry& g, const std::vector<FaceMap>* in,
                            SolveStats& stats) const;
  /// The map on l's face (axis a, side) from the shooter's view; false if every texel is closed.
  bool face_map(std::uint32_t l, const ShooterGeometry& g, const std::vector<FaceMap>* in, int a, int side,
                FaceMap& fm, SolveStats& stats) const;
  /// Traces the point at texel coordinates (fu, fv) on l's face (a, side): 1 if the segment from
  /// the shooter to it is open where it entered l (`in`) and through l's own patches, 0 if not,
  /// -1 if it is behind the shooter (not traced). Counts its ray in `rays`.
  int trace(std::uint32_t l, const ShooterGeometry& g, const std::vector<FaceMap>* in, int a, int side, double fu,
            double fv, std::uint64_t& rays) const;

  CellContext ctx_;
  int R_;
  bool refine_;
};

static_assert(CellVisibilityStrategy<PortalMasks>);

}  // namespace cellrad::solver::detail
