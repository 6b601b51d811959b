// Area-to-area form factors (receiver quadrature of the point-to-polygon kernel), their adaptive
// and shadowed variants, and view-factor matrices. See area_form_factor.h for the methods.
#include <cellrad/meshing/tolerances.h>
#include <cellrad/solver/area_form_factor.h>
#include <cellrad/solver/visibility.h>

#include "coupling.h"
#include "facing.h"
#include "kernel/dispatch.h"

#include <tbb/combinable.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <numbers>
#include <optional>
#include <unordered_map>

namespace cellrad::solver {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kEps = std::numeric_limits<double>::epsilon() / 2;  // unit roundoff

/// pbrt's γ(n) = nu/(1 − nu): the relative error bound of n rounded operations.
constexpr double gamma_n(double n) { return n * kEps / (1 - n * kEps); }

// ---------------------------------------------------------------------------------------------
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

// ---------------------------------------------------------------------------------------------
// The vectorised kernel: F from points p (normals n) to a polygon in front of all their tangent
// planes, -1/(2π) Σ_k γ_k n·ĉ_k with c_k = (v_k − p) × e_k, e_k = v_{k+1} − v_k.

/// Corners of a shooter polygon, absolute (recentred) coordinates, as the kernel reads them.
struct ShooterGeom {
  std::vector<double> vx, vy, vz;
  std::size_t m = 0;
  void set(const Vec3* P, std::size_t n) {
    m = n;
    vx.resize(n); vy.resize(n); vz.resize(n);
    for (std::size_t k = 0; k < n; ++k) { vx[k] = P[k].x; vy[k] = P[k].y; vz[k] = P[k].z; }
  }
  [[nodiscard]] PolygonView view() const { return {vx.data(), vy.data(), vz.data(), m}; }
};

/// Receiver points with their normals, structure of arrays.
struct PointBatch {
  std::vector<double> x, y, z, nx, ny, nz;
  void clear() { x.clear(); y.clear(); z.clear(); nx.clear(); ny.clear(); nz.clear(); }
  void push(const Vec3& p, const Vec3& n) {
    x.push_back(p.x); y.push_back(p.y); z.push_back(p.z);
    nx.push_back(n.x); ny.push_back(n.y); nz.push_back(n.z);
  }
  [[nodiscard]] std::size_t size() const { return x.size(); }
  [[nodiscard]] PointsView view(std::size_t first = 0, std::size_t count = ~std::size_t{0}) const {
    count = std::min(count, size() - first);
    return {x.data() + first, y.data() + first, z.data() + first, nx.data() + first, ny.data() + first,
            nz.data() + first, count};
  }
};

/// K and Σ|terms| of the point kernel (kernel/point_kernel.h) at every point of the batch.
void eval_kernel(const ShooterGeom& s, const PointBatch& b, double* K, double* Kabs) {
  kernel::active().form_factors_bounded(s.view(), b.view(), K, Kabs);
}

/// Rounding bound of one kernel value from Σ|terms|/(2π): each term is ~12 rounded operations
/// deep (atan polynomial included), the sum m more.
double kernel_rounding(double kabs, std::size_t m) { return gamma_n(16.0 + 2.0 * static_cast<double>(m)) * kabs; }

// ---------------------------------------------------------------------------------------------
// Pair geometry.

/// Clip a convex polygon to the closed front half-space n·x >= d, corners within eps of the plane
/// counting as on it (kept, never moved). Returns 0: nothing strictly in front; 1: unclipped
/// (out = the polygon); 2: clipped.
int clip_front(const Vec3* P, std::size_t n, const Vec3& nrm, double d, double eps, std::vector<Vec3>& out,
               std::vector<double>& sd, double& sd_min) {
  out.clear();
  sd.resize(n);
  bool front = false, back = false;
  sd_min = 1e300;
  for (std::size_t k = 0; k < n; ++k) {
    sd[k] = dot(nrm, P[k]) - d;
    sd_min = std::min(sd_min, sd[k]);
    front = front || sd[k] > eps;
    back = back || sd[k] < -eps;
  }
  if (!front) return 0;
  if (!back) {
    out.assign(P, P + n);
    return 1;
  }
  auto cls = [&](std::size_t k) { return sd[k] > eps ? 1 : (sd[k] < -eps ? -1 : 0); };
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t kp = k == 0 ? n - 1 : k - 1;
    const int cp = cls(kp), cc = cls(k);
    if (cp * cc < 0) {
      const double t = sd[kp] / (sd[kp] - sd[k]);
      out.push_back(P[kp] + (P[k] - P[kp]) * t);
    }
    if (cc >= 0) out.push_back(P[k]);
  }
  return 2;
}

double polygon_area(const std::vector<Vec3>& P) {
  Vec3 N;
  for (std::size_t k = 1; k + 1 < P.size(); ++k) N += cross(P[k] - P[0], P[k + 1] - P[0]);
  return 0.5 * length(N);
}

// ---------------------------------------------------------------------------------------------
// Receiver cells and rules.

struct Cell {
  Vec3 c[4];
  bool quad = false;
  int depth = 0;
};

double tri_area(const Vec3& a, const Vec3& b, const Vec3& c) { return 0.5 * length(cross(b - a, c - a)); }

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

std::size_t rule_size(const Cell& cell, int Q) { return Q == 1 ? 1 : (cell.quad ? 1 : 3) * Q * Q; }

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
// Deterministic jitter: splitmix64 of the two patch ids, the receiver point and the sample.

std::uint64_t mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
double unit(std::uint64_t& state) {
  state = mix64(state);
  return static_cast<double>(state >> 11) * 0x1.0p-53;
}

/// Area-uniform points on a convex polygon (fan triangles chosen by the first coordinate).
struct PolygonSampler {
  std::vector<Vec3> P;
  std::vector<double> cum;  // cumulative fan-triangle areas
  void set(const std::vector<Vec3>& poly) {
    P = poly;
    cum.assign(1, 0.0);
    for (std::size_t k = 1; k + 1 < P.size(); ++k) cum.push_back(cum.back() + tri_area(P[0], P[k], P[k + 1]));
  }
  [[nodiscard]] Vec3 at(double u, double v) const {
    const double target = u * cum.back();
    std::size_t t = 1;
    while (t + 1 < cum.size() && cum[t] <= target) ++t;
    const double a = cum[t] - cum[t - 1];
    const double ut = a > 0 ? std::clamp((target - cum[t - 1]) / a, 0.0, 1.0) : 0.5;
    const double su = std::sqrt(ut);
    return P[0] * (1 - su) + P[t] * (su * (1 - v)) + P[t + 1] * (su * v);
  }
};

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

// ---------------------------------------------------------------------------------------------
// One pair.

