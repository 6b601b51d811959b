// Closed scenes: whether the patches form an enclosure (is_enclosure), and the symmetric
// scaling of a view-factor matrix to exact closure (enforce_closure).
#include <cellrad/solver/tolerances.h>
#include <cellrad/solver/view_factor_matrix.h>

#include "cubature.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <unordered_map>

namespace cellrad::solver {

using detail::gamma_n;
using detail::mix64;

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
