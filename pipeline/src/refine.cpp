#include <cellrad/pipeline/refine.h>

#include <cellrad/core/compensated_sum.h>
#include <cellrad/pipeline/tolerances.h>
#include <cellrad/solver/form_factor.h>
#include <cellrad/solver/tolerances.h>
#include <cellrad/solver/visibility.h>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <numbers>
#include <numeric>
#include <unordered_map>

namespace cellrad::pipeline {
namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double band_mean(const std::array<std::vector<double>, 3>& v, std::size_t i) { return (v[0][i] + v[1][i] + v[2][i]) / 3.0; }

/// A_i (1 − ρ_i) per band, averaged: what one W/m² of irradiance on patch i adds to its group's
/// absorbed power (the face table's absorbed_W, band mean, for a grey irradiance).
double absorbing_area(const partition::FrozenScene& s, std::size_t i) {
  return s.area[i] * (3.0 - s.reflectance[0][i] - s.reflectance[1][i] - s.reflectance[2][i]) / 3.0;
}

solver::PolygonView polygon(const partition::FrozenScene& s, std::size_t i) {
  const auto c = s.corner_offset[i];
  return {s.vx.data() + c, s.vy.data() + c, s.vz.data() + c, s.corners(i)};
}

/// Per group: absorbed power under `sol` (band mean), W.
std::vector<double> group_absorbed(const partition::FrozenScene& s, const solver::Solution& sol,
                                   const std::vector<std::uint32_t>& group, std::size_t groups) {
  std::vector<CompensatedSum> acc(groups);
  for (std::size_t i = 0; i < s.size(); ++i) {
    double a = 0;
    for (int b = 0; b < 3; ++b) a += s.area[i] * (1.0 - s.reflectance[b][i]) * sol.irradiance[b][i];
    acc[group[i]].add(a / 3.0);
  }
  std::vector<double> out(groups);
  for (std::size_t g = 0; g < groups; ++g) out[g] = acc[g].value();
  return out;
}

std::size_t group_count(const std::vector<std::uint32_t>& group) {
  std::uint32_t n = 0;
  for (const auto g : group) n = std::max(n, g + 1);
  return n;
}

}  // namespace

