#include <cellrad/partition/grid.h>

#include <cellrad/core/quote.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <unistd.h>

namespace cellrad::partition {

double Grid::plane(int axis, int k) const {
  if (k <= 0) return box.lo[axis];
  if (k >= dims[axis]) return box.hi[axis];
  return box.lo[axis] + (box.hi[axis] - box.lo[axis]) * (double(k) / dims[axis]);
}

namespace {
double aspect(const meshing::Bounds& b, const std::array<int, 3>& d) {
  double lo = INFINITY, hi = 0;
  for (int a = 0; a < 3; ++a) {
    const double e = b.hi[a] - b.lo[a];
    if (!(e > 0)) {
      if (d[a] > 1) return INFINITY;  // cannot split an axis without extent
      continue;
    }
    lo = std::min(lo, e / d[a]);
    hi = std::max(hi, e / d[a]);
  }
  return hi > 0 ? hi / lo : 1.0;
}
}  // namespace

Grid grid_for(const meshing::Bounds& box, int P) {
  Grid g;
  g.box = box;
  double best = INFINITY;
  for (int x = P; x >= 1; --x) {
    if (P % x) continue;
    for (int y = P / x; y >= 1; --y) {
      if ((P / x) % y) continue;
      const std::array<int, 3> d{x, y, P / x / y};
      const double a = aspect(box, d);
      if (a < best * (1 - 1e-12)) { best = a; g.dims = d; }
    }
  }
  return g;
}

Expected<Grid> grid_from_string(const meshing::Bounds& box, const std::string& spec) {
  Grid g;
  g.box = box;
  char x1 = 0, x2 = 0;
  std::istringstream in(spec);
  in >> g.dims[0] >> x1 >> g.dims[1] >> x2 >> g.dims[2];
  if (!in || x1 != 'x' || x2 != 'x' || !in.eof() || g.dims[0] < 1 || g.dims[1] < 1 || g.dims[2] < 1)
    return bad_input("", 0, "--grid must look like 2x2x1 (three positive integers), got " + quote(spec));
  // In 64 bits: 100000x100000x100000 overflowed int and passed, then spun until killed.
  const std::int64_t cells = std::int64_t{g.dims[0]} * g.dims[1] * g.dims[2];
  if (cells > 4096)
    return bad_input("", 0, "--grid " + quote(spec) + " makes " + std::to_string(cells) + " cells; at most 4096 (each cell is a sub-scene with its own tables)");
  for (int a = 0; a < 3; ++a)
    if (g.dims[a] > 1 && !(box.hi[a] > box.lo[a]))
      return bad_input("", 0, "--grid splits an axis along which the scene has no extent");
  return g;
}

AutoPartition auto_partitions(std::size_t patches, std::size_t bytes_per_patch) {
  AutoPartition a;
  a.patches = patches;
  a.bytes_per_patch = bytes_per_patch;
  const long l2 = ::sysconf(_SC_LEVEL2_CACHE_SIZE);
  a.l2_from_system = l2 > 0;
  // The paper's machine had 512 KiB of L2; use that when the system does not say.
  a.l2_bytes = l2 > 0 ? static_cast<std::size_t>(l2) : 512u * 1024u;
  const double budget = 0.5 * double(a.l2_bytes);
  const double need = double(patches) * double(bytes_per_patch);
  a.partitions = std::clamp(static_cast<int>(std::ceil(need / budget)), 1, 4096);
  std::ostringstream r;
  r << patches << " patches x " << bytes_per_patch << " B = " << static_cast<std::size_t>(need)
    << " B of solver data; half of L2 (" << a.l2_bytes << " B, "
    << (a.l2_from_system ? "from sysconf" : "assumed: sysconf gave nothing") << ") per cell -> P = "
    << a.partitions;
  a.reasoning = r.str();
  return a;
}

}  // namespace cellrad::partition