struct Scratch {
  std::vector<Vec3> R, S, tmp, tmpS;
  std::vector<double> sd;
  ShooterGeom shooter;
  PointBatch batch;
  std::vector<double> K, Kabs, w, V;
  std::vector<Vec3> pts;
  std::vector<Cell> cells, roots;
  std::vector<std::size_t> owner;
  struct Leaf {
    Cell cell;
    double coarse = 0, fine = 0, err = 0, round = 0;
    double child[4] = {0, 0, 0, 0};
  };
  std::vector<Leaf> heap, done;
  std::vector<std::array<Vec3, 2>> near_edges;  // shooter edges off the receiver's plane
  PolygonSampler sampler;
  std::vector<std::array<double, 2>> strata;
  std::vector<int> perm;
};

/// Σ_q w_q K(x_q) over each cell's rule: values[c] and rounding bounds round[c].
void eval_cells(Scratch& s, const std::vector<Cell>& cells, int Q, const Vec3& n, std::vector<double>& values,
                std::vector<double>& round, std::uint64_t& evals) {
  s.batch.clear();
  s.w.clear();
  s.pts.clear();
  s.owner.clear();
  for (std::size_t c = 0; c < cells.size(); ++c) {
    const std::size_t before = s.pts.size();
    cell_rule(cells[c], Q, s.pts, s.w);
    for (std::size_t q = before; q < s.pts.size(); ++q) s.owner.push_back(c);
  }
  for (const auto& p : s.pts) s.batch.push(p, n);
  const std::size_t M = s.batch.size();
  s.K.resize(M);
  s.Kabs.resize(M);
  eval_kernel(s.shooter, s.batch, s.K.data(), s.Kabs.data());
  evals += M;
  values.assign(cells.size(), 0.0);
  round.assign(cells.size(), 0.0);
  for (std::size_t q = 0; q < M; ++q) {
    values[s.owner[q]] += s.w[q] * s.K[q];
    round[s.owner[q]] += s.w[q] * kernel_rounding(s.Kabs[q], s.shooter.m);
  }
}

/// The unoccluded fraction V of the point kernel K at receiver point x: S rays to stratified,
/// area-uniform points z_s of the (clipped) shooter estimate the blocked part
///   B(x) = (1/π) ∫_S cos θ_x cos θ_z / r² (1 − vis) dA ≈ (A_S / (π S)) Σ_s k_s (1 − vis_s),
/// an unbiased estimate that is exactly 0 when every ray is open, and V = 1 − B/K. Sets `var` to
/// the variance of that estimate of B (sample variance; the whole B² for S = 1).
double unoccluded_fraction(Scratch& s, const Vec3& x, const Vec3& nr, const Vec3& ns, double K, int S,
                           std::uint64_t seed, const PairVisibility& vis, std::uint64_t& rays, double& var) {
  stratified(S, seed, s.strata, s.perm);
  const double scale = s.sampler.cum.back() / kPi;
  double sum = 0, sum2 = 0;
  const Vec3 from = x + nr * vis.ray_offset_m;
  for (int k = 0; k < S; ++k) {
    const Vec3 z = s.sampler.at(s.strata[k][0], s.strata[k][1]);
    const bool open = vis.rays->unoccluded(from, z + ns * vis.ray_offset_m);
    ++rays;
    if (open) continue;
    const Vec3 d = z - x;
    const double r2 = dot(d, d);
    const double g = r2 > 0 ? scale * std::max(0.0, dot(nr, d)) * std::max(0.0, -dot(ns, d)) / (r2 * r2) : 0.0;
    sum += g;
    sum2 += g * g;
  }
  const double B = sum / S;
  var = S > 1 ? std::max(0.0, sum2 / S - B * B) / (S - 1) : B * B;
  return K > 0 ? std::clamp(1 - B / K, 0.0, 1.0) : 1.0;
}

double cell_area(const Cell& c) {
  return c.quad ? tri_area(c.c[0], c.c[1], c.c[2]) + tri_area(c.c[0], c.c[2], c.c[3]) : tri_area(c.c[0], c.c[1], c.c[2]);
}

double segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 d = b - a;
  const double L2 = dot(d, d);
  const double t = L2 > 0 ? std::clamp(dot(p - a, d) / L2, 0.0, 1.0) : 0.0;
  return length(p - (a + d * t));
}

/// A cell's disagreement between levels measures its error only when the kernel is smooth on it:
/// no shooter edge (off the receiver's plane) within tol::kAreaFFAdmissibleRadii cell radii of
/// its centre. Edges in the receiver's plane (a shared edge) leave the kernel smooth up to them.
bool admissible(const Cell& c, const std::vector<std::array<Vec3, 2>>& edges) {
  const int n = c.quad ? 4 : 3;
  Vec3 m;
  for (int k = 0; k < n; ++k) m += c.c[k];
  m = m / n;
  double r = 0;
  for (int k = 0; k < n; ++k) r = std::max(r, length(c.c[k] - m));
  for (const auto& e : edges)
    if (segment_distance(m, e[0], e[1]) < tol::kAreaFFAdmissibleRadii * r) return false;
  return true;
}

/// A leaf's error bound: its level disagreement where that is trustworthy, else also its area
/// (the kernel lies in [0, 1], so neither rule nor truth can be further apart than that).
double leaf_error(const Scratch::Leaf& L, const std::vector<std::array<Vec3, 2>>& edges) {
  const double d = std::fabs(L.fine - L.coarse);
  return admissible(L.cell, edges) ? d : std::max(d, cell_area(L.cell));
}

