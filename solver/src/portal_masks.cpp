#include "portal_masks.h"

#include <tbb/parallel_for.h>

namespace cellrad::solver::detail {
namespace {
// Texel units: a point on a face's far edge maps to coordinate R exactly; clamping it this far
// inside keeps it in the last texel (and its last sub-texel) instead of one past the map.
constexpr double kFarEdgeInset = 1e-9;
}  // namespace

bool PortalMasks::open(const std::vector<FaceMap>* in, std::uint32_t l, int axis, int side, const Vec3& p) const {
  if (!in) return true;
  for (const auto& f : *in) {
    if (f.axis != axis || f.side != side) continue;
    const auto& c = ctx_.s.cells[l];
    const int R = R_, u = (axis + 1) % 3, v = (axis + 2) % 3;
    double fu = 0, fv = 0;
    if (c.hi[u] > c.lo[u]) fu = std::clamp((p[u] - c.lo[u]) / (c.hi[u] - c.lo[u]) * R, 0.0, R - kFarEdgeInset);
    if (c.hi[v] > c.lo[v]) fv = std::clamp((p[v] - c.lo[v]) / (c.hi[v] - c.lo[v]) * R, 0.0, R - kFarEdgeInset);
    const int iu = static_cast<int>(fu), iv = static_cast<int>(fv), t = iu + R * iv;
    if (!f.fine_index.empty() && f.fine_index[t] != FaceMap::kNoFine) {
      const int su = std::min(kFine - 1, static_cast<int>((fu - iu) * kFine));
      const int sv = std::min(kFine - 1, static_cast<int>((fv - iv) * kFine));
      return (f.fine_bits[f.fine_index[t]] >> (su + kFine * sv)) & 1u;
    }
    return f.bits.test(t);
  }
  return false;  // no light came in through that face
}

int PortalMasks::trace(std::uint32_t l, const ShooterGeometry& g, const std::vector<FaceMap>* in, int a, int side,
                       double fu, double fv, std::uint64_t& rays) const {
  const auto& box = ctx_.s.cells[l];
  const double off = ctx_.ray_offset;
  const int u = (a + 1) % 3, v = (a + 2) % 3;
  double c[3];
  c[a] = side > 0 ? box.hi[a] : box.lo[a];
  c[u] = box.lo[u] + (box.hi[u] - box.lo[u]) * fu / R_;
  c[v] = box.lo[v] + (box.hi[v] - box.lo[v]) * fv / R_;
  const Vec3 d = Vec3{c[0], c[1], c[2]} - g.origin;
  const double len = length(d);
  if (!(len > 0)) return -1;
  if (!in) {
    if (!(dot(d, g.normal) > 0)) return -1;  // behind the shooter
  } else {
    const SlabHit h = slab(g.origin, d, box.lo, box.hi);
    if (!open(in, l, h.in_axis, h.in_dir, g.origin + d * h.tin)) return 0;
  }  // from the shooter: l's patches that straddle its plane count where they reach out of it
  ++rays;
  // Reach a little past the face so a patch lying exactly in it is tested too.
  return ctx_.cell_rays[l].unoccluded(g.origin, d, 0.0, 1.0 + off / len) ? 1 : 0;
}

bool PortalMasks::face_map(std::uint32_t l, const ShooterGeometry& g, const std::vector<FaceMap>* in, int a,
                           int side, FaceMap& fm, SolveStats& stats) const {
  const int R = R_, T = R * R;
  fm.axis = a;
  fm.side = -side;  // as the neighbour sees it
  fm.bits = Mask(T);
  std::vector<int> open(T, 0);
  const std::size_t blocks = (T + 31) / 32;
  std::vector<std::uint64_t> rays(blocks, 0);
  tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t blk) {
    for (int t = static_cast<int>(blk * 32); t < std::min(T, static_cast<int>(blk * 32 + 32)); ++t)
      open[t] = trace(l, g, in, a, side, (t % R) + 0.5, (t / R) + 0.5, rays[blk]);
  });
  // Refine texels on an edge of the map (a neighbour disagrees) into kFine × kFine sub-texels.
  std::vector<std::uint64_t> fine(T, 0);
  std::vector<char> refine(T, 0);
  if (refine_) {
    for (int t = 0; t < T; ++t) {
      const int iu = t % R, iv = t / R;
      for (int dv = -1; dv <= 1 && !refine[t]; ++dv)
        for (int du = -1; du <= 1; ++du) {
          const int nu = iu + du, nv = iv + dv;
          if (nu < 0 || nv < 0 || nu >= R || nv >= R) continue;
          if ((open[nu + R * nv] == 1) != (open[t] == 1)) { refine[t] = 1; break; }
        }
    }
    tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t blk) {
      for (int t = static_cast<int>(blk * 32); t < std::min(T, static_cast<int>(blk * 32 + 32)); ++t) {
        if (!refine[t]) continue;
        std::uint64_t bits = 0;
        for (int sv = 0; sv < kFine; ++sv)
          for (int su = 0; su < kFine; ++su)
            if (trace(l, g, in, a, side, (t % R) + (su + 0.5) / kFine, (t / R) + (sv + 0.5) / kFine, rays[blk]) == 1)
              bits |= std::uint64_t{1} << (su + kFine * sv);
        fine[t] = bits;
      }
    });
  }
  for (auto r : rays) stats.mask_rays += r;
  bool any = false;
  for (int t = 0; t < T; ++t) {
    if (refine[t]) {
      if (fm.fine_index.empty()) fm.fine_index.assign(T, FaceMap::kNoFine);
      fm.fine_index[t] = static_cast<std::uint32_t>(fm.fine_bits.size());
      fm.fine_bits.push_back(fine[t]);
      any = any || fine[t] != 0;
    }
    if (open[t] == 1) { fm.bits.set(t); any = true; }
  }
  return any;
}

PortalMasks::Exits PortalMasks::exits(std::uint32_t l, const ShooterGeometry& g, const std::vector<FaceMap>* in,
                                      SolveStats& stats) const {
  Exits out;
  out.left_scene = !for_each_exit_face(ctx_.s, l, g.home, [&](int a, int side, std::uint32_t next) {
    FaceMap fm;
    if (face_map(l, g, in, a, side, fm, stats)) out.forward.emplace_back(next, std::move(fm));
  });
  return out;
}

}  // namespace cellrad::solver::detail
