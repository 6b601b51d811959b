// Receiver cells and their quadrature rules, and the shooter sampling of shadowed pairs (the
// building blocks of cubature.h).
#include "cubature.h"

#include "kernel/dispatch.h"

#include <algorithm>
#include <cmath>

namespace cellrad::solver::detail {

// ---------------------------------------------------------------------------------------------
namespace {

// Gauss–Legendre on [0, 1].

struct GaussTable {
  std::array<std::vector<double>, kMaxFormFactorOrder + 1> t, w;  // nodes in (0, 1), weights sum 1
  GaussTable() {
    for (int q = 1; q <= kMaxFormFactorOrder; ++q) {
      for (int i = 0; i < q; ++i) {
        // Newton on P_q from the Tricomi estimate; converges to full precision in a few steps.
        double x = std::cos(kPi * (i + 0.75) / (q + 0.5)), dp = 1;
        for (int it = 0; it < 100; ++it) {
          double p0 = 1, p1 = x;
          for (int k = 2; k <= q; ++k) {
            const double p2 = ((2 * k - 1) * x * p1 - (k - 1) * p0) / k;
            p0 = p1;
            p1 = p2;
          }
          if (q == 1) p0 = 1;
          dp = q * (x * p1 - p0) / (x * x - 1);
          const double dx = p1 / dp;
          x -= dx;
          if (std::fabs(dx) <= 1e-17) break;
        }
        t[q].push_back((1 - x) / 2);  // x descends with i, so the nodes ascend
        w[q].push_back(1 / ((1 - x * x) * dp * dp));
      }
    }
  }
};

const GaussTable& gauss() {
  static const GaussTable table;
  return table;
}

}  // namespace

void gauss01(int q, const double*& nodes, const double*& weights) {
  nodes = gauss().t[q].data();
  weights = gauss().w[q].data();
}

// ---------------------------------------------------------------------------------------------
// The batched point kernel.

void eval_kernel(const ShooterGeom& s, const PointBatch& b, double* K, double* Kabs) {
  kernel::active().form_factors_bounded(s.view(), b.view(), K, Kabs);
}

// ---------------------------------------------------------------------------------------------
// Pair geometry.

double polygon_area(const std::vector<Vec3>& P) {
  Vec3 N;
  for (std::size_t k = 1; k + 1 < P.size(); ++k) N += cross(P[k] - P[0], P[k + 1] - P[0]);
  return 0.5 * length(N);
}

// ---------------------------------------------------------------------------------------------
// Receiver cells and rules.

double tri_area(const Vec3& a, const Vec3& b, const Vec3& c) { return 0.5 * length(cross(b - a, c - a)); }

double cell_area(const Cell& c) {
  return c.quad ? tri_area(c.c[0], c.c[1], c.c[2]) + tri_area(c.c[0], c.c[2], c.c[3]) : tri_area(c.c[0], c.c[1], c.c[2]);
}

namespace {

/// Q×Q Gauss–Legendre on the bilinear map of a planar convex quad.
void quad_rule(const Vec3* c, int Q, std::vector<Vec3>& pts, std::vector<double>& w) {
  const auto& t = gauss().t[Q];
  const auto& g = gauss().w[Q];
  for (int a = 0; a < Q; ++a)
    for (int b = 0; b < Q; ++b) {
      const double u = t[a], v = t[b];
      const Vec3 p = c[0] * ((1 - u) * (1 - v)) + c[1] * (u * (1 - v)) + c[2] * (u * v) + c[3] * ((1 - u) * v);
      const Vec3 xu = (c[1] - c[0]) * (1 - v) + (c[2] - c[3]) * v;
      const Vec3 xv = (c[3] - c[0]) * (1 - u) + (c[2] - c[1]) * u;
      pts.push_back(p);
      w.push_back(g[a] * g[b] * length(cross(xu, xv)));
    }
}

}  // namespace

/// Order Q on a cell: Q = 1 its area centroid; Q >= 2 Gauss on a quad, on the 3 kites of a triangle.
void cell_rule(const Cell& cell, int Q, std::vector<Vec3>& pts, std::vector<double>& w) {
  const Vec3* c = cell.c;
  if (Q == 1) {
    if (cell.quad) {
      const double a1 = tri_area(c[0], c[1], c[2]), a2 = tri_area(c[0], c[2], c[3]);
      const double A = a1 + a2;
      pts.push_back(A > 0 ? ((c[0] + c[1] + c[2]) * a1 + (c[0] + c[2] + c[3]) * a2) / (3 * A)
                          : (c[0] + c[1] + c[2] + c[3]) / 4.0);
      w.push_back(A);
    } else {
      pts.push_back((c[0] + c[1] + c[2]) / 3.0);
      w.push_back(tri_area(c[0], c[1], c[2]));
    }
    return;
  }
  if (cell.quad) {
    quad_rule(c, Q, pts, w);
    return;
  }
  const Vec3 g = (c[0] + c[1] + c[2]) / 3.0;
  const Vec3 m01 = (c[0] + c[1]) * 0.5, m12 = (c[1] + c[2]) * 0.5, m20 = (c[2] + c[0]) * 0.5;
  const Vec3 k0[4] = {c[0], m01, g, m20}, k1[4] = {c[1], m12, g, m01}, k2[4] = {c[2], m20, g, m12};
  quad_rule(k0, Q, pts, w);
  quad_rule(k1, Q, pts, w);
  quad_rule(k2, Q, pts, w);
}

/// The four children: a quad by its bilinear map's midlines, a triangle by its edge midpoints.
std::array<Cell, 4> children(const Cell& p) {
  std::array<Cell, 4> ch;
  const Vec3* c = p.c;
  for (auto& x : ch) { x.quad = p.quad; x.depth = p.depth + 1; }
  if (p.quad) {
    const Vec3 m01 = (c[0] + c[1]) * 0.5, m12 = (c[1] + c[2]) * 0.5, m23 = (c[2] + c[3]) * 0.5,
               m30 = (c[3] + c[0]) * 0.5, g = (c[0] + c[1] + c[2] + c[3]) * 0.25;
    ch[0].c[0] = c[0]; ch[0].c[1] = m01; ch[0].c[2] = g; ch[0].c[3] = m30;
    ch[1].c[0] = m01; ch[1].c[1] = c[1]; ch[1].c[2] = m12; ch[1].c[3] = g;
    ch[2].c[0] = g; ch[2].c[1] = m12; ch[2].c[2] = c[2]; ch[2].c[3] = m23;
    ch[3].c[0] = m30; ch[3].c[1] = g; ch[3].c[2] = m23; ch[3].c[3] = c[3];
  } else {
    const Vec3 m01 = (c[0] + c[1]) * 0.5, m12 = (c[1] + c[2]) * 0.5, m20 = (c[2] + c[0]) * 0.5;
    ch[0].c[0] = c[0]; ch[0].c[1] = m01; ch[0].c[2] = m20;
    ch[1].c[0] = m01; ch[1].c[1] = c[1]; ch[1].c[2] = m12;
    ch[2].c[0] = m20; ch[2].c[1] = m12; ch[2].c[2] = c[2];
    ch[3].c[0] = m01; ch[3].c[1] = m12; ch[3].c[2] = m20;
  }
  return ch;
}

/// The polygon as root cells: itself if a triangle or quad, else a fan of triangles.
void root_cells(const std::vector<Vec3>& P, std::vector<Cell>& out) {
  out.clear();
  if (P.size() == 4) {
    Cell c;
    c.quad = true;
    for (int k = 0; k < 4; ++k) c.c[k] = P[k];
    out.push_back(c);
    return;
  }
  for (std::size_t k = 1; k + 1 < P.size(); ++k) {
    Cell c;
    c.c[0] = P[0]; c.c[1] = P[k]; c.c[2] = P[k + 1];
    out.push_back(c);
  }
}

/// The fixed-order rule on a whole polygon (Q = 1: its area centroid, one point).
void polygon_rule(const std::vector<Vec3>& P, int Q, std::vector<Cell>& cells, std::vector<Vec3>& pts,
                  std::vector<double>& w) {
  pts.clear();
  w.clear();
  if (Q == 1 && P.size() > 4) {
    Vec3 C;
    double A = 0;
    for (std::size_t k = 1; k + 1 < P.size(); ++k) {
      const double a = tri_area(P[0], P[k], P[k + 1]);
      C += (P[0] + P[k] + P[k + 1]) * (a / 3.0);
      A += a;
    }
    pts.push_back(A > 0 ? C / A : P[0]);
    w.push_back(A);
    return;
  }
  root_cells(P, cells);
  for (const auto& c : cells) cell_rule(c, Q, pts, w);
}

// ---------------------------------------------------------------------------------------------
// Shadow sampling.

void PolygonSampler::set(const std::vector<Vec3>& poly) {
  P = poly;
  cum.assign(1, 0.0);
  for (std::size_t k = 1; k + 1 < P.size(); ++k) cum.push_back(cum.back() + tri_area(P[0], P[k], P[k + 1]));
}

Vec3 PolygonSampler::at(double u, double v) const {
  const double target = u * cum.back();
  std::size_t t = 1;
  while (t + 1 < cum.size() && cum[t] <= target) ++t;
  const double a = cum[t] - cum[t - 1];
  const double ut = a > 0 ? std::clamp((target - cum[t - 1]) / a, 0.0, 1.0) : 0.5;
  const double su = std::sqrt(ut);
  return P[0] * (1 - su) + P[t] * (su * (1 - v)) + P[t + 1] * (su * v);
}

/// S stratified points of [0,1)²: a jittered k×k grid when S = k², else a jittered Latin
/// hypercube (stratified in each coordinate).
void stratified(int S, std::uint64_t seed, std::vector<std::array<double, 2>>& out, std::vector<int>& perm) {
  out.resize(S);
  const int k = static_cast<int>(std::lround(std::sqrt(static_cast<double>(S))));
  if (k * k == S) {
    for (int s = 0; s < S; ++s) out[s] = {((s % k) + unit(seed)) / k, ((s / k) + unit(seed)) / k};
    return;
  }
  perm.resize(S);
  for (int s = 0; s < S; ++s) perm[s] = s;
  for (int s = S - 1; s > 0; --s) std::swap(perm[s], perm[static_cast<int>(unit(seed) * (s + 1)) % (s + 1)]);
  for (int s = 0; s < S; ++s) out[s] = {(s + unit(seed)) / S, (perm[s] + unit(seed)) / S};
}

}  // namespace cellrad::solver::detail