Expected<Variation> irradiance_variation(const meshing::InputScene& input, const partition::FrozenScene& s,
                                         const solver::Solution& sol, const VariationOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t n = s.size();
  Variation v;
  v.centre.assign(n, 0.0);
  v.spread.assign(n, 0.0);
  v.vis_power.assign(n, 0.0);
  v.shadow.assign(n, 0);
  v.group.resize(n);
  for (std::size_t i = 0; i < n; ++i) v.group[i] = input.face_group[s.source_face[i]];
  if (sol.radiosity[0].size() != n) return Error{ErrorKind::SolverFailure, "refine: the solution is not of this scene", "", 0};

  // The strongest shooters by radiosity power (ties: lower id).
  std::vector<double> Bm(n), power(n);
  for (std::size_t i = 0; i < n; ++i) {
    Bm[i] = band_mean(sol.radiosity, i);
    power[i] = Bm[i] * s.area[i];
  }
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  const std::size_t k = std::min<std::size_t>(n, static_cast<std::size_t>(std::max(0, opt.shooters)));
  std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(k), order.end(),
                    [&](std::uint32_t a, std::uint32_t b) { return power[a] > power[b] || (power[a] == power[b] && a < b); });
  order.resize(k);
  while (!order.empty() && !(power[order.back()] > 0)) order.pop_back();
  v.shooters = order.size();
  if (order.empty()) {
    v.seconds = seconds_since(t0);
    return v;
  }
  auto rays = solver::RayCaster::build(s);
  if (!rays) return rays.error();
  const double offset = cellrad::tol::kRayOffsetRel * s.diagonal;
  std::atomic<std::uint64_t> ray_count{0};

  // Per receiver, every ray it needs is gathered first and cast in one batch (Embree's packets;
  // the same answers as one call per ray), then consumed in the same order as they were made.
  struct Pair {
    std::uint32_t shooter;
    std::uint32_t ray;  // its first ray in the batch
  };
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 64), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<Vec3> pts, from, to;
    std::vector<double> px, py, pz, pnx, pny, pnz;  // the samples as the vector kernel takes them
    std::vector<double> F, H;  // F: the pairs' factors, np per pair
    std::vector<Pair> pairs;
    std::vector<std::uint8_t> V;
    std::uint64_t cast = 0;
    std::unique_ptr<bool[]> hit;
    std::size_t hit_size = 0;
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const Vec3 c = s.centroid(i), ni = s.normal(i);
      const std::size_t m = s.corners(i);
      pts.assign(1, c);
      for (std::size_t q = 0; q < m; ++q) {
        const Vec3 corner = s.corner(s.corner_offset[i] + q);
        pts.push_back(corner + (c - corner) * tol::kCornerInset);
      }
      const std::size_t np = pts.size();
      px.resize(np), py.resize(np), pz.resize(np);
      for (std::size_t q = 0; q < np; ++q) px[q] = pts[q].x, py[q] = pts[q].y, pz[q] = pts[q].z;
      pnx.assign(np, ni.x), pny.assign(np, ni.y), pnz.assign(np, ni.z);
      H.assign(np, 0.0);
      F.clear();
      pairs.clear();
      from.clear();
      to.clear();
      for (const std::uint32_t j : order) {
        if (j == i) continue;
        const auto poly = polygon(s, j);
        const Vec3 cj = s.centroid(j), nj = s.normal(j);
        // Both ends pushed off their planes, by at most a quarter of their separation (the
        // solver's rule, cellrad::tol::kRayOffsetGapFraction).
        auto ray = [&](const Vec3& x, const Vec3& y) {
          const double h = std::min(dot(x - y, nj), dot(y - x, ni));
          const double off = h > 0 ? std::min(offset, cellrad::tol::kRayOffsetGapFraction * h) : offset;
          from.push_back(x + ni * off);
          to.push_back(y + nj * off);
        };
        const std::size_t f0 = F.size();
        const auto first_ray = static_cast<std::uint32_t>(from.size());
        F.resize(f0 + np);
        // A shooter strictly in front of every sample's plane needs no clipping: all samples at
        // once through the vector kernel (the solver's; polynomial atan, within 1e-9 of the
        // clipping scalar path); any other through the scalar path, sample by sample.
        bool front = poly.count >= 3;
        for (std::size_t q = 0; q < np && front; ++q)
          for (std::size_t k = 0; k < poly.count && front; ++k)
            front = dot(Vec3{poly.x[k], poly.y[k], poly.z[k]} - pts[q], ni) > 0;
        if (front) {
          solver::point_to_polygon_unclipped(poly, {px.data(), py.data(), pz.data(), pnx.data(), pny.data(), pnz.data(), np},
                                             F.data() + f0);
          for (std::size_t q = 0; q < np; ++q) {  // the scalar path's clamp: seen from behind is 0
            double& f = F[f0 + q];
            f = f > 0 ? (f < 1 ? f : 1.0) : 0.0;
          }
        } else {
          for (std::size_t q = 0; q < np; ++q) F[f0 + q] = solver::point_to_polygon(pts[q], ni, poly);
        }
        bool any = false;
        for (std::size_t q = 0; q < np; ++q) {
          if (!(F[f0 + q] > 0)) continue;
          ray(pts[q], cj);
          any = true;
        }
        if (!any) {
          F.resize(f0);
          continue;
        }
        pairs.push_back({j, first_ray});
        // Ray shadows decide the pair by the one centroid-to-centroid ray: rays from the
        // receiver's centroid to the shooter's (inset) corners that disagree with it measure how
        // much of the shooter that ray gets wrong.
        if (opt.ray_visibility && F[f0] > 0) {
          const std::size_t mj = s.corners(j);
          for (std::size_t q = 0; q < mj; ++q) {
            const Vec3 corner = s.corner(s.corner_offset[j] + q);
            ray(c, corner + (cj - corner) * tol::kCornerInset);
          }
        }
      }
      if (from.size() > hit_size) {
        hit_size = from.size();
        hit = std::make_unique<bool[]>(hit_size);
      }
      if (!from.empty()) rays->unoccluded_many(from.data(), to.data(), from.size(), hit.get());
      double vis = 0;
      bool shadow = false;
      for (std::size_t p = 0; p < pairs.size(); ++p) {
        const std::uint32_t j = pairs[p].shooter;
        const double* Fp = F.data() + p * np;
        std::size_t k = pairs[p].ray;
        V.assign(np, 0);
        for (std::size_t q = 0; q < np; ++q)
          if (Fp[q] > 0) V[q] = hit[k++] ? 1 : 0;
        for (std::size_t q = 0; q < np; ++q) {
          H[q] += Bm[j] * Fp[q] * V[q];
          if (q > 0 && Fp[q] > 0 && Fp[0] > 0 && V[q] != V[0]) shadow = true;
        }
        if (opt.ray_visibility && Fp[0] > 0) {
          const std::size_t mj = s.corners(j);
          std::size_t differ = 0;
          for (std::size_t q = 0; q < mj; ++q)
            if ((hit[k++] ? 1 : 0) != V[0]) ++differ;
          if (differ) {
            shadow = true;
            vis += Bm[j] * Fp[0] * double(differ) / double(mj);
          }
        }
      }
      // The centroid rule's error: the mean of the corner samples against the centroid's value,
      // a third of it where the irradiance is smooth (exact for a quadratic on a square: the mean
      // over the square lies a third of the way from the centre's value to the corners'), all of
      // it across a shadow boundary (a step through the centre errs by half the step).
      double mean = 0;
      for (std::size_t q = 1; q < np; ++q) mean += H[q];
      mean = np > 1 ? mean / double(np - 1) : H[0];
      v.spread[i] = std::abs(mean - H[0]) * (shadow ? 1.0 : 1.0 / 3.0);
      v.vis_power[i] = vis;
      v.centre[i] = H[0];
      v.shadow[i] = shadow ? 1 : 0;
      cast += from.size();
    }
    ray_count += cast;
  });
  v.rays = ray_count.load();
  // The light of every other shooter: the solution's own irradiance at each corner (the area-
  // weighted mean of the patches of the same input face that share the point) against the
  // patch's; what varies smoothly across neighbours leaves the mean of the corners at the
  // patch's value, so what remains is curvature (tol::kNeighbourCurvatureShare of it errs).
  {
    std::vector<double> H(n);
    for (std::size_t i = 0; i < n; ++i) H[i] = band_mean(sol.irradiance, i);
    std::vector<std::uint32_t> first(s.px.size() + 1, 0), list(s.corner_point.size());
    for (const auto p : s.corner_point) ++first[p + 1];
    for (std::size_t p = 0; p < s.px.size(); ++p) first[p + 1] += first[p];
    {
      auto next = first;
      for (std::size_t i = 0; i < n; ++i)
        for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) list[next[s.corner_point[c]]++] = static_cast<std::uint32_t>(i);
    }
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        double mean = 0;
        std::size_t corners = 0;
        for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) {
          const auto p = s.corner_point[c];
          double ah = 0, a = 0;
          for (auto k = first[p]; k < first[p + 1]; ++k) {
            const auto j = list[k];
            if (s.source_face[j] != s.source_face[i]) continue;
            ah += s.area[j] * H[j];
            a += s.area[j];
          }
          if (a > 0) {
            mean += ah / a;
            ++corners;
          }
        }
        if (corners) v.spread[i] = std::max(v.spread[i], tol::kNeighbourCurvatureShare * std::abs(mean / double(corners) - H[i]));
      }
    });
  }
  v.seconds = seconds_since(t0);
  return v;
}

