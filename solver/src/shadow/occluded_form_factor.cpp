// The exact occluded point-to-polygon form factor. Everything is computed relative to the
// receiver point x: the shooter's pyramid, the occluders' shadow cones and the visible pieces
// are polygons on planes through x, and every decision is the sign of a plane through x
// evaluated at a vertex (why doubles suffice: shadow_tolerances.h).
#include "shadow_tolerances.h"

#include <cellrad/solver/occluded_form_factor.h>

#include <algorithm>
#include <cmath>

namespace cellrad::solver {
namespace {

namespace st = shadow_tol;

Vec3 newell(const PolygonView& p) {
  // From differences to corner 0, so a translated polygon gives the same normal.
  Vec3 N;
  for (std::size_t k = 1; k + 1 < p.count; ++k) {
    const Vec3 a{p.x[k] - p.x[0], p.y[k] - p.y[0], p.z[k] - p.z[0]};
    const Vec3 b{p.x[k + 1] - p.x[0], p.y[k + 1] - p.y[0], p.z[k + 1] - p.z[0]};
    N += cross(a, b);
  }
  return N;
}

inline double snap(double v, double band) { return std::fabs(v) <= band ? 0.0 : v; }

/// Sutherland–Hodgman on snapped plane values `s` (0: on the plane): the part with s >= 0 goes
/// to `out`. Returns false (and `out` is meaningless) when no corner is strictly positive.
bool keep_positive(const std::vector<Vec3>& in, const std::vector<double>& s, std::vector<Vec3>& out) {
  const std::size_t m = in.size();
  bool any_pos = false;
  for (std::size_t k = 0; k < m && !any_pos; ++k) any_pos = s[k] > 0;
  out.clear();
  if (!any_pos) return false;
  std::size_t prev = m - 1;
  for (std::size_t k = 0; k < m; ++k) {
    if ((s[prev] > 0 && s[k] < 0) || (s[prev] < 0 && s[k] > 0)) {
      const double t = s[prev] / (s[prev] - s[k]);
      out.push_back(in[prev] + (in[k] - in[prev]) * t);
    }
    if (s[k] >= 0) out.push_back(in[k]);
    prev = k;
  }
  return out.size() >= 3;
}

/// Splits `in` by snapped values `s`: s <= 0 to `neg`, s >= 0 to `pos`; the crossing points are
/// computed once and shared by both, so the two parts tile `in` exactly.
void split(const std::vector<Vec3>& in, const std::vector<double>& s, std::vector<Vec3>& neg,
           std::vector<Vec3>& pos) {
  neg.clear();
  pos.clear();
  const std::size_t m = in.size();
  std::size_t prev = m - 1;
  for (std::size_t k = 0; k < m; ++k) {
    if ((s[prev] > 0 && s[k] < 0) || (s[prev] < 0 && s[k] > 0)) {
      const double t = s[prev] / (s[prev] - s[k]);
      const Vec3 c = in[prev] + (in[k] - in[prev]) * t;
      neg.push_back(c);
      pos.push_back(c);
    }
    if (s[k] <= 0) neg.push_back(in[k]);
    if (s[k] >= 0) pos.push_back(in[k]);
    prev = k;
  }
}

/// The side planes of the cone from x (the origin) over the polygon `v`, oriented so the cone's
/// interior is >= 0: m = σ·(v_k × v_{k+1}), σ the sign of the polygon's normal · v_0 (see the
/// header of this file). Edges seen end-on from x are skipped (kEdgeSine).
void add_cone_plane(const Vec3& a, const Vec3& b, double sigma, std::vector<Vec3>& planes, std::vector<double>& len) {
  const Vec3 c = cross(a, b - a) * sigma;  // = σ a×b, with the rounding of the short edge b − a
  const double l = length(c);
  if (!(l > st::kEdgeSine * length(a) * length(b))) return;
  planes.push_back(c);
  len.push_back(l);
}

void cone_planes(const std::vector<Vec3>& v, double sigma, std::vector<Vec3>& planes, std::vector<double>& len) {
  planes.clear();
  len.clear();
  const std::size_t m = v.size();
  for (std::size_t k = 0; k < m; ++k) add_cone_plane(v[k], v[k + 1 == m ? 0 : k + 1], sigma, planes, len);
}

void emit(const std::vector<Vec3>& poly, std::vector<Vec3>& pieces, std::vector<std::uint32_t>& offs) {
  if (poly.size() < 3) return;
  pieces.insert(pieces.end(), poly.begin(), poly.end());
  offs.push_back(static_cast<std::uint32_t>(pieces.size()));
}

double finish(ShadowStats* stats, ShadowOutcome o, double F) {
  if (stats) {
    stats->last = o;
    (o == ShadowOutcome::Unoccluded ? stats->unoccluded : o == ShadowOutcome::Covered ? stats->covered : stats->partial)++;
  }
  return F;
}

}  // namespace

ShadowStats& ShadowStats::operator+=(const ShadowStats& o) {
  unoccluded += o.unoccluded;
  covered += o.covered;
  partial += o.partial;
  occluders_tested += o.occluders_tested;
  occluders_in_shaft += o.occluders_in_shaft;
  pieces_summed += o.pieces_summed;
  last = o.last;
  return *this;
}

ShadowScratch::ShadowScratch() {
  // Room for the common cases (quads, a few dozen pieces) so that even the first calls do not
  // grow them; larger cases grow them once and keep the capacity.
  for (auto* v : {&clip_a, &clip_b, &planes, &work_in, &work_out}) v->reserve(64);
  pieces.reserve(1024);
  pieces_next.reserve(1024);
  offs.reserve(256);
  offs_next.reserve(256);
  plane_len.reserve(64);
  side.reserve(64);
  sx.reserve(64);
  sy.reserve(64);
  sz.reserve(64);
}

double occluded_point_to_polygon(const Vec3& x, const Vec3& n, const PolygonView& P,
                                 std::span<const PolygonView> occluders, ShadowScratch& S,
                                 ShadowStats* stats) {
  const double F_un = point_to_polygon(x, n, P);
  if (stats) stats->occluders_tested += occluders.size();
  if (!(F_un > 0) || occluders.empty()) return finish(stats, ShadowOutcome::Unoccluded, F_un);

  // The shooter relative to x: its plane at distance D from x (x sees its front when D > 0), and
  // the side planes of its pyramid, kept at the front of `planes` (each occluder's cone follows).
  const Vec3 NP = newell(P);
  const double NP_len = length(NP);
  if (!(NP_len > 0)) return finish(stats, ShadowOutcome::Unoccluded, F_un);
  const Vec3 nP = NP / NP_len;
  std::vector<Vec3>& rel = S.work_in;
  rel.clear();
  Vec3 mean;
  for (std::size_t k = 0; k < P.count; ++k) {
    rel.push_back({P.x[k] - x.x, P.y[k] - x.y, P.z[k] - x.z});
    mean += rel.back();
  }
  const double D = -dot(nP, mean / static_cast<double>(P.count));
  if (!(D > 0)) return finish(stats, ShadowOutcome::Unoccluded, F_un);
  cone_planes(rel, -1.0, S.planes, S.plane_len);
  const std::size_t n_pyr = S.planes.size();
  // The visible set starts as P itself.
  S.pieces.assign(rel.begin(), rel.end());
  S.offs.assign({0u, static_cast<std::uint32_t>(rel.size())});
  bool cut = false;

  for (const PolygonView& Q : occluders) {
    if (Q.count < 3) continue;
    const Vec3 NQ = newell(Q);
    const double NQ_len = length(NQ);
    if (!(NQ_len > 0)) continue;
    const Vec3 nQ = NQ / NQ_len;
    // Step 1: the occluder relative to x; edge-on when x lies in its plane.
    std::vector<Vec3>& a = S.clip_a;
    std::vector<Vec3>& b = S.clip_b;
    a.clear();
    Vec3 qm;
    double far = 0;
    for (std::size_t k = 0; k < Q.count; ++k) {
      a.push_back({Q.x[k] - x.x, Q.y[k] - x.y, Q.z[k] - x.z});
      qm += a.back();
      far = std::max(far, length(a.back()));
    }
    const double dQ = dot(nQ, qm / static_cast<double>(Q.count));
    if (!(std::fabs(dQ) > st::kOnPlaneSine * far)) continue;
    const double sigma = dQ > 0 ? 1.0 : -1.0;

    // Step 2: clip to the region that can block — strictly in front of x's tangent plane, on
    // x's side of P's plane (a corner in that plane is kept), inside the pyramid over P.
    auto clip = [&](auto&& value_and_band) {
      S.side.clear();
      for (const Vec3& v : a) {
        const auto [val, band] = value_and_band(v);
        S.side.push_back(snap(val, band));
      }
      const bool ok = keep_positive(a, S.side, b);
      std::swap(a, b);
      return ok;
    };
    if (!clip([&](const Vec3& v) { return std::pair{dot(n, v), st::kTangentSine * length(v)}; })) continue;
    if (!clip([&](const Vec3& v) {
          return std::pair{dot(nP, v) + D, st::kShooterPlaneRel * std::max(length(v), D)};
        }))
      continue;
    bool inside = true;
    for (std::size_t j = 0; j < n_pyr && inside; ++j) {
      const Vec3 m = S.planes[j];
      const double ml = S.plane_len[j];
      inside = clip([&](const Vec3& v) { return std::pair{dot(m, v), st::kConeSideSine * ml * length(v)}; });
    }
    if (!inside) continue;
    if (stats) ++stats->occluders_in_shaft;

    // Step 3: the shadow cone's side planes (appended after the pyramid's).
    S.planes.resize(n_pyr);
    S.plane_len.resize(n_pyr);
    {
      const std::size_t m = a.size();
      for (std::size_t k = 0; k < m; ++k) add_cone_plane(a[k], a[k + 1 == m ? 0 : k + 1], sigma, S.planes, S.plane_len);
    }
    const std::size_t n_cone = S.planes.size() - n_pyr;
    if (n_cone < 3) continue;  // seen edge-on after clipping: a cone of no solid angle

    // Step 4: subtract the cone from every visible piece. A piece wholly outside one side plane
    // is kept as is; otherwise it is split side plane by side plane, the outer parts stay
    // visible and what is left inside every side plane is in shadow.
    S.pieces_next.clear();
    S.offs_next.assign(1, 0u);
    for (std::size_t p = 0; p + 1 < S.offs.size(); ++p) {
      std::vector<Vec3>& in = S.work_in;
      in.assign(S.pieces.begin() + S.offs[p], S.pieces.begin() + S.offs[p + 1]);
      auto classify = [&](std::size_t j, bool& any_pos, bool& any_neg) {
        const Vec3 m = S.planes[j];
        const double band = st::kConeSideSine * S.plane_len[j];
        S.side.clear();
        any_pos = any_neg = false;
        for (const Vec3& v : in) {
          const double s = snap(dot(m, v), band * length(v));
          any_pos |= s > 0;
          any_neg |= s < 0;
          S.side.push_back(s);
        }
      };
      bool untouched = false;
      for (std::size_t j = n_pyr; j < S.planes.size() && !untouched; ++j) {
        bool pos, neg;
        classify(j, pos, neg);
        untouched = !pos;
      }
      if (untouched) {
        emit(in, S.pieces_next, S.offs_next);
        continue;
      }
      cut = true;
      // What is left inside every side plane is in shadow and is dropped.
      for (std::size_t j = n_pyr; j < S.planes.size(); ++j) {
        bool pos, neg;
        classify(j, pos, neg);
        if (!pos) {  // the rest lies outside this side: visible after all
          emit(in, S.pieces_next, S.offs_next);
          break;
        }
        if (!neg) continue;
        split(in, S.side, S.work_out, S.clip_b);
        emit(S.work_out, S.pieces_next, S.offs_next);
        std::swap(in, S.clip_b);
        if (in.size() < 3) break;
      }
    }
    std::swap(S.pieces, S.pieces_next);
    std::swap(S.offs, S.offs_next);
    if (S.offs.size() == 1) return finish(stats, ShadowOutcome::Covered, 0.0);
  }
  if (!cut) return finish(stats, ShadowOutcome::Unoccluded, F_un);

  // Step 5: the visible pieces through the analytic kernel (x at the origin), summed with
  // Neumaier's compensation, clamped to [0, F_un] against rounding.
  double s = 0, comp = 0;
  const Vec3 origin{0, 0, 0};
  for (std::size_t p = 0; p + 1 < S.offs.size(); ++p) {
    S.sx.clear();
    S.sy.clear();
    S.sz.clear();
    for (std::uint32_t k = S.offs[p]; k < S.offs[p + 1]; ++k) {
      S.sx.push_back(S.pieces[k].x);
      S.sy.push_back(S.pieces[k].y);
      S.sz.push_back(S.pieces[k].z);
    }
    const double term = point_to_polygon(origin, n, {S.sx.data(), S.sy.data(), S.sz.data(), S.sx.size()});
    const double t = s + term;
    comp += std::fabs(s) >= std::fabs(term) ? (s - t) + term : (term - t) + s;
    s = t;
  }
  if (stats) stats->pieces_summed += S.offs.size() - 1;
  const double F = std::clamp(s + comp, 0.0, F_un);
  return finish(stats, ShadowOutcome::Partial, F);
}

}  // namespace cellrad::solver