PairFormFactor integrate_pair(const PatchRef& R, const PatchRef& S, const FormFactorOptions& o, double eps,
                              const PairVisibility& vis, Scratch& s) {
  PairFormFactor out;
  out.method.order = o.order;
  const bool adaptive = o.tolerance > 0;
  if (!adaptive) out.error_estimate = std::numeric_limits<double>::quiet_NaN();
  else out.error_estimate = 0;
  if (R.polygon.count < 3 || S.polygon.count < 3 || !(R.area > 0)) return out;
  const Vec3 nr = R.normal, ns = S.normal;
  // Each patch clipped to the other's closed front half-space: the receiver's points behind the
  // shooter see its back (0), the shooter's part behind the receiver is below its horizon.
  s.tmpS.resize(S.polygon.count);
  for (std::size_t k = 0; k < S.polygon.count; ++k) s.tmpS[k] = {S.polygon.x[k], S.polygon.y[k], S.polygon.z[k]};
  s.tmp.resize(R.polygon.count);
  for (std::size_t k = 0; k < R.polygon.count; ++k) s.tmp[k] = {R.polygon.x[k], R.polygon.y[k], R.polygon.z[k]};
  const double dS = dot(ns, s.tmpS[0]), dR = dot(nr, s.tmp[0]);
  double smin = 0, rmin = 0;
  const int cs = clip_front(s.tmpS.data(), s.tmpS.size(), nr, dR, eps, s.S, s.sd, smin);
  if (cs == 0) return out;
  const int cr = clip_front(s.tmp.data(), s.tmp.size(), ns, dS, eps, s.R, s.sd, rmin);
  if (cr == 0) return out;
  // Touching (or cut by each other's planes): the kernel has corner singularities on the receiver
  // where the shooter meets its plane, and the first level's disagreement is not yet a reliable
  // error measure there, so adaptive mode starts one level down.
  const bool touching = smin <= eps && rmin <= eps;
  out.method.clipped = cs == 2 || cr == 2;
  if (s.S.size() < 3 || s.R.size() < 3) return out;
  if (out.method.clipped && (polygon_area(s.S) <= 0 || polygon_area(s.R) <= 0)) return out;
  s.shooter.set(s.S.data(), s.S.size());
  s.near_edges.clear();
  for (std::size_t k = 0; k < s.S.size(); ++k) {
    const Vec3& a = s.S[k];
    const Vec3& b = s.S[k + 1 == s.S.size() ? 0 : k + 1];
    if (std::fabs(dot(nr, a) - dR) <= eps && std::fabs(dot(nr, b) - dR) <= eps) continue;
    s.near_edges.push_back({a, b});
  }

  const bool shadow = vis.rays != nullptr && o.vis_samples > 0;
  out.method.shadowed = shadow;
  if (shadow) s.sampler.set(s.S);
  const std::uint64_t pair_seed = mix64((static_cast<std::uint64_t>(R.id) << 32) ^ S.id);
  double vis_var = 0;  // variance of the shadowed integral from visibility sampling

  // Shadowed value of a set of rule points with weights w (the kernel values in s.K).
  auto shadowed_sum = [&](std::size_t first_point_index) {
    double sum = 0;
    for (std::size_t q = 0; q < s.batch.size(); ++q) {
      if (!(s.K[q] > 0)) continue;
      double var = 0;
      const Vec3 x{s.batch.x[q], s.batch.y[q], s.batch.z[q]};
      const double V = unoccluded_fraction(s, x, nr, ns, s.K[q], o.vis_samples,
                                           pair_seed ^ mix64(first_point_index + q), vis, out.method.rays, var);
      sum += s.w[q] * s.K[q] * V;
      vis_var += s.w[q] * s.w[q] * var;
    }
    return sum;
  };

  if (!adaptive) {
    // Fixed order; a shadowed pair gets at least S receiver points.
    int Q = o.order;
    if (shadow) {
      const int qs = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(o.vis_samples)) - 1e-9));
      Q = std::min(kMaxFormFactorOrder, std::max(Q, qs));
    }
    out.method.order = Q;
    polygon_rule(s.R, Q, s.cells, s.pts, s.w);
    s.batch.clear();
    for (const auto& p : s.pts) s.batch.push(p, nr);
    s.K.resize(s.batch.size());
    s.Kabs.resize(s.batch.size());
    eval_kernel(s.shooter, s.batch, s.K.data(), s.Kabs.data());
    out.method.evaluations = s.batch.size();
    double sum = 0;
    if (shadow) sum = shadowed_sum(0);
    else
      for (std::size_t q = 0; q < s.batch.size(); ++q) sum += s.w[q] * s.K[q];
    out.F = std::min(1.0, sum / R.area);
    return out;
  }

  // Adaptive: global refinement of the cell whose own rule and its children's disagree most.
  const int Q = o.order;
  std::uint64_t evals = 0;
  root_cells(s.R, s.roots);
  if (touching) {
    s.cells = s.roots;
    s.roots.clear();
    for (const auto& r : s.cells)
      for (const auto& c : children(r)) s.roots.push_back(c);
  }
  s.heap.clear();
  s.done.clear();
  std::vector<double> vals, rnds;
  {
    s.cells.clear();
    for (const auto& r : s.roots) {
      s.cells.push_back(r);
      for (const auto& c : children(r)) s.cells.push_back(c);
    }
    eval_cells(s, s.cells, Q, nr, vals, rnds, evals);
    for (std::size_t r = 0; r < s.roots.size(); ++r) {
      Scratch::Leaf L;
      L.cell = s.roots[r];
      L.coarse = vals[5 * r];
      for (int c = 0; c < 4; ++c) { L.child[c] = vals[5 * r + 1 + c]; L.fine += L.child[c]; L.round += rnds[5 * r + 1 + c]; }
      L.err = leaf_error(L, s.near_edges);
      s.heap.push_back(L);
    }
  }
  auto by_err = [](const Scratch::Leaf& a, const Scratch::Leaf& b) { return a.err < b.err; };
  std::make_heap(s.heap.begin(), s.heap.end(), by_err);
  auto totals = [&](double& I, double& E) {
    detail::CompensatedSum si, se;
    for (const auto& L : s.heap) { si.add(L.fine); se.add(L.err); }
    for (const auto& L : s.done) { si.add(L.fine); se.add(L.err); }
    I = si.value();
    E = se.value();
  };
  double I = 0, E = 0;
  totals(I, E);
  // Running compensated sums of the leaves' values and disagreements, re-added exactly before
  // the loop may stop.
  detail::CompensatedSum runI, runE;
  runI.add(I);
  runE.add(E);
  int depth = s.roots[0].depth + 1;
  const double floor_int = tol::kAreaFFAbsFloor * R.area;
  const long long step_cost = static_cast<long long>(16 * rule_size(s.roots[0], Q));
  bool converged = true;
  while (true) {
    I = runI.value();
    E = runE.value();
    if (E <= std::max(o.tolerance * std::fabs(I), floor_int)) {
      totals(I, E);
      if (E <= std::max(o.tolerance * std::fabs(I), floor_int)) break;
      runI = {};
      runE = {};
      runI.add(I);
      runE.add(E);
    }
    if (s.heap.empty() || static_cast<long long>(evals) + step_cost > o.max_evaluations) { converged = false; break; }
    std::pop_heap(s.heap.begin(), s.heap.end(), by_err);
    const Scratch::Leaf L = s.heap.back();
    s.heap.pop_back();
    if (L.cell.depth + 1 >= o.max_depth) {  // cannot split further: its error stays in the total
      s.done.push_back(L);
      continue;
    }
    const auto ch = children(L.cell);
    s.cells.clear();
    for (const auto& c : ch)
      for (const auto& g : children(c)) s.cells.push_back(g);
    eval_cells(s, s.cells, Q, nr, vals, rnds, evals);
    runI.add(-L.fine);
    runE.add(-L.err);
    for (int c = 0; c < 4; ++c) {
      Scratch::Leaf N;
      N.cell = ch[c];
      N.coarse = L.child[c];
      for (int g = 0; g < 4; ++g) { N.child[g] = vals[4 * c + g]; N.fine += N.child[g]; N.round += rnds[4 * c + g]; }
      N.err = leaf_error(N, s.near_edges);
      runI.add(N.fine);
      runE.add(N.err);
      s.heap.push_back(N);
      std::push_heap(s.heap.begin(), s.heap.end(), by_err);
    }
    depth = std::max(depth, ch[0].depth + 1);
  }
  totals(I, E);
  double round = 0;
  for (const auto& L : s.heap) round += L.round;
  for (const auto& L : s.done) round += L.round;
  out.method.depth = depth;
  out.method.converged = converged;
  out.method.evaluations = evals;

  double value = I;
  if (shadow) {
    // Visibility at every leaf's fine points (the leaves the unshadowed kernel chose).
    value = 0;
    std::size_t index = 0;
    for (const auto* list : {&s.heap, &s.done})
      for (const auto& L : *list) {
        s.cells.clear();
        for (const auto& c : children(L.cell)) s.cells.push_back(c);
        s.batch.clear();
        s.w.clear();
        s.pts.clear();
        for (const auto& c : s.cells) cell_rule(c, Q, s.pts, s.w);
        for (const auto& p : s.pts) s.batch.push(p, nr);
        s.K.resize(s.batch.size());
        s.Kabs.resize(s.batch.size());
        eval_kernel(s.shooter, s.batch, s.K.data(), s.Kabs.data());
        out.method.evaluations += s.batch.size();
        value += shadowed_sum(index);
        index += s.batch.size();
      }
  }
  // Rounding: each kernel value's (`round`), each leaf's sum of 4 rules (compensated across
  // leaves), and the visibility sampling's twice standard error.
  const double sum_rounding = gamma_n(4.0 * static_cast<double>(rule_size(s.roots[0], Q)) + 8) * std::fabs(value);
  const double err = E + round + sum_rounding + (shadow ? 2 * std::sqrt(vis_var) : 0.0);
  out.F = std::min(1.0, value / R.area);
  out.error_estimate = err / R.area;
  return out;
}