namespace {

/// Per group, an upper bound on the power (band mean, W) the light still unshot in `sol` adds to
/// the group's absorbed power when the solve is carried to convergence: each patch j's unshot
/// power U_j = ΔB_j A_j lands first on group g at most U_j F̂(j → g), F̂ the unoccluded factor from
/// j's centroid to g's input faces (the solver's own point rule, no occluder: V ≤ 1), at most 1;
/// what it reflects, at most r = the largest ρ, bounces on, each bounce putting at most the largest
/// F̂ from any patch's centroid to g on g: U r / (1 − r) × max_k F̂(k → g). Each band's bound times
/// the group's largest (1 − ρ), and never more than the unshot power itself.
std::vector<double> unshot_reach(const meshing::InputScene& input, const partition::FrozenScene& s,
                                 const solver::Solution& sol, const std::vector<std::uint32_t>& group,
                                 std::size_t groups) {
  const std::size_t n = s.size(), faces = input.face_count();
  std::vector<double> out(groups, 0.0);
  bool per_patch = true;
  for (int b = 0; b < 3; ++b) per_patch = per_patch && sol.unshot[b].size() == n;
  if (!per_patch) {  // no per-patch ledger (not a shooting solve): all of the unshot power, anywhere
    std::fill(out.begin(), out.end(), sol.unshot_fraction * sol.energy.emitted / 3.0);
    return out;
  }
  // The input faces as polygon views, front and back orientation (a face is lit from either side).
  std::vector<double> fx, fy, fz;
  std::vector<std::uint32_t> off(faces + 1, 0);
  for (std::size_t f = 0; f < faces; ++f) {
    for (std::size_t k = 0; k < input.face_size(f); ++k) {
      const Vec3& p = input.face_vertex(f, k);
      fx.push_back(p.x), fy.push_back(p.y), fz.push_back(p.z);
    }
    off[f + 1] = static_cast<std::uint32_t>(fx.size());
  }
  std::vector<double> rx(fx.rbegin(), fx.rend()), ry(fy.rbegin(), fy.rend()), rz(fz.rbegin(), fz.rend());
  // Per face its vertex centre, the radius about it holding every vertex, and its area: a point
  // farther than tol::kFarFaceRadii radii takes the bound A / (π (d − R)²) (every point of the face
  // at least d − R away, both cosines at most 1) instead of the exact factor.
  std::vector<Vec3> centre(faces);
  std::vector<double> radius(faces, 0.0), farea(faces, 0.0);
  for (std::size_t f = 0; f < faces; ++f) {
    const std::size_t m = off[f + 1] - off[f];
    Vec3 c{0, 0, 0}, newell{0, 0, 0};
    for (std::size_t k = off[f]; k < off[f + 1]; ++k) c = c + Vec3{fx[k], fy[k], fz[k]};
    if (m > 0) c = c * (1.0 / double(m));
    for (std::size_t k = off[f]; k < off[f + 1]; ++k) {
      const Vec3 a{fx[k], fy[k], fz[k]};
      const std::size_t k1 = k + 1 < off[f + 1] ? k + 1 : off[f];
      newell = newell + cross(a - c, Vec3{fx[k1], fy[k1], fz[k1]} - c);
      radius[f] = std::max(radius[f], length(a - c));
    }
    centre[f] = c;
    farea[f] = 0.5 * length(newell);
  }
  const std::size_t tot = fx.size();
  std::array<double, 3> U{0, 0, 0}, r{0, 0, 0};
  std::vector<std::array<double, 3>> absorb(groups, {0, 0, 0});
  for (std::size_t i = 0; i < n; ++i)
    for (int b = 0; b < 3; ++b) {
      U[b] += sol.unshot[b][i] * s.area[i];
      r[b] = std::max(r[b], s.reflectance[b][i]);
      auto& a = absorb[group[i]][b];
      a = std::max(a, 1.0 - s.reflectance[b][i]);
    }
  // Per patch centroid, F̂ to every group; the first landing summed, the largest kept.
  struct Acc {
    std::vector<std::array<double, 3>> first;
    std::vector<double> fmax;
  };
  tbb::enumerable_thread_specific<Acc> acc([&] { return Acc{std::vector<std::array<double, 3>>(groups, {0, 0, 0}), std::vector<double>(groups, 0.0)}; });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 64), [&](const tbb::blocked_range<std::size_t>& range) {
    auto& a = acc.local();
    std::vector<double> fg(groups);
    for (std::size_t j = range.begin(); j != range.end(); ++j) {
      const Vec3 c = s.centroid(j), nj = s.normal(j);
      std::fill(fg.begin(), fg.end(), 0.0);
      for (std::size_t f = 0; f < faces; ++f) {
        if (f == s.source_face[j]) continue;
        const std::size_t m = off[f + 1] - off[f];
        if (m < 3) continue;
        if (dot(centre[f] - c, nj) < -radius[f]) continue;  // wholly behind j's tangent plane
        const double d = length(centre[f] - c);
        if (d > tol::kFarFaceRadii * radius[f]) {
          fg[input.face_group[f]] += farea[f] / (std::numbers::pi * (d - radius[f]) * (d - radius[f]));
          continue;
        }
        bool ahead = false;  // some corner in front of j's tangent plane
        for (std::size_t k = off[f]; k < off[f + 1] && !ahead; ++k) ahead = dot(Vec3{fx[k], fy[k], fz[k]} - c, nj) > 0;
        if (!ahead) continue;
        const solver::PolygonView fwd{fx.data() + off[f], fy.data() + off[f], fz.data() + off[f], m};
        const std::size_t b0 = tot - off[f + 1];
        const solver::PolygonView back{rx.data() + b0, ry.data() + b0, rz.data() + b0, m};
        fg[input.face_group[f]] += std::max(solver::point_to_polygon(c, nj, fwd), solver::point_to_polygon(c, nj, back));
      }
      for (std::size_t g = 0; g < groups; ++g) {
        const double F = std::min(1.0, fg[g]);
        a.fmax[g] = std::max(a.fmax[g], F);
        for (int b = 0; b < 3; ++b) a.first[g][b] += sol.unshot[b][j] * s.area[j] * F;
      }
    }
  });
  std::vector<std::array<double, 3>> first(groups, {0, 0, 0});
  std::vector<double> fmax(groups, 0.0);
  for (const auto& a : acc)
    for (std::size_t g = 0; g < groups; ++g) {
      fmax[g] = std::max(fmax[g], a.fmax[g]);
      for (int b = 0; b < 3; ++b) first[g][b] += a.first[g][b];
    }
  for (std::size_t g = 0; g < groups; ++g) {
    double sum = 0;
    for (int b = 0; b < 3; ++b) {
      const double later = r[b] < 1 ? U[b] * r[b] / (1 - r[b]) * fmax[g] : U[b];
      sum += std::min(U[b], absorb[g][b] * (first[g][b] + later));
    }
    out[g] = sum / 3.0;
  }
  return out;
}

}  // namespace

