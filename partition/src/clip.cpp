// Exact clipping against the grid planes. CGAL's exact rational type stays in this file.
#include <cellrad/core/tolerances.h>
#include <cellrad/partition/clip.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Exact_rational.h>
#include <CGAL/Polygon_2_algorithms.h>

#include <map>

namespace cellrad::partition {
namespace {

using Q = CGAL::Exact_rational;
using Epick = CGAL::Exact_predicates_inexact_constructions_kernel;

/// An exact vertex; `id` is the soup index when it is an input vertex (no rounding needed).
struct XVertex {
  std::array<Q, 3> p;
  std::uint32_t id = ~0u;
};
using XPoly = std::vector<XVertex>;

/// Sign of the piece's normal along `axis`, decided exactly: the orientation of its projection
/// onto the other two axes (cyclic order), which for a convex planar piece is the sign of n_axis.
int normal_sign(const XPoly& poly, int axis) {
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  Q twice_area = 0;
  for (std::size_t k = 0; k < poly.size(); ++k) {
    const auto& a = poly[k].p;
    const auto& b = poly[(k + 1) % poly.size()].p;
    twice_area += a[u] * b[v] - a[v] * b[u];
  }
  return CGAL::sign(twice_area);
}

bool has_area(const XPoly& poly) {
  if (poly.size() < 3) return false;
  for (int a = 0; a < 3; ++a)
    if (normal_sign(poly, a) != 0) return true;
  return false;
}

class Clipper {
 public:
  Clipper(const meshing::PolygonSoup& in, const Grid& grid, double diag)
      : in_(in), grid_(grid), min_area_(tol::kDegenerateAreaRel * diag * diag) {
    out_.pieces.vertices = in.vertices;  // input vertices keep their indices
  }

  ClipResult run() {
    std::vector<bool> face_clipped;
    for (std::size_t i = 0; i < in_.size(); ++i) {
      const auto face = in_.source_face[i];
      if (face >= face_clipped.size()) face_clipped.resize(face + 1, false);
      if (int cell = uncut_cell(i); cell >= 0) {  // fast path: no plane crosses the piece
        std::vector<std::uint32_t> ids(in_.indices.begin() + in_.offsets[i], in_.indices.begin() + in_.offsets[i + 1]);
        append(ids, cell, face);
        continue;
      }
      XPoly poly;
      for (auto k = in_.offsets[i]; k < in_.offsets[i + 1]; ++k) {
        const Vec3& p = in_.vertices[in_.indices[k]];
        poly.push_back({{Q(p.x), Q(p.y), Q(p.z)}, in_.indices[k]});
      }
      const std::size_t before = out_.pieces.size();
      split(std::move(poly), 0, {0, 0, 0}, face);
      if (out_.pieces.size() - before != 1 || cut_) face_clipped[face] = true;
      cut_ = false;
    }
    out_.stats.pieces_in = in_.size();
    out_.stats.pieces_out = out_.pieces.size();
    for (bool c : face_clipped) out_.stats.clipped_faces += c;
    return std::move(out_);
  }

 private:
  /// The cell of piece i if no grid plane cuts it, else -1. Double comparisons are exact here
  /// (input coordinates against the same plane doubles); the in-plane rule uses CGAL's exact
  /// orientation predicate, so this agrees with the exact path.
  int uncut_cell(std::size_t i) {
    std::array<int, 3> cell{0, 0, 0};
    std::size_t in_plane = 0;
    const auto b = in_.offsets[i], e = in_.offsets[i + 1];
    for (int axis = 0; axis < 3; ++axis) {
      int slab = 0;
      for (int k = 1; k < grid_.dims[axis]; ++k) {
        const double plane = grid_.plane(axis, k);
        int below = 0, above = 0;
        for (auto j = b; j < e; ++j) {
          const double x = in_.vertices[in_.indices[j]][axis];
          below += x < plane;
          above += x > plane;
        }
        if (below > 0 && above > 0) return -1;
        if (above == 0 && below == 0) {
          ++in_plane;
          const int u = (axis + 1) % 3, v = (axis + 2) % 3;
          std::vector<Epick::Point_2> pts;
          for (auto j = b; j < e; ++j) {
            const Vec3& p = in_.vertices[in_.indices[j]];
            pts.emplace_back(p[u], p[v]);
          }
          if (CGAL::orientation_2(pts.begin(), pts.end(), Epick()) == CGAL::CLOCKWISE) break;
          slab = k;
          continue;
        }
        if (above == 0) break;
        slab = k;
      }
      cell[axis] = slab;
    }
    out_.stats.in_plane_pieces += in_plane;
    return grid_.index(cell[0], cell[1], cell[2]);
  }