double plane_eps(const FormFactorOptions& o, const PatchRef& a, const PatchRef& b) {
  double L = o.length_scale_m;
  if (!(L > 0)) {
    Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
    for (const PatchRef* p : {&a, &b})
      for (std::size_t k = 0; k < p->polygon.count; ++k) {
        lo = {std::min(lo.x, p->polygon.x[k]), std::min(lo.y, p->polygon.y[k]), std::min(lo.z, p->polygon.z[k])};
        hi = {std::max(hi.x, p->polygon.x[k]), std::max(hi.y, p->polygon.y[k]), std::max(hi.z, p->polygon.z[k])};
      }
    L = length(hi - lo);
  }
  return tol::kPlaneSideRel * L;
}

}  // namespace

PairFormFactor area_form_factor(const PatchRef& receiver, const PatchRef& shooter, const FormFactorOptions& options,
                                const PairVisibility& vis) {
  Scratch s;
  FormFactorOptions o = options;
  o.order = std::clamp(o.order, 1, kMaxFormFactorOrder);
  return integrate_pair(receiver, shooter, o, plane_eps(o, receiver, shooter), vis, s);
}

QuadratureRule receiver_rule(const PolygonView& polygon, int order) {
  QuadratureRule r;
  std::vector<Vec3> P(polygon.count);
  for (std::size_t k = 0; k < polygon.count; ++k) P[k] = {polygon.x[k], polygon.y[k], polygon.z[k]};
  if (P.size() < 3) return r;
  std::vector<Cell> cells;
  polygon_rule(P, std::clamp(order, 1, kMaxFormFactorOrder), cells, r.points, r.weights);
  return r;
}

double point_to_polygon_unclipped(const Vec3& p, const Vec3& n, const PolygonView& polygon) {
  if (polygon.count < 3) return 0.0;
  std::vector<Vec3> P(polygon.count);
  for (std::size_t k = 0; k < polygon.count; ++k) P[k] = {polygon.x[k], polygon.y[k], polygon.z[k]};
  ShooterGeom g;
  g.set(P.data(), P.size());
  PointBatch b;
  b.push(p, n);
  double K = 0, A = 0;
  eval_kernel(g, b, &K, &A);
  return K;
}

// ---------------------------------------------------------------------------------------------
// Matrices.

namespace {

// Above this many possible occluders the per-pair culling (O(candidates) per pair) costs more
// than it saves; every facing pair is then sampled. A performance threshold, not a tolerance.
constexpr std::size_t kMaxCulledOccluders = 256;

struct Box {
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  void add(const Vec3& p) {
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  [[nodiscard]] bool overlaps(const Box& o, double eps) const {
    return lo.x <= o.hi.x + eps && o.lo.x <= hi.x + eps && lo.y <= o.hi.y + eps && o.lo.y <= hi.y + eps &&
           lo.z <= o.hi.z + eps && o.lo.z <= hi.z + eps;
  }
};

struct LocalStats {
  std::uint64_t facing = 0, clipped = 0, shadowed = 0, rays = 0, evals = 0, not_converged = 0;
  int max_depth = 0;
  std::vector<std::uint64_t> depth_hist;
  void depth(int d, std::uint64_t count = 1) {
    if (static_cast<std::size_t>(d) >= depth_hist.size()) depth_hist.resize(d + 1, 0);
    depth_hist[d] += count;
    max_depth = std::max(max_depth, d);
  }
};

/// Per-thread working memory of the matrix.
struct ShooterScratch {
  Scratch pair;
  std::vector<std::uint8_t> cls;
  std::vector<std::uint32_t> clean;  // receivers taking the batched fixed-order path
  std::vector<double> K, Kabs;
  std::vector<Vec3> corners;
  ShooterGeom geom;
};

}  // namespace

Expected<ViewFactorMatrix> view_factor_matrix(const partition::FrozenScene& scene,
                                              std::span<const std::uint32_t> row_of_patch, std::size_t rows,
                                              const ViewFactorOptions& options, ViewFactorMatrix* reuse) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t N = scene.size();
  FormFactorOptions o = options.pair;
  if (o.order < 1 || o.order > kMaxFormFactorOrder)
    return bad_input("", 0, "--ff-order must be in [1, " + std::to_string(kMaxFormFactorOrder) + "]");
  if (!(o.tolerance >= 0) || o.vis_samples < 0) return bad_input("", 0, "--ff-tol and --vis-samples must be >= 0");
  if (row_of_patch.size() != N) return Error{ErrorKind::SolverFailure, "row map does not match the scene", "", 0};
  for (auto r : row_of_patch)
    if (r >= rows) return Error{ErrorKind::SolverFailure, "row index out of range", "", 0};
  if (!(o.length_scale_m > 0)) o.length_scale_m = scene.diagonal;
  const double eps = tol::kPlaneSideRel * o.length_scale_m;
  const bool adaptive = o.tolerance > 0;

  ViewFactorMatrix m;
  if (reuse) {  // keep the big buffers (and their faulted-in pages)
    m.exchange = std::move(reuse->exchange);
    m.error = std::move(reuse->error);
  }
  m.rows = rows;
  m.area.assign(rows, 0.0);
  for (std::size_t p = 0; p < N; ++p) m.area[row_of_patch[p]] += scene.area[p];
  // Left uninitialised here: each column's task zeroes its own column, so the pages of a large
  // matrix are first touched in parallel.
  m.exchange.resize(rows * rows);
  if (adaptive) m.error.resize(rows * rows);
  else m.error.clear();
  if (options.pair_methods) {
    m.order.assign(rows * rows, 0);
    m.depth.assign(rows * rows, 0);
    m.rays.assign(rows * rows, 0);
  } else {
    m.order.clear();
    m.depth.clear();
    m.rays.clear();
  }
  std::vector<std::vector<std::uint32_t>> patches_of_row(rows);
  for (std::size_t p = 0; p < N; ++p) patches_of_row[row_of_patch[p]].push_back(static_cast<std::uint32_t>(p));