ErrorEstimate estimate_error(const meshing::InputScene& input, const partition::FrozenScene& s,
                             const solver::Solution& sol, const Variation& v) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto& names = input.groups;
  ErrorEstimate e;
  const std::size_t groups = std::max(group_count(v.group), names.size());
  const auto absorbed = group_absorbed(s, sol, v.group, groups);
  const auto reach = unshot_reach(input, s, sol, v.group, groups);
  std::vector<CompensatedSum> disc(groups), vis(groups);
  for (std::size_t i = 0; i < s.size(); ++i) {
    disc[v.group[i]].add(absorbing_area(s, i) * v.spread[i]);
    vis[v.group[i]].add(absorbing_area(s, i) * v.vis_power[i]);
  }
  for (std::size_t g = 0; g < groups; ++g) {
    if (!(absorbed[g] > 0)) continue;
    const double c = reach[g] / absorbed[g], d = disc[g].value() / absorbed[g], w = vis[g].value() / absorbed[g];
    e.convergence = std::max(e.convergence, c);
    e.discretisation = std::max(e.discretisation, d);
    e.visibility = std::max(e.visibility, w);
    if (c + d + w >= e.total) {
      e.total = c + d + w;
      e.worst_group = g < names.size() ? names[g] : std::to_string(g);
    }
  }
  e.seconds = seconds_since(t0);
  return e;
}

