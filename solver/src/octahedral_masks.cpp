#include "octahedral_masks.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace cellrad::solver::detail {

Vec3 OctahedralMap::direction(int t) const {
  const double u = ((t % R_) + 0.5) / R_ * 2 - 1, v = ((t / R_) + 0.5) / R_ * 2 - 1;
  double x = u, y = v;
  const double z = 1 - std::fabs(u) - std::fabs(v);
  if (z < 0) fold(x, y);
  return normalize(Vec3{x, y, z});
}

int OctahedralMap::texel(const Vec3& d) const {
  const double s = std::fabs(d.x) + std::fabs(d.y) + std::fabs(d.z);
  double x = d.x / s, y = d.y / s;
  if (d.z < 0) fold(x, y);
  const int i = std::clamp(static_cast<int>((x + 1) * 0.5 * R_), 0, R_ - 1);
  const int j = std::clamp(static_cast<int>((y + 1) * 0.5 * R_), 0, R_ - 1);
  return i + R_ * j;
}

void OctahedralMap::fold(double& x, double& y) {
  const double ox = x;
  x = (1 - std::fabs(y)) * (ox >= 0 ? 1 : -1);
  y = (1 - std::fabs(ox)) * (y >= 0 ? 1 : -1);
}

OctahedralMasks::Exits OctahedralMasks::trace_texels(std::uint32_t l, const ShooterGeometry& g, const Mask* open,
                                                     SolveStats& stats) const {
  const auto& s = ctx_.s;
  const auto& cell = s.cells[l];
  const double off = ctx_.ray_offset;
  const int T = map_.texels();
  std::vector<std::int64_t> next(T, -3);  // -3: not traced, -2: blocked, -1: leaves the scene, else cell
  const bool origin_cell = open == nullptr;
  tbb::parallel_for(tbb::blocked_range<int>(0, T, 64), [&](const auto& r) {
    for (int t = r.begin(); t != r.end(); ++t) {
      const Vec3 d = map_.direction(t);
      if (origin_cell ? !(dot(d, g.normal) > 0) : !open->test(t)) continue;
      const SlabHit h = slab(g.origin, d, cell.lo, cell.hi);
      if (!origin_cell && !(h.tout > h.tin)) continue;  // this texel's ray misses the cell
      // Extend by the ray offset both ways so a patch lying exactly in a cell face is seen.
      const double t0 = origin_cell ? 0.0 : std::max(0.0, h.tin - off), t1 = h.tout + off;
      if (!ctx_.cell_rays[l].unoccluded(g.origin, d, t0, t1)) { next[t] = -2; continue; }
      auto ijk = s.cell_coords(l);
      ijk[h.axis] += h.dir;
      next[t] = s.cell_at(ijk);
    }
  });
  std::map<std::uint32_t, Mask> groups;
  Exits e;
  e.open = Mask(T);
  e.closed = Mask(T);
  for (int t = 0; t < T; ++t) {
    if (next[t] == -3) continue;
    ++stats.mask_rays;
    if (next[t] == -2) { e.closed.set(t); continue; }
    e.open.set(t);
    if (next[t] == -1) { e.left_scene = true; continue; }
    groups.try_emplace(static_cast<std::uint32_t>(next[t]), T).first->second.set(t);
  }
  for (auto& [c, m] : groups) e.forward.emplace_back(c, std::move(m));
  return e;
}

OctahedralMasks::Exits OctahedralMasks::origin_exits(std::uint32_t l, const ShooterGeometry& g,
                                                     SolveStats& stats) const {
  return trace_texels(l, g, nullptr, stats);
}

std::vector<std::uint32_t> OctahedralMasks::start(const Exits& e, Wave& wave) const {
  wave.mask = e.open;
  std::vector<std::uint32_t> cells;
  for (const auto& [m, texels] : e.forward) cells.push_back(m);
  return cells;
}

OctahedralMasks::Exits OctahedralMasks::copy_exits(std::uint32_t l, const ShooterGeometry& g, const Wave& wave,
                                                   SolveStats& stats) const {
  Exits e = trace_texels(l, g, &wave.mask, stats);
  e.open = Mask{};  // only the origin's open texels start a wave
  return e;
}

CopyEnd OctahedralMasks::add(const Exits& e, Wave& wave) const {
  if (wave.closed.w.empty()) wave.closed = Mask(map_.texels());
  for (std::size_t k = 0; k < e.closed.w.size(); ++k) wave.closed.w[k] |= e.closed.w[k];
  for (const auto& [m, texels] : e.forward) {
    auto& into = wave.next.try_emplace(m, map_.texels()).first->second;
    for (std::size_t k = 0; k < texels.w.size(); ++k) into.w[k] |= texels.w[k];
  }
  if (!e.forward.empty()) return CopyEnd::Forwarded;
  return e.left_scene ? CopyEnd::LeftScene : CopyEnd::Stopped;  // Figure 3, line 24: nothing left to forward
}

std::vector<std::uint32_t> OctahedralMasks::advance(Wave& wave) const {
  // The wave is complete: fold its occlusion into the mask and send the next wave.
  if (!wave.closed.w.empty())
    for (std::size_t k = 0; k < wave.mask.w.size(); ++k) wave.mask.w[k] &= ~wave.closed.w[k];
  wave.closed = Mask{};
  std::vector<std::uint32_t> cells;
  for (const auto& [m, texels] : wave.next) cells.push_back(m);
  wave.next.clear();
  return cells;
}

}  // namespace cellrad::solver::detail