  std::vector<double> plane_d(N), radius(N);
  std::vector<Box> box(N);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, N, 256), [&](const auto& rg) {
    for (std::size_t p = rg.begin(); p != rg.end(); ++p) {
      const Vec3 c = scene.centroid(p);
      plane_d[p] = dot(scene.normal(p), c);
      double r2 = 0;
      for (auto k = scene.corner_offset[p]; k < scene.corner_offset[p + 1]; ++k) {
        box[p].add(scene.corner(k));
        r2 = std::max(r2, dot(scene.corner(k) - c, scene.corner(k) - c));
      }
      radius[p] = std::sqrt(r2) * (1 + 1e-12);  // rounded up: a bound, not an estimate
    }
  });
  const detail::PatchPlanes planes{scene.cx.data(), scene.cy.data(), scene.cz.data(), scene.nx.data(),
                                   scene.ny.data(), scene.nz.data(), plane_d.data(), radius.data(), N};

  // Fixed order: every receiver's rule once (weights in m²), reused for all its unclipped pairs.
  std::vector<std::uint32_t> rule_offset(N + 1, 0);
  PointBatch rules;
  std::vector<double> rule_w;
  if (!adaptive) {
    std::vector<Vec3> P, pts;
    std::vector<double> w;
    std::vector<Cell> cells;
    for (std::size_t p = 0; p < N; ++p) {
      P.clear();
      for (auto c = scene.corner_offset[p]; c < scene.corner_offset[p + 1]; ++c) P.push_back(scene.corner(c));
      polygon_rule(P, o.order, cells, pts, w);
      for (const auto& q : pts) rules.push(q, scene.normal(p));
      rule_w.insert(rule_w.end(), w.begin(), w.end());
      rule_offset[p + 1] = static_cast<std::uint32_t>(rules.size());
    }
  }

  // Adaptive: every triangle or quad receiver's first level (its rule and its four children's)
  // once, so far pairs, which the first level settles, go through the batched kernel too.
  std::vector<std::uint32_t> first_offset;  // 5 cells per patch: first_offset[5p + c] .. [5p + c + 1]
  PointBatch first;
  std::vector<double> first_w;
  if (adaptive) {
    first_offset.assign(5 * N + 1, 0);
    std::vector<Vec3> pts;
    std::vector<double> w;
    for (std::size_t p = 0; p < N; ++p) {
      const auto nc = scene.corners(p);
      for (int c = 0; c < 5; ++c) {
        if (nc == 3 || nc == 4) {
          Cell root;
          root.quad = nc == 4;
          for (std::size_t k = 0; k < nc; ++k) root.c[k] = scene.corner(scene.corner_offset[p] + k);
          const Cell cell = c == 0 ? root : children(root)[c - 1];
          pts.clear();
          w.clear();
          cell_rule(cell, o.order, pts, w);
          for (const auto& q : pts) first.push(q, scene.normal(p));
          first_w.insert(first_w.end(), w.begin(), w.end());
        }
        first_offset[5 * p + c + 1] = static_cast<std::uint32_t>(first.size());
      }
    }
  }

  // Possible occluders: patches with some scene point strictly behind their plane. A segment
  // between two points on or in front of a patch's plane cannot cross the patch.
  std::vector<std::uint32_t> occluders;
  {
    Box all;
    for (std::size_t k = 0; k < scene.px.size(); ++k) all.add({scene.px[k], scene.py[k], scene.pz[k]});
    std::vector<std::uint8_t> behind(N, 0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, N, 64), [&](const auto& rg) {
      for (std::size_t p = rg.begin(); p != rg.end(); ++p) {
        const Vec3 n = scene.normal(p);
        // The box's lowest corner along n bounds every point from below.
        const Vec3 low{n.x >= 0 ? all.lo.x : all.hi.x, n.y >= 0 ? all.lo.y : all.hi.y, n.z >= 0 ? all.lo.z : all.hi.z};
        if (dot(n, low) - plane_d[p] >= -eps) continue;
        for (std::size_t k = 0; k < scene.px.size(); ++k)
          if (n.x * scene.px[k] + n.y * scene.py[k] + n.z * scene.pz[k] - plane_d[p] < -eps) { behind[p] = 1; break; }
      }
    });
    for (std::size_t p = 0; p < N; ++p)
      if (behind[p]) occluders.push_back(static_cast<std::uint32_t>(p));
  }
  m.stats.possible_occluders = occluders.size();
  const bool sample_vis = o.vis_samples > 0 && !occluders.empty();
  const bool cull = occluders.size() <= kMaxCulledOccluders;
  m.stats.occluders_culled_per_pair = cull;
  std::optional<RayCaster> caster;
  if (sample_vis) {
    auto rc = RayCaster::build(scene);
    if (!rc) return rc.error();
    caster.emplace(std::move(rc.value()));
  }
  const PairVisibility vis{caster ? &*caster : nullptr, tol::kRayOffsetRel * scene.diagonal};

  // Could patch k block a segment from receiver j to shooter i? (see `occluders`)
  auto may_block = [&](std::size_t k, std::size_t j, std::size_t i, const Box& pair_box) {
    if (k == i || k == j || !box[k].overlaps(pair_box, eps)) return false;
    const Vec3 ni = scene.normal(i), nj = scene.normal(j), nk = scene.normal(k);
    bool front_i = false, front_j = false;
    for (auto c = scene.corner_offset[k]; c < scene.corner_offset[k + 1]; ++c) {
      front_i = front_i || dot(ni, scene.corner(c)) - plane_d[i] > eps;
      front_j = front_j || dot(nj, scene.corner(c)) - plane_d[j] > eps;
    }
    if (!front_i || !front_j) return false;
    for (std::size_t p : {i, j})
      for (auto c = scene.corner_offset[p]; c < scene.corner_offset[p + 1]; ++c)
        if (dot(nk, scene.corner(c)) - plane_d[k] < -eps) return true;
    return false;
  };
  // Corner-exact facing test for an undecided pair: 0 not facing, 1 clean, 2 one cuts the other.
  auto exact_class = [&](std::size_t j, std::size_t i) {
    const Vec3 ni = scene.normal(i), nj = scene.normal(j);
    double rmin = 1e300, rmax = -1e300, smin = 1e300, smax = -1e300;
    for (auto c = scene.corner_offset[j]; c < scene.corner_offset[j + 1]; ++c) {
      const double v = dot(ni, scene.corner(c)) - plane_d[i];
      rmin = std::min(rmin, v);
      rmax = std::max(rmax, v);
    }
    for (auto c = scene.corner_offset[i]; c < scene.corner_offset[i + 1]; ++c) {
      const double v = dot(nj, scene.corner(c)) - plane_d[j];
      smin = std::min(smin, v);
      smax = std::max(smax, v);
    }
    if (!(rmax > eps) || !(smax > eps)) return 0;
    return rmin >= -eps && smin >= -eps ? 1 : 2;
  };

  tbb::enumerable_thread_specific<ShooterScratch> scratch;
  tbb::combinable<LocalStats> stats;
  auto patch_ref = [&](std::size_t p) {
    const auto b = scene.corner_offset[p];
    return PatchRef{{scene.vx.data() + b, scene.vy.data() + b, scene.vz.data() + b, scene.corners(p)},
                    scene.normal(p), scene.area[p], static_cast<std::uint32_t>(p)};
  };

  // One pair through integrate_pair, added into the column.
  auto add_pair = [&](std::size_t j, const PairFormFactor& r, bool shadow, double* acc, double* eacc,
                      std::uint8_t* ord, std::uint8_t* dep, std::uint32_t* ray, LocalStats& st) {
    const auto I = row_of_patch[j];
    acc[I] += scene.area[j] * r.F;
    if (eacc) eacc[I] += scene.area[j] * r.error_estimate;
    st.clipped += r.method.clipped;
    st.shadowed += shadow;
    st.rays += r.method.rays;
    st.evals += r.method.evaluations;
    st.not_converged += !r.method.converged;
    st.depth(r.method.depth);
    if (ord) {
      ord[I] = std::max(ord[I], static_cast<std::uint8_t>(r.method.order));
      dep[I] = std::max(dep[I], static_cast<std::uint8_t>(r.method.depth));
      ray[I] += static_cast<std::uint32_t>(std::min<std::uint64_t>(r.method.rays, 0xffffffffu));
    }
  };
  auto pair_path = [&](std::size_t j, std::size_t i, bool shadow, double* acc, double* eacc, std::uint8_t* ord,
                       std::uint8_t* dep, std::uint32_t* ray, ShooterScratch& ss, LocalStats& st) {
    const auto r = integrate_pair(patch_ref(j), patch_ref(i), o, eps, shadow ? vis : PairVisibility{}, ss.pair);
    add_pair(j, r, shadow, acc, eacc, ord, dep, ray, st);
  };
  // integrate_pair's own decisions for a clean pair, on the same planes (through corner 0): no
  // clipping either way, and not touching (which starts one level down).
  auto first_level_candidate = [&](std::size_t j, std::size_t i) {
    const Vec3 nr = scene.normal(j), ns = scene.normal(i);
    const double dR = dot(nr, scene.corner(scene.corner_offset[j])), dS = dot(ns, scene.corner(scene.corner_offset[i]));
    double smin = 1e300, rmin = 1e300;
    for (auto c = scene.corner_offset[i]; c < scene.corner_offset[i + 1]; ++c) smin = std::min(smin, dot(nr, scene.corner(c)) - dR);
    for (auto c = scene.corner_offset[j]; c < scene.corner_offset[j + 1]; ++c) rmin = std::min(rmin, dot(ns, scene.corner(c)) - dS);
    if (smin < -eps || rmin < -eps) return false;  // clipped
    return !(smin <= eps && rmin <= eps);          // touching
  };
  // Adaptive, batched: the first level of every candidate receiver; a pair it settles gets exactly
  // integrate_pair's result (same cells, same sums), the others go through integrate_pair.
  auto first_level = [&](std::size_t i, double* acc, double* eacc, std::uint8_t* ord, std::uint8_t* dep,
                         std::uint32_t* ray, ShooterScratch& ss, LocalStats& st) {
    std::size_t M = 0;
    for (auto j : ss.clean) M += first_offset[5 * j + 5] - first_offset[5 * j];
    ss.K.resize(M);
    ss.Kabs.resize(M);
    std::size_t q = 0;
    for (std::size_t a = 0; a < ss.clean.size();) {
      std::size_t b = a + 1;
      while (b < ss.clean.size() && ss.clean[b] == ss.clean[b - 1] + 1) ++b;
      const auto k0 = first_offset[5 * ss.clean[a]], k1 = first_offset[5 * (ss.clean[b - 1] + 1)];
      kernel::active().form_factors_bounded(ss.geom.view(), first.view(k0, k1 - k0), ss.K.data() + q, ss.Kabs.data() + q);
      q += k1 - k0;
      a = b;
    }
    q = 0;
    const auto m = static_cast<std::size_t>(scene.corners(i));
    for (auto j : ss.clean) {
      double v[5] = {0, 0, 0, 0, 0}, rnd[5] = {0, 0, 0, 0, 0};
      for (int c = 0; c < 5; ++c)
        for (auto k = first_offset[5 * j + c]; k < first_offset[5 * j + c + 1]; ++k, ++q) {
          v[c] += first_w[k] * ss.K[q];
          rnd[c] += first_w[k] * kernel_rounding(ss.Kabs[q], m);
        }
      Scratch::Leaf L;
      const auto nc = scene.corners(j);
      L.cell.quad = nc == 4;
      for (std::size_t k = 0; k < nc; ++k) L.cell.c[k] = scene.corner(scene.corner_offset[j] + k);
      L.coarse = v[0];
      for (int c = 0; c < 4; ++c) { L.child[c] = v[1 + c]; L.fine += L.child[c]; L.round += rnd[1 + c]; }
      // The shooter's edges off the receiver's plane, as integrate_pair lists them.
      auto& edges = ss.pair.near_edges;
      edges.clear();
      const Vec3 nr = scene.normal(j);
      const double dR = dot(nr, scene.corner(scene.corner_offset[j]));
      for (std::size_t k = 0; k < m; ++k) {
        const Vec3 a = scene.corner(scene.corner_offset[i] + k);
        const Vec3 b = scene.corner(scene.corner_offset[i] + (k + 1 == m ? 0 : k + 1));
        if (std::fabs(dot(nr, a) - dR) <= eps && std::fabs(dot(nr, b) - dR) <= eps) continue;
        edges.push_back({a, b});
      }
      L.err = leaf_error(L, edges);
      const double A = scene.area[j];
      if (!(L.err <= std::max(o.tolerance * std::fabs(L.fine), tol::kAreaFFAbsFloor * A))) {
        pair_path(j, i, false, acc, eacc, ord, dep, ray, ss, st);
        continue;
      }
      const double sum_rounding = gamma_n(4.0 * static_cast<double>(rule_size(L.cell, o.order)) + 8) * std::fabs(L.fine);
      PairFormFactor r;
      r.F = std::min(1.0, L.fine / A);
      r.error_estimate = (L.err + L.round + sum_rounding) / A;
      r.method.order = o.order;
      r.method.depth = 1;
      r.method.evaluations = first_offset[5 * j + 5] - first_offset[5 * j];
      add_pair(j, r, false, acc, eacc, ord, dep, ray, st);
    }
  };

  // Adds A_j·F_{j→i} for every receiver j into acc[row(j)] (and A_j·err into eacc); the order of
  // the additions depends on the geometry only.
  auto shoot = [&](std::size_t i, double* acc, double* eacc, std::uint8_t* ord, std::uint8_t* dep,
                   std::uint32_t* ray) {
    auto& ss = scratch.local();
    auto& st = stats.local();
    ss.cls.resize(N);
    detail::classify_patch_pairs(planes, i, eps, ss.cls.data());
    ss.corners.clear();
    for (auto c = scene.corner_offset[i]; c < scene.corner_offset[i + 1]; ++c) ss.corners.push_back(scene.corner(c));
    ss.geom.set(ss.corners.data(), ss.corners.size());
    ss.clean.clear();
    std::uint64_t facing = 0;
    for (std::size_t j = 0; j < N; ++j) {
      int c = ss.cls[j];
      if (c == detail::kPairZero) continue;
      if (c == detail::kPairExact) {
        c = exact_class(j, i);
        if (c == 0) continue;
      }
      ++facing;
      bool shadow = false;
      if (sample_vis) {
        if (!cull) shadow = true;
        else {
          Box pb = box[i];
          pb.add(box[j].lo);
          pb.add(box[j].hi);
          for (auto k : occluders)
            if (may_block(k, j, i, pb)) { shadow = true; break; }
        }
      }
      if (!adaptive && c == detail::kPairClean && !shadow) {
        ss.clean.push_back(static_cast<std::uint32_t>(j));
        continue;
      }
      if (adaptive && c == detail::kPairClean && !shadow && first_offset[5 * j + 5] > first_offset[5 * j] &&
          first_level_candidate(j, i)) {
        ss.clean.push_back(static_cast<std::uint32_t>(j));
        continue;
      }
      pair_path(j, i, shadow, acc, eacc, ord, dep, ray, ss, st);
    }
    st.facing += facing;
    if (ss.clean.empty()) return;
    if (adaptive) {
      first_level(i, acc, eacc, ord, dep, ray, ss, st);
      return;
    }

    // The batched fixed-order path: the clean receivers' rule points against the shooter, run by
    // run of consecutive receivers straight from the rule arrays (no copies).
    std::size_t M = 0;
    for (auto j : ss.clean) M += rule_offset[j + 1] - rule_offset[j];
    ss.K.resize(M);
    ss.Kabs.resize(M);
    std::size_t q = 0;
    for (std::size_t a = 0; a < ss.clean.size();) {
      std::size_t b = a + 1;
      while (b < ss.clean.size() && ss.clean[b] == ss.clean[b - 1] + 1) ++b;
      const auto k0 = rule_offset[ss.clean[a]], k1 = rule_offset[ss.clean[b - 1] + 1];
      kernel::active().form_factors_bounded(ss.geom.view(), rules.view(k0, k1 - k0), ss.K.data() + q, ss.Kabs.data() + q);
      q += k1 - k0;
      a = b;
    }
    st.evals += M;
    st.depth(0, ss.clean.size());
    // Σ_q w_q K_q per receiver in rule order, then / A_j: the sum integrate_pair forms.
    q = 0;
    for (auto j : ss.clean) {
      double sum = 0;
      for (auto k = rule_offset[j]; k < rule_offset[j + 1]; ++k, ++q) sum += rule_w[k] * ss.K[q];
      const auto I = row_of_patch[j];
      acc[I] += scene.area[j] * std::min(1.0, sum / scene.area[j]);
      if (ord) ord[I] = std::max(ord[I], static_cast<std::uint8_t>(o.order));
    }
  };

  // Column J = the patches of row J as shooters. Each column is written by one task in a fixed
  // order: identical for any thread count. A row of several patches runs its shooters in
  // parallel into partial columns summed in patch order.
  constexpr std::size_t kChunk = 32;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows, 1), [&](const auto& range) {
    for (std::size_t J = range.begin(); J != range.end(); ++J) {
      const auto& shooters = patches_of_row[J];
      double* col = &m.exchange[J * rows];
      double* ecol = adaptive ? &m.error[J * rows] : nullptr;
      std::fill(col, col + rows, 0.0);
      if (ecol) std::fill(ecol, ecol + rows, 0.0);
      std::uint8_t* ocol = options.pair_methods ? &m.order[J * rows] : nullptr;
      std::uint8_t* dcol = options.pair_methods ? &m.depth[J * rows] : nullptr;
      std::uint32_t* rcol = options.pair_methods ? &m.rays[J * rows] : nullptr;
      if (shooters.size() == 1) {
        shoot(shooters[0], col, ecol, ocol, dcol, rcol);
        continue;
      }
      for (std::size_t c0 = 0; c0 < shooters.size(); c0 += kChunk) {
        const std::size_t c1 = std::min(shooters.size(), c0 + kChunk), n = c1 - c0;
        std::vector<double> part(n * rows, 0.0), epart(ecol ? n * rows : 0, 0.0);
        std::vector<std::uint8_t> opart(ocol ? n * rows : 0, 0), dpart(ocol ? n * rows : 0, 0);
        std::vector<std::uint32_t> rpart(ocol ? n * rows : 0, 0);
        tbb::parallel_for(std::size_t{0}, n, [&](std::size_t t) {
          shoot(shooters[c0 + t], &part[t * rows], ecol ? &epart[t * rows] : nullptr,
                ocol ? &opart[t * rows] : nullptr, ocol ? &dpart[t * rows] : nullptr, ocol ? &rpart[t * rows] : nullptr);
        });
        for (std::size_t t = 0; t < n; ++t) {
          for (std::size_t I = 0; I < rows; ++I) col[I] += part[t * rows + I];
          if (ecol)
            for (std::size_t I = 0; I < rows; ++I) ecol[I] += epart[t * rows + I];
          if (ocol)
            for (std::size_t I = 0; I < rows; ++I) {
              ocol[I] = std::max(ocol[I], opart[t * rows + I]);
              dcol[I] = std::max(dcol[I], dpart[t * rows + I]);
              rcol[I] += rpart[t * rows + I];
            }
        }
      }
    }
  });

  auto& S = m.stats;
  S.patch_pairs = N > 0 ? static_cast<std::uint64_t>(N) * (N - 1) : 0;
  stats.combine_each([&](const LocalStats& l) {
    S.facing_pairs += l.facing;
    S.clipped_pairs += l.clipped;
    S.shadowed_pairs += l.shadowed;
    S.rays += l.rays;
    S.evaluations += l.evals;
    S.not_converged_pairs += l.not_converged;
    S.max_depth = std::max(S.max_depth, l.max_depth);
    if (S.depth_histogram.size() < l.depth_hist.size()) S.depth_histogram.resize(l.depth_hist.size(), 0);
    for (std::size_t d = 0; d < l.depth_hist.size(); ++d) S.depth_histogram[d] += l.depth_hist[d];
  });
  S.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