Marks mark_patches(const partition::FrozenScene& s, const solver::Solution& sol, const Variation& v, double target) {
  Marks mk;
  const std::size_t n = s.size();
  mk.split.assign(n, 0);
  const std::size_t groups = group_count(v.group);
  const auto absorbed = group_absorbed(s, sol, v.group, groups);
  const double min_area = std::pow(s.diagonal / tol::kMinDivision, 2);
  std::vector<std::vector<std::uint32_t>> members(groups);
  std::vector<double> err(n), sampled(groups, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    sampled[v.group[i]] += absorbing_area(s, i) * v.centre[i];
    err[i] = absorbing_area(s, i) * (v.spread[i] + v.vis_power[i]);
    members[v.group[i]].push_back(static_cast<std::uint32_t>(i));
  }
  for (std::size_t g = 0; g < groups; ++g) {
    auto& list = members[g];
    // Largest estimated error first (ties: lower id), so the fewest splits bring the rest within budget.
    std::sort(list.begin(), list.end(), [&](std::uint32_t a, std::uint32_t b) { return err[a] > err[b] || (err[a] == err[b] && a < b); });
    CompensatedSum left;
    for (const auto i : list) left.add(err[i]);
    double remaining = left.value();
    const double budget = target * std::max(absorbed[g], sampled[g]);
    std::size_t k = 0;
    for (; k < list.size() && remaining > budget && err[list[k]] > 0; ++k) {
      const auto i = list[k];
      if (s.area[i] < 4 * min_area) {  // its children would fall below the smallest size: its
        ++mk.at_min_size;              // error stays in the group's remainder
        continue;
      }
      remaining -= err[i];
      mk.split[i] = 1;
      ++(v.shadow[i] ? mk.shadow_boundary : mk.gradient);
    }
    mk.smooth += list.size() - k;
  }
  return mk;
}

