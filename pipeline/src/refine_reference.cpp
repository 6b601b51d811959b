#include <cellrad/pipeline/refine_reference.h>

#include <cellrad/solver/occluded_form_factor.h>
#include <cellrad/solver/progressive.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>

namespace cellrad::pipeline {

std::size_t ReceiverPoints::max_points() const {
  std::size_t m = 0;
  for (std::size_t j = 0; j + 1 < offset.size(); ++j) m = std::max<std::size_t>(m, offset[j + 1] - offset[j]);
  return m;
}


ReceiverPoints receiver_points(const partition::FrozenScene& s, int order) {
  // The solver's Gauss-Legendre rule (1..64 points on [-1, 1], ascending) mapped to [0, 1].
  const auto rule = solver::gauss_legendre(std::clamp(order, 1, 64));
  std::vector<double> gx, gw;
  for (std::size_t k = 0; rule && k < rule->node.size(); ++k) {
    gx.push_back((1 + rule->node[k]) / 2);
    gw.push_back(rule->weight[k] / 2);
  }
  ReceiverPoints r;
  r.offset.reserve(s.size() + 1);
  r.offset.push_back(0);
  // The collapsed (Duffy) rule on triangle (a, b, c): x = a + u (b − a) + u v (c − b), dA ∝ u.
  auto triangle = [&](const Vec3& a, const Vec3& b, const Vec3& c) {
    const double area2 = length(cross(b - a, c - a));
    for (std::size_t p = 0; p < gx.size(); ++p)
      for (std::size_t q = 0; q < gx.size(); ++q) {
        r.point.push_back(a + (b - a) * gx[p] + (c - b) * (gx[p] * gx[q]));
        r.weight.push_back(area2 * gw[p] * gw[q] * gx[p]);
      }
  };
  for (std::size_t j = 0; j < s.size(); ++j) {
    const std::size_t c0 = s.corner_offset[j], n = s.corners(j);
    const auto v = [&](std::size_t k) { return s.corner(c0 + k); };
    const std::size_t first = r.point.size();
    if (n == 4) {
      // x(u, v) bilinear on [0, 1]²; the area element |∂x/∂u × ∂x/∂v| at the Gauss points.
      for (std::size_t p = 0; p < gx.size(); ++p)
        for (std::size_t q = 0; q < gx.size(); ++q) {
          const double a = gx[p], b = gx[q];
          const Vec3 x = v(0) * ((1 - a) * (1 - b)) + v(1) * (a * (1 - b)) + v(2) * (a * b) + v(3) * ((1 - a) * b);
          const Vec3 du = (v(1) - v(0)) * (1 - b) + (v(2) - v(3)) * b;
          const Vec3 dv = (v(3) - v(0)) * (1 - a) + (v(2) - v(1)) * a;
          r.point.push_back(x);
          r.weight.push_back(length(cross(du, dv)) * gw[p] * gw[q]);
        }
    } else if (n == 3) {
      triangle(v(0), v(1), v(2));
    } else {  // a fan from the centroid: exact for the partition's convex patches (a non-star-shaped
              // polygon would count its folded triangles twice; none reaches here)
      const Vec3 c = s.centroid(j);
      for (std::size_t k = 0; k < n; ++k) triangle(c, v(k), v((k + 1) % n));
    }
    double sum = 0;
    for (std::size_t k = first; k < r.point.size(); ++k) sum += r.weight[k];
    for (std::size_t k = first; k < r.point.size(); ++k) r.weight[k] = sum > 0 ? r.weight[k] / sum : 1.0 / double(r.point.size() - first);
    r.offset.push_back(static_cast<std::uint32_t>(r.point.size()));
  }
  return r;
}

Expected<std::vector<double>> area_averaged_coupling(const partition::FrozenScene& s, int order) {
  const auto pts = receiver_points(s, order);
  const std::size_t N = s.size();
  std::vector<double> M(N * N, 0.0);
  // Pass k moves every patch's centroid to its k-th point (those with fewer keep the centroid, at
  // weight 0): the coupling of that scene is the point rule at those points, receiver by receiver.
  // (A shooter's centroid only anchors its plane and penumbra tests: any point of it does.)
  for (std::size_t k = 0; k < pts.max_points(); ++k) {
    partition::FrozenScene moved = s;
    std::vector<double> w(N, 0.0);
    for (std::size_t j = 0; j < N; ++j)
      if (pts.offset[j] + k < pts.offset[j + 1]) {
        const std::size_t p = pts.offset[j] + k;
        moved.cx[j] = pts.point[p].x;
        moved.cy[j] = pts.point[p].y;
        moved.cz[j] = pts.point[p].z;
        w[j] = pts.weight[p];
      }
    auto Mk = solver::exact_shadow_coupling(moved);
    if (!Mk) return Mk.error();
    tbb::parallel_for(std::size_t{0}, N, [&](std::size_t j) {
      if (w[j] == 0) return;
      for (std::size_t i = 0; i < N; ++i) M[j * N + i] += w[j] * (*Mk)[j * N + i];
    });
  }
  return M;
}

DenseSolution solve_dense(const partition::FrozenScene& s, const std::vector<double>& M, double tolerance,
                          int max_iterations) {
  const std::size_t N = s.size();
  DenseSolution out;
  const int bands = 3;
  std::array<std::vector<double>, 3> B = s.emission, next;
  for (int b = 0; b < bands; ++b) next[b].assign(N, 0.0), out.irradiance[b].assign(N, 0.0);
  auto gather = [&](std::size_t j, double h[3]) {
    h[0] = h[1] = h[2] = 0;
    const double* row = M.data() + j * N;
    for (std::size_t i = 0; i < N; ++i)
      if (row[i] != 0)
        for (int b = 0; b < bands; ++b) h[b] += row[i] * B[b][i];
  };
  for (out.iterations = 0; out.iterations < max_iterations;) {
    ++out.iterations;
    const double change = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, N), 0.0,
        [&](const tbb::blocked_range<std::size_t>& r, double c) {
          for (std::size_t j = r.begin(); j < r.end(); ++j) {
            double h[3];
            gather(j, h);
            for (int b = 0; b < bands; ++b) {
              next[b][j] = s.emission[b][j] + s.reflectance[b][j] * h[b];
              c = std::max(c, std::fabs(next[b][j] - B[b][j]));
            }
          }
          return c;
        },
        [](double a, double b) { return std::max(a, b); });
    double top = 0;
    for (int b = 0; b < bands; ++b) {
      std::swap(B[b], next[b]);
      for (const double x : B[b]) top = std::max(top, x);
    }
    if (change <= tolerance * top) {
      out.converged = true;
      break;
    }
  }
  tbb::parallel_for(std::size_t{0}, N, [&](std::size_t j) {
    double h[3];
    gather(j, h);
    for (int b = 0; b < bands; ++b) out.irradiance[b][j] = h[b];
  });
  out.radiosity = std::move(B);
  return out;
}

}  // namespace cellrad::pipeline