// ---------------------------------------------------------------------------------------------
// Enclosures and closure.

bool is_enclosure(const partition::FrozenScene& s) {
  // Weld points by exact coordinates (faces need not share vertex indices).
  struct Key {
    double x, y, z;
    bool operator==(const Key&) const = default;
  };
  struct Hash {
    std::size_t operator()(const Key& k) const {
      std::uint64_t a, b, c;
      std::memcpy(&a, &k.x, 8); std::memcpy(&b, &k.y, 8); std::memcpy(&c, &k.z, 8);
      return mix64(a ^ mix64(b ^ mix64(c)));
    }
  };
  std::unordered_map<Key, std::uint32_t, Hash> weld;
  std::vector<Vec3> pts;
  std::vector<std::uint32_t> id(s.vx.size());
  for (std::size_t c = 0; c < s.vx.size(); ++c) {
    const Key k{s.vx[c] == 0 ? 0.0 : s.vx[c], s.vy[c] == 0 ? 0.0 : s.vy[c], s.vz[c] == 0 ? 0.0 : s.vz[c]};
    auto [it, fresh] = weld.try_emplace(k, static_cast<std::uint32_t>(pts.size()));
    if (fresh) pts.push_back(s.corner(c));
    id[c] = it->second;
  }
  // Directed edges: +1 for a→b, −1 for the same edge seen as b→a. Closed: every edge cancels.
  std::unordered_map<std::uint64_t, int> edges;
  auto key = [](std::uint32_t a, std::uint32_t b) { return (static_cast<std::uint64_t>(a) << 32) | b; };
  double volume = 0;
  for (std::size_t p = 0; p < s.size(); ++p) {
    for (auto c = s.corner_offset[p]; c < s.corner_offset[p + 1]; ++c) {
      const auto n = c + 1 == s.corner_offset[p + 1] ? s.corner_offset[p] : c + 1;
      const std::uint32_t a = id[c], b = id[n];
      if (a == b) continue;
      if (a < b) ++edges[key(a, b)];
      else --edges[key(b, a)];
    }
    volume += s.area[p] * dot(s.normal(p), s.centroid(p)) / 3;
  }
  std::vector<std::pair<std::uint32_t, std::uint32_t>> open;  // directed, one per unmatched count
  for (const auto& [k, cnt] : edges) {
    const auto a = static_cast<std::uint32_t>(k >> 32), b = static_cast<std::uint32_t>(k & 0xffffffffu);
    for (int r = 0; r < std::abs(cnt); ++r) open.emplace_back(cnt > 0 ? a : b, cnt > 0 ? b : a);
  }
  if (!open.empty()) {
    // T-junctions: split every unmatched edge at the unmatched edges' end points lying on it,
    // then match the pieces again.
    if (open.size() > 20000) return false;
    std::sort(open.begin(), open.end());
    std::vector<std::uint32_t> ends;
    for (const auto& [a, b] : open) { ends.push_back(a); ends.push_back(b); }
    std::sort(ends.begin(), ends.end());
    ends.erase(std::unique(ends.begin(), ends.end()), ends.end());
    const double eps = tol::kPlaneSideRel * s.diagonal;
    std::unordered_map<std::uint64_t, int> pieces;
    std::vector<std::pair<double, std::uint32_t>> on;
    for (const auto& [a, b] : open) {
      const Vec3 A = pts[a], B = pts[b], D = B - A;
      const double L2 = dot(D, D);
      on.clear();
      on.emplace_back(0.0, a);
      on.emplace_back(1.0, b);
      for (auto v : ends) {
        if (v == a || v == b) continue;
        const double t = dot(pts[v] - A, D) / L2;
        if (!(t > 0 && t < 1)) continue;
        if (length(pts[v] - (A + D * t)) <= eps) on.emplace_back(t, v);
      }
      std::sort(on.begin(), on.end());
      for (std::size_t k = 0; k + 1 < on.size(); ++k) {
        const auto u = on[k].second, w = on[k + 1].second;
        if (u < w) ++pieces[key(u, w)];
        else --pieces[key(w, u)];
      }
    }
    for (const auto& [k, cnt] : pieces)
      if (cnt != 0) return false;
  }
  return volume < 0;
}