partition::FrozenScene split_patches(const partition::FrozenScene& s, const std::vector<std::uint8_t>& split,
                                     SplitStats* stats) {
  partition::FrozenScene o;
  o.source = s.source;
  o.origin = s.origin;
  o.diagonal = s.diagonal;
  o.bands = s.bands;
  o.grid = s.grid;
  o.px = s.px;
  o.py = s.py;
  o.pz = s.pz;
  o.corner_offset.push_back(0);
  SplitStats st;
  std::unordered_map<std::uint64_t, std::uint32_t> midpoint;  // (lower, higher point id) -> point
  auto add_point = [&](const Vec3& p) {
    o.px.push_back(p.x);
    o.py.push_back(p.y);
    o.pz.push_back(p.z);
    ++st.points_added;
    return static_cast<std::uint32_t>(o.px.size() - 1);
  };
  auto point = [&](std::uint32_t id) { return Vec3{o.px[id], o.py[id], o.pz[id]}; };
  auto mid = [&](std::uint32_t a, std::uint32_t b) {
    const std::uint64_t key = (std::uint64_t{std::min(a, b)} << 32) | std::max(a, b);
    const auto it = midpoint.find(key);
    if (it != midpoint.end()) return it->second;
    const std::uint32_t id = add_point((point(a) + point(b)) * 0.5);  // commutative: either side computes the same
    midpoint.emplace(key, id);
    return id;
  };
  // Appends patch i's attributes with the corners `ids` (counter-clockwise) and `area`.
  auto emit = [&](std::size_t i, const std::vector<std::uint32_t>& ids, const Vec3& C, double area) {
    o.cx.push_back(C.x); o.cy.push_back(C.y); o.cz.push_back(C.z);
    o.nx.push_back(s.nx[i]); o.ny.push_back(s.ny[i]); o.nz.push_back(s.nz[i]);
    o.area.push_back(area);
    for (int b = 0; b < 3; ++b) {
      o.reflectance[b].push_back(s.reflectance[b][i]);
      o.emission[b].push_back(s.emission[b][i]);
    }
    o.source_face.push_back(s.source_face[i]);
    for (const auto id : ids) {
      o.vx.push_back(o.px[id]); o.vy.push_back(o.py[id]); o.vz.push_back(o.pz[id]);
      o.corner_point.push_back(id);
    }
    o.corner_offset.push_back(static_cast<std::uint32_t>(o.vx.size()));
  };
  std::vector<std::vector<std::uint32_t>> kids;
  std::vector<std::uint32_t> ids;
  for (const auto& cell : s.cells) {
    partition::Cell out_cell = cell;
    out_cell.begin = static_cast<std::uint32_t>(o.size());
    for (std::uint32_t i = cell.begin; i < cell.end; ++i) {
      const std::size_t m = s.corners(i);
      ids.assign(s.corner_point.begin() + s.corner_offset[i], s.corner_point.begin() + s.corner_offset[i + 1]);
      if (!split[i] || m < 3) {
        emit(i, ids, s.centroid(i), s.area[i]);
        continue;
      }
      kids.clear();
      std::vector<std::uint32_t> mids(m);
      for (std::size_t q = 0; q < m; ++q) mids[q] = mid(ids[q], ids[(q + 1) % m]);
      if (m == 3) {
        kids = {{ids[0], mids[0], mids[2]}, {mids[0], ids[1], mids[1]}, {mids[2], mids[1], ids[2]}, {mids[0], mids[1], mids[2]}};
      } else {
        Vec3 centre;
        for (const auto id : ids) centre += point(id);
        const std::uint32_t oc = add_point(centre / double(m));
        for (std::size_t q = 0; q < m; ++q) kids.push_back({ids[q], mids[q], oc, mids[(q + m - 1) % m]});
      }
      // Areas and centroids as the freeze computes them (fan about the first corner, along the
      // parent's normal), rescaled so the children sum to the parent's stored area.
      const Vec3 nrm = s.normal(i);
      std::vector<double> area(kids.size());
      std::vector<Vec3> cen(kids.size());
      double sum = 0;
      for (std::size_t c = 0; c < kids.size(); ++c) {
        const auto& k = kids[c];
        const Vec3 p0 = point(k[0]);
        double twice = 0;
        Vec3 C;
        for (std::size_t q = 1; q + 1 < k.size(); ++q) {
          const double a = dot(cross(point(k[q]) - p0, point(k[q + 1]) - p0), nrm);
          C += (p0 + point(k[q]) + point(k[q + 1])) * (a / 3.0);
          twice += a;
        }
        area[c] = 0.5 * twice;
        cen[c] = twice > 0 ? C / twice : C;  // checked below: a flat child is never emitted
        sum += area[c];
      }
      // A parent with collinear corners (or one folded about its normal) would give a child of no
      // area, whose centroid divides by zero: such a parent stays whole (its midpoints stay unused).
      const bool flat = !(sum > 0) || std::any_of(area.begin(), area.end(), [](double a) { return !(a > 0); });
      if (flat) {
        ++st.kept_flat;
        emit(i, ids, s.centroid(i), s.area[i]);
        continue;
      }
      const double scale = s.area[i] / sum;
      double rest = s.area[i];
      for (std::size_t c = 0; c < kids.size(); ++c) {
        const double a = c + 1 < kids.size() ? area[c] * scale : rest;
        rest -= a;
        emit(i, kids[c], cen[c], a);
      }
      ++st.parents;
      st.children += kids.size();
    }
    out_cell.end = static_cast<std::uint32_t>(o.size());
    o.cells.push_back(out_cell);
  }
  if (stats) *stats = st;
  return o;
}

