#include <cellrad/core/tolerances.h>
#include <cellrad/partition/freeze.h>

#include <cmath>

namespace cellrad::partition {

Expected<FreezeResult> freeze(const meshing::InputScene& input, const meshing::PatchSoup& patches) {
  Grid one;
  one.box = meshing::face_bounds(input);
  return freeze(input, patches, {}, one);
}

Expected<FreezeResult> freeze(const meshing::InputScene& input, const meshing::PatchSoup& patches,
                              std::span<const std::uint32_t> patch_cell, const Grid& grid) {
  if (!patch_cell.empty() && patch_cell.size() != patches.size())
    return Error{ErrorKind::SolverFailure, "freeze: one cell per patch expected", "", 0};
  FreezeResult out;
  FrozenScene& s = out.scene;
  s.source = input.source;
  const auto bounds = meshing::face_bounds(input);
  s.origin = bounds.centre();
  s.diagonal = bounds.diagonal();
  const double min_area = tol::kDegenerateAreaRel * s.diagonal * s.diagonal;

  bool grey = true;
  for (const auto& m : input.materials)
    grey = grey && m.reflectance[0] == m.reflectance[1] && m.reflectance[1] == m.reflectance[2] &&
           m.emission[0] == m.emission[1] && m.emission[1] == m.emission[2];
  s.bands = grey ? 1 : 3;

  // Shared points, recentred once.
  const std::size_t np = patches.vertices.size();
  s.px.resize(np); s.py.resize(np); s.pz.resize(np);
  for (std::size_t k = 0; k < np; ++k) {
    const Vec3 p = patches.vertices[k] - s.origin;
    if (!is_finite(p)) return bad_input(input.source, 0, "non-finite vertex after meshing");
    s.px[k] = p.x; s.py[k] = p.y; s.pz[k] = p.z;
  }

  // Patches in cell order (counting sort, stable).
  const int cells = grid.count();
  auto cell_of = [&](std::size_t i) { return patch_cell.empty() ? 0u : patch_cell[i]; };
  std::vector<std::uint32_t> order(patches.size()), start(cells + 1, 0);
  for (std::size_t i = 0; i < patches.size(); ++i) {
    if (cell_of(i) >= static_cast<std::uint32_t>(cells))
      return Error{ErrorKind::SolverFailure, "patch assigned to a cell outside the grid", "", 0};
    ++start[cell_of(i) + 1];
  }
  for (int c = 0; c < cells; ++c) start[c + 1] += start[c];
  {
    auto next = start;
    for (std::size_t i = 0; i < patches.size(); ++i) order[next[cell_of(i)]++] = static_cast<std::uint32_t>(i);
  }
  std::vector<std::uint32_t> kept_per_cell(cells, 0);

  s.corner_offset.push_back(0);
  for (const std::uint32_t i : order) {
    const auto b = patches.offsets[i], e = patches.offsets[i + 1];
    const std::size_t n = e - b;
    auto P = [&](std::size_t k) {
      const auto id = patches.indices[b + k];
      return Vec3{s.px[id], s.py[id], s.pz[id]};
    };
    // Newell normal and area centroid (fan about the first corner).
    Vec3 N, C;
    double twice_area = 0;
    const Vec3 p0 = P(0);
    for (std::size_t k = 1; k + 1 < n; ++k) {
      const Vec3 t = cross(P(k) - p0, P(k + 1) - p0);
      N += t;
    }
    const double len = length(N);
    if (!(0.5 * len > min_area)) { ++out.stats.dropped_degenerate; continue; }
    const Vec3 nrm = N / len;
    for (std::size_t k = 1; k + 1 < n; ++k) {
      const double a = dot(cross(P(k) - p0, P(k + 1) - p0), nrm);  // signed, twice the area
      C += (p0 + P(k) + P(k + 1)) * (a / 3.0);
      twice_area += a;
    }
    C = C / twice_area;
    if (!is_finite(C) || !is_finite(nrm)) { ++out.stats.dropped_degenerate; continue; }

    const auto face = patches.source_face[i];
    const auto& mat = input.materials[input.face_material[face]];
    s.cx.push_back(C.x); s.cy.push_back(C.y); s.cz.push_back(C.z);
    s.nx.push_back(nrm.x); s.ny.push_back(nrm.y); s.nz.push_back(nrm.z);
    s.area.push_back(0.5 * len);
    for (int band = 0; band < 3; ++band) {
      s.reflectance[band].push_back(mat.reflectance[band]);
      s.emission[band].push_back(mat.emission[band]);
    }
    s.source_face.push_back(face);
    ++kept_per_cell[cell_of(i)];
    for (std::size_t k = 0; k < n; ++k) {
      const auto id = patches.indices[b + k];
      s.vx.push_back(s.px[id]); s.vy.push_back(s.py[id]); s.vz.push_back(s.pz[id]);
      s.corner_point.push_back(id);
    }
    s.corner_offset.push_back(static_cast<std::uint32_t>(s.vx.size()));
  }
  if (s.size() == 0) return bad_input(input.source, 0, "no patch survived freezing (all degenerate)");

  std::uint32_t begin = 0;
  for (int c = 0; c < cells; ++c) {
    Cell cell;
    cell.begin = begin;
    cell.end = begin + kept_per_cell[c];
    begin = cell.end;
    const auto ijk = grid.coords(c);
    cell.lo = Vec3{grid.plane(0, ijk[0]), grid.plane(1, ijk[1]), grid.plane(2, ijk[2])} - s.origin;
    cell.hi = Vec3{grid.plane(0, ijk[0] + 1), grid.plane(1, ijk[1] + 1), grid.plane(2, ijk[2] + 1)} - s.origin;
    s.cells.push_back(std::move(cell));
  }
  s.grid = grid.dims;
  return out;
}

}  // namespace cellrad::partition