  /// Splits `poly` along `axis` into its slabs, then recurses on the next axis.
  void split(XPoly poly, int axis, std::array<int, 3> cell, std::uint32_t face) {
    if (axis == 3) { emit(poly, grid_.index(cell[0], cell[1], cell[2]), face); return; }
    const int n = grid_.dims[axis];
    int slab = 0;
    for (int k = 1; k < n && !poly.empty(); ++k) {
      const Q plane(grid_.plane(axis, k));
      int below = 0, above = 0;
      for (const auto& v : poly) {
        const auto c = CGAL::compare(v.p[axis], plane);
        below += c == CGAL::SMALLER;
        above += c == CGAL::LARGER;
      }
      if (above == 0 && below == 0) {
        // In the plane: the piece goes to the cell its front side faces (documented rule).
        ++out_.stats.in_plane_pieces;
        if (normal_sign(poly, axis) < 0) break;  // faces down the axis: the cell below, k-1
        slab = k;
        continue;
      }
      if (above == 0) break;        // wholly below (touching at most): stays in slab k-1
      if (below == 0) { slab = k; continue; }  // wholly above: move on
      cut_ = true;
      XPoly lo, hi;
      const std::size_t c = poly.size();
      for (std::size_t j = 0; j < c; ++j) {
        const auto& a = poly[j];
        const auto& b = poly[(j + 1) % c];
        const auto ca = CGAL::compare(a.p[axis], plane), cb = CGAL::compare(b.p[axis], plane);
        if (ca != CGAL::LARGER) lo.push_back(a);
        if (ca != CGAL::SMALLER) hi.push_back(a);
        if ((ca == CGAL::SMALLER && cb == CGAL::LARGER) || (ca == CGAL::LARGER && cb == CGAL::SMALLER)) {
          const Q t = (plane - a.p[axis]) / (b.p[axis] - a.p[axis]);
          XVertex x;
          for (int d = 0; d < 3; ++d) x.p[d] = d == axis ? plane : a.p[d] + t * (b.p[d] - a.p[d]);
          lo.push_back(x);
          hi.push_back(x);
        }
      }
      if (has_area(lo)) {
        auto sub = cell;
        sub[axis] = k - 1;
        split(std::move(lo), axis + 1, sub, face);
      }
      poly = has_area(hi) ? std::move(hi) : XPoly{};
      slab = k;
    }
    if (poly.empty()) return;
    cell[axis] = slab;
    split(std::move(poly), axis + 1, cell, face);
  }

  void emit(const XPoly& poly, int cell, std::uint32_t face) {
    std::vector<std::uint32_t> ids;
    for (const auto& v : poly) {
      if (v.id != ~0u) { ids.push_back(v.id); continue; }
      // Rounded once: equal exact points give equal doubles, hence one shared index.
      const std::array<double, 3> d{CGAL::to_double(v.p[0]), CGAL::to_double(v.p[1]), CGAL::to_double(v.p[2])};
      auto it = rounded_.find(d);
      if (it == rounded_.end()) {
        out_.pieces.vertices.push_back({d[0], d[1], d[2]});
        it = rounded_.emplace(d, static_cast<std::uint32_t>(out_.pieces.vertices.size() - 1)).first;
      }
      ids.push_back(it->second);
    }
    Vec3 N;
    const Vec3& p0 = out_.pieces.vertices[ids[0]];
    for (std::size_t k = 1; k + 1 < ids.size(); ++k)
      N += cross(out_.pieces.vertices[ids[k]] - p0, out_.pieces.vertices[ids[k + 1]] - p0);
    if (!(0.5 * length(N) > min_area_)) { ++out_.stats.dropped_slivers; return; }
    append(ids, cell, face);
  }

  void append(const std::vector<std::uint32_t>& ids, int cell, std::uint32_t face) {
    auto& s = out_.pieces;
    s.indices.insert(s.indices.end(), ids.begin(), ids.end());
    s.offsets.push_back(static_cast<std::uint32_t>(s.indices.size()));
    s.source_face.push_back(face);
    out_.cell.push_back(static_cast<std::uint32_t>(cell));
  }

  const meshing::PolygonSoup& in_;
  const Grid& grid_;
  double min_area_;
  ClipResult out_;
  bool cut_ = false;
  std::map<std::array<double, 3>, std::uint32_t> rounded_;
};

}  // namespace

ClipResult clip_to_grid(const meshing::PolygonSoup& convex, const Grid& grid, double diagonal) {
  return Clipper(convex, grid, diagonal).run();
}

}  // namespace cellrad::partition