std::vector<std::uint8_t> concave_edge_patches(const partition::FrozenScene& s) {
  const std::size_t n = s.size();
  std::vector<std::uint8_t> out(n, 0);
  // Per input face: its plane (the first patch's normal and corner) and its bounding box.
  struct Face {
    bool seen = false;
    Vec3 normal, point, lo, hi;
  };
  std::uint32_t faces = 0;
  for (const auto f : s.source_face) faces = std::max(faces, f + 1);
  std::vector<Face> face(faces);
  for (std::size_t i = 0; i < n; ++i) {
    auto& f = face[s.source_face[i]];
    for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) {
      const Vec3 q = s.corner(c);
      if (!f.seen) {
        f = {true, s.normal(i), q, q, q};
        continue;
      }
      f.lo = {std::min(f.lo.x, q.x), std::min(f.lo.y, q.y), std::min(f.lo.z, q.z)};
      f.hi = {std::max(f.hi.x, q.x), std::max(f.hi.y, q.y), std::max(f.hi.z, q.z)};
    }
  }
  const double eps = tol::kOnPlaneRel * s.diagonal;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const Vec3 c = s.centroid(i), ni = s.normal(i);
      for (std::uint32_t g = 0; g < faces && !out[i]; ++g) {
        const auto& f = face[g];
        if (!f.seen || g == s.source_face[i] || dot(ni, f.normal) > 1 - tol::kCoplanarCos) continue;
        if (!(dot(c - f.point, f.normal) > eps)) continue;  // behind or on the face: not concave
        for (auto k = s.corner_offset[i]; k < s.corner_offset[i + 1]; ++k) {
          const Vec3 q = s.corner(k);
          if (std::abs(dot(q - f.point, f.normal)) <= eps && q.x >= f.lo.x - eps && q.x <= f.hi.x + eps &&
              q.y >= f.lo.y - eps && q.y <= f.hi.y + eps && q.z >= f.lo.z - eps && q.z <= f.hi.z + eps) {
            out[i] = 1;
            break;
          }
        }
      }
    }
  });
  return out;
}

solver::Solution emitters_only(const partition::FrozenScene& s) {
  solver::Solution sol;
  sol.bands = s.bands;
  for (int b = 0; b < 3; ++b) {
    sol.radiosity[b] = s.emission[b];
    sol.unshot[b].assign(s.size(), 0.0);
    sol.irradiance[b].assign(s.size(), 0.0);
  }
  return sol;
}