ClosureAdjustment enforce_closure(ViewFactorMatrix& m) {
  ClosureAdjustment out;
  const std::size_t n = m.rows;
  auto G = [&](std::size_t I, std::size_t J) -> double& { return m.exchange[J * n + I]; };
  auto row_error = [&]() {
    std::vector<double> rs(n, 0.0);
    for (std::size_t J = 0; J < n; ++J)
      for (std::size_t I = 0; I < n; ++I) rs[I] += m.exchange[J * n + I];
    double e = 0;
    for (std::size_t I = 0; I < n; ++I)
      if (m.area[I] > 0) e = std::max(e, std::fabs(rs[I] / m.area[I] - 1));
    return e;
  };
  out.row_sum_error_before = row_error();
  const MatrixBuffer before = m.exchange;
  // Symmetrise: G ← (G + Gᵀ)/2 (exact reciprocity), then D·G·D with x_I (G x)_I = A_I.
  for (std::size_t J = 0; J < n; ++J)
    for (std::size_t I = J + 1; I < n; ++I) {
      const double s = 0.5 * (G(I, J) + G(J, I));
      G(I, J) = s;
      G(J, I) = s;
    }
  std::vector<double> x(n, 1.0), y(n);
  // Row sums of n terms are only as good as their rounding, γ(n); past that, or once an
  // iteration no longer halves the worst row, further scaling only chases rounding.
  const double target = std::max(tol::kClosureRowSumTol, gamma_n(static_cast<double>(n)));
  double last = std::numeric_limits<double>::infinity();
  for (out.iterations = 0; out.iterations < 1000; ++out.iterations) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 64), [&](const auto& r) {
      for (std::size_t J = r.begin(); J != r.end(); ++J) {  // (G x)_J = column J · x (G symmetric)
        double acc = 0;
        const double* col = &m.exchange[J * n];
        for (std::size_t I = 0; I < n; ++I) acc += col[I] * x[I];
        y[J] = acc;
      }
    });
    double worst = 0;
    for (std::size_t I = 0; I < n; ++I)
      if (m.area[I] > 0 && y[I] > 0) worst = std::max(worst, std::fabs(x[I] * y[I] / m.area[I] - 1));
    if (worst <= target) { out.converged = true; break; }
    if (out.iterations >= 3 && worst > 0.5 * last) { out.converged = worst <= 1e3 * target; break; }
    last = worst;
    for (std::size_t I = 0; I < n; ++I)
      if (m.area[I] > 0 && y[I] > 0) x[I] = std::sqrt(x[I] * m.area[I] / y[I]);
  }
  for (std::size_t J = 0; J < n; ++J)
    for (std::size_t I = 0; I < n; ++I) {
      G(I, J) *= x[I] * x[J];
      if (m.area[I] > 0)
        out.max_abs_change = std::max(out.max_abs_change, std::fabs(G(I, J) - before[J * n + I]) / m.area[I]);
    }
  out.row_sum_error_after = row_error();
  return out;
}

}  // namespace cellrad::solver