namespace {

/// Marks `scene` from `var` under `sol` and splits it; false when nothing was marked.
/// `also`: patches split besides the marked ones (never below the smallest size; empty: none).
bool refine_level(partition::FrozenScene& scene, const solver::Solution& sol, const Variation& var, double target,
                  RefineLevel& lv, const std::vector<std::uint8_t>& also = {}) {
  const auto tm = std::chrono::steady_clock::now();
  lv.patches_before = scene.size();
  lv.rays = var.rays;
  lv.marks = mark_patches(scene, sol, var, target);
  const double min_area = std::pow(scene.diagonal / tol::kMinDivision, 2);
  for (std::size_t i = 0; i < also.size(); ++i)
    if (also[i] && !lv.marks.split[i] && scene.area[i] >= 4 * min_area) {
      lv.marks.split[i] = 1;
      ++lv.marks.corner;
    }
  const bool none = lv.marks.shadow_boundary + lv.marks.gradient + lv.marks.corner == 0;
  if (!none) scene = split_patches(scene, lv.marks.split, &lv.split);
  lv.marks.split.clear();
  lv.patches_after = scene.size();
  lv.mark_s = var.seconds + seconds_since(tm);
  return !none;
}

Expected<AdaptiveResult> solve_a_priori(const meshing::InputScene& input, partition::FrozenScene scene,
                                        const RefineOptions& opt, const LevelSolve& solve) {
  const auto t0 = std::chrono::steady_clock::now();
  AdaptiveResult out;
  if (opt.coarse_tolerance > 0) {
    const auto ts = std::chrono::steady_clock::now();
    auto coarse = solve(scene, opt.coarse_tolerance);
    if (!coarse) return coarse.error();
    RefineLevel lv;
    lv.solve_s = seconds_since(ts);
    lv.shots = coarse->shots;
    auto var = irradiance_variation(input, scene, *coarse, opt.variation);
    if (!var) return var.error();
    if (coarse->stopped) {  // the caller's stop token: its state is the result, as in Resolve
      out.variation = std::move(*var);
      out.scene = std::move(scene);
      out.solution = std::move(*coarse);
      out.seconds = seconds_since(t0);
      return out;
    }
    refine_level(scene, *coarse, *var, opt.target, lv);
    out.levels.push_back(std::move(lv));
  }
  // The emitters' direct light alone: every emitter patch a shooter.
  VariationOptions direct = opt.variation;
  for (int level = 0; level < opt.max_levels; ++level) {
    const auto lit = emitters_only(scene);
    direct.shooters = static_cast<int>(std::min<std::size_t>(scene.size(), 1u << 30));
    auto var = irradiance_variation(input, scene, lit, direct);
    if (!var) return var.error();
    RefineLevel lv;
    lv.direct = true;
    std::vector<std::uint8_t> corners;
    if (level < opt.corner_levels) corners = concave_edge_patches(scene);
    const bool split = refine_level(scene, lit, *var, opt.target, lv, corners);
    out.levels.push_back(std::move(lv));
    if (!split) {
      out.stopped_smooth = true;
      break;
    }
  }
  auto sol = solve(scene, 0);
  if (!sol) return sol.error();
  auto var = irradiance_variation(input, scene, *sol, opt.variation);
  if (!var) return var.error();
  out.variation = std::move(*var);
  out.scene = std::move(scene);
  out.solution = std::move(*sol);
  out.seconds = seconds_since(t0);
  return out;
}

}  // namespace

Expected<AdaptiveResult> solve_adaptive(const meshing::InputScene& input, partition::FrozenScene scene,
                                        const RefineOptions& opt, const LevelSolve& solve) {
  if (opt.mode == RefineMode::APriori) return solve_a_priori(input, std::move(scene), opt, solve);
  const auto t0 = std::chrono::steady_clock::now();
  AdaptiveResult out;
  auto sol = solve(scene, 0);
  if (!sol) return sol.error();
  for (int level = 0;; ++level) {
    auto var = irradiance_variation(input, scene, *sol, opt.variation);
    if (!var) return var.error();
    if (level >= opt.max_levels || sol->stopped) {
      out.variation = std::move(*var);
      break;
    }
    RefineLevel lv;
    if (!refine_level(scene, *sol, *var, opt.target, lv)) {
      out.levels.push_back(std::move(lv));
      out.stopped_smooth = true;
      out.variation = std::move(*var);
      break;
    }
    const auto ts = std::chrono::steady_clock::now();
    sol = solve(scene, 0);
    if (!sol) return sol.error();
    lv.solve_s = seconds_since(ts);
    lv.shots = sol->shots;
    out.levels.push_back(std::move(lv));
  }
  out.scene = std::move(scene);
  out.solution = std::move(*sol);
  out.seconds = seconds_since(t0);
  return out;
}

}  // namespace cellrad::pipeline
