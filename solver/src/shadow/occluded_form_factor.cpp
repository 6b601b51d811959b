// The exact occluded point-to-polygon form factor. Everything is computed relative to the
// receiver point x: the shooter's pyramid, the occluders' shadow cones and the visible pieces
// are polygons on planes through x, and every decision is the sign of a plane through x
// evaluated at a vertex (why doubles suffice: shadow_tolerances.h).
#include "shadow_tolerances.h"

#include <cellrad/core/compensated_sum.h>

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

using Ring = ShadowScratch::Ring;

inline void push(Ring& r, const Vec3& v, const Vec3& m, double len) {
  r.v.push_back(v);
  r.m.push_back(m);
  r.r.push_back(len);
}

/// Sutherland–Hodgman split of `in` by snapped plane values `s` (0: on the plane), labels kept:
/// the part with s >= 0 to `pos` (its new edge along the plane labelled `lab_pos`), the part with
/// s <= 0 to `neg` (if not null, new edge `lab_neg`). A crossing point is computed once by
/// `at(prev, k)` and shared by both parts, so they tile `in` exactly. Each corner's sign is
/// decided once, so the parts are consistent polygons whatever a near-zero sign comes out as.
template <class At>
void split(const Ring& in, const std::vector<double>& s, const Vec3& lab_pos, const Vec3& lab_neg, Ring* neg,
           Ring& pos, At&& at) {
  pos.clear();
  if (neg) neg->clear();
  const std::size_t m = in.size();
  for (std::size_t k = 0, prev = m - 1; k < m; prev = k++) {
    const std::size_t next = k + 1 == m ? 0 : k + 1;
    if ((s[prev] > 0 && s[k] < 0) || (s[prev] < 0 && s[k] > 0)) {
      const Vec3 c = at(prev, k);
      const double len = length(c);
      const bool exit_pos = s[prev] > 0;
      push(pos, c, exit_pos ? lab_pos : in.m[prev], len);
      if (neg) push(*neg, c, exit_pos ? in.m[prev] : lab_neg, len);
    }
    if (s[k] >= 0) push(pos, in.v[k], s[k] == 0 && s[next] < 0 ? lab_pos : in.m[k], in.r[k]);
    if (neg && s[k] <= 0) push(*neg, in.v[k], s[k] == 0 && s[next] > 0 ? lab_neg : in.m[k], in.r[k]);
  }
}

/// Interpolated crossing point of edge (a, b) with values sa, sb of opposite signs.
inline Vec3 lerp(const Vec3& a, const Vec3& b, double sa, double sb) { return a + (b - a) * (sa / (sa - sb)); }

/// The edge plane of (a, b) seen from x at the origin, σ·(a × b) (computed as a × (b − a), with
/// the rounding of the short edge), or 0 when the edge is seen end-on (kEdgeSine).
inline Vec3 edge_plane(const Vec3& a, const Vec3& b, double sigma) {
  const Vec3 c = cross(a, b - a) * sigma;
  return length(c) > st::kEdgeSine * length(a) * length(b) ? c : Vec3{0, 0, 0};
}

void emit(const Ring& poly, Ring& pieces, std::vector<std::uint32_t>& offs) {
  if (poly.size() < 3) return;
  pieces.v.insert(pieces.v.end(), poly.v.begin(), poly.v.end());
  pieces.m.insert(pieces.m.end(), poly.m.begin(), poly.m.end());
  pieces.r.insert(pieces.r.end(), poly.r.begin(), poly.r.end());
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
  for (Ring* r : {&clip_a, &clip_b, &work_in, &work_out, &work_rest}) {
    r->v.reserve(64);
    r->m.reserve(64);
    r->r.reserve(64);
  }
  for (Ring* r : {&pieces, &pieces_next, &shadowed}) {
    r->v.reserve(1024);
    r->m.reserve(1024);
    r->r.reserve(1024);
  }
  offs.reserve(256);
  offs_next.reserve(256);
  offs_shadowed.reserve(256);
  planes.reserve(64);
  plane_len.reserve(64);
  side.reserve(64);
  sx.reserve(64);
  sy.reserve(64);
  sz.reserve(64);
}

namespace {

/// One call of occluded_point_to_polygon, step by step: the shooter's pyramid from x, then per
/// occluder its clip to the blocking region and the subtraction of its shadow cone from the
/// visible pieces, then the kernel over the smaller of the visible or shadowed piece sets.
class ShadowClipper {
 public:
  ShadowClipper(const Vec3& x, const Vec3& n, const PolygonView& P, ShadowScratch& S, ShadowStats* stats)
      : x_(x), n_(n), P_(P), S(S), stats_(stats) {}

  /// The shooter relative to x: its plane at distance D from x (x sees its front when D > 0), and
  /// the side planes of its pyramid, which label P's edges and stay at the front of `planes`.
  /// False when x does not see P's front (nothing to occlude).
  bool pyramid() {
    const Vec3 NP = newell(P_);
    const double NP_len = length(NP);
    if (!(NP_len > 0)) return false;
    nP_ = NP / NP_len;
    Ring& start = S.work_in;
    start.clear();
    Vec3 mean;
    for (std::size_t k = 0; k < P_.count; ++k) {
      const Vec3 v{P_.x[k] - x_.x, P_.y[k] - x_.y, P_.z[k] - x_.z};
      push(start, v, {}, length(v));
      mean += v;
    }
    D_ = -dot(nP_, mean / static_cast<double>(P_.count));
    if (!(D_ > 0)) return false;
    S.planes.clear();
    S.plane_len.clear();
    for (std::size_t k = 0; k < P_.count; ++k) {
      // σ = −1: x sees P's front, so its corners run clockwise about the direction from x to P.
      start.m[k] = edge_plane(start.v[k], start.v[k + 1 == P_.count ? 0 : k + 1], -1.0);
      const double l = length(start.m[k]);
      if (l > 0) {
        S.planes.push_back(start.m[k]);
        S.plane_len.push_back(l);
      }
    }
    n_pyr_ = S.planes.size();
    S.pieces.clear();
    S.offs.assign(1, 0u);
    emit(start, S.pieces, S.offs);
    S.shadowed.clear();
    S.offs_shadowed.assign(1, 0u);
    return true;
  }

  /// Steps 1-2: occluder Q relative to x, clipped to the region that can block, in S.clip_a.
  /// False when nothing of it can block (edge-on, behind x's plane, beyond P's, outside the pyramid).
  bool clip_occluder(const PolygonView& Q) {
    if (Q.count < 3) return false;
    if (outside_region(Q)) return false;
    const Vec3 NQ = newell(Q);
    const double NQ_len = length(NQ);
    if (!(NQ_len > 0)) return false;
    const Vec3 nQ = NQ / NQ_len;
    // Step 1: the occluder relative to x, its edges labelled by their planes through x; it is
    // seen edge-on (and blocks nothing) when x lies in its plane.
    Ring& a = S.clip_a;
    Ring& b = S.clip_b;
    a.clear();
    Vec3 qm;
    double far = 0;
    for (std::size_t k = 0; k < Q.count; ++k) {
      const Vec3 v{Q.x[k] - x_.x, Q.y[k] - x_.y, Q.z[k] - x_.z};
      const double l = length(v);
      push(a, v, {}, l);
      qm += v;
      far = std::max(far, l);
    }
    const double dQ = dot(nQ, qm / static_cast<double>(Q.count));
    if (!(std::fabs(dQ) > st::kOnPlaneSine * far)) return false;
    const double sigma = dQ > 0 ? 1.0 : -1.0;  // the cone over Q is where σ·(v_k × v_{k+1})·y >= 0
    for (std::size_t k = 0; k < Q.count; ++k) a.m[k] = edge_plane(a.v[k], a.v[k + 1 == Q.count ? 0 : k + 1], sigma);

    // Step 2: clip to the region that can block — strictly in front of x's tangent plane, on
    // x's side of P's plane (a corner in that plane is kept), inside the pyramid over P. Each
    // clip labels its new edge with the cone side it bounds.
    // A new corner of the occluder where the plane of edge (i, j) (through x) meets the clip
    // plane cp·y = c: Cramer's rule on the three planes {Q's, the edge's, the clip's}, so its
    // precision is relative to its distance from x, not to the edge's length; interpolation
    // only when the three planes are nearly dependent (as for piece corners below).
    auto occluder_corner = [&](std::size_t i, std::size_t j, const Vec3& cp, double c) {
      const Vec3& me = a.m[i];
      const Vec3 ec = cross(me, cp);
      const double det = dot(nQ, ec), el = length(ec);
      if (!(el > st::kEdgeSine * length(me) * length(cp)) || !(std::fabs(det) > st::kGrazingSine * el))
        return lerp(a.v[i], a.v[j], S.side[i], S.side[j]);
      return (ec * dQ + cross(nQ, me) * c) / det;
    };
    auto clip = [&](const Vec3& label, const Vec3& cp, double c, auto&& value_and_band) {
      S.side.clear();
      bool any_pos = false, any_neg = false;
      for (std::size_t k = 0; k < a.size(); ++k) {
        const auto [val, band] = value_and_band(a.v[k], a.r[k]);
        S.side.push_back(snap(val, band));
        any_pos |= S.side.back() > 0;
        any_neg |= S.side.back() < 0;
      }
      if (!any_pos) return false;
      if (!any_neg) return true;  // wholly on the kept side: nothing to cut
      split(a, S.side, label, label, nullptr, b,
            [&](std::size_t i, std::size_t j) { return occluder_corner(i, j, cp, c); });
      std::swap(a, b);
      return a.size() >= 3;
    };
    const Vec3& n = n_;
    if (!clip(n, n, 0.0, [&](const Vec3& v, double r) { return std::pair{dot(n, v), st::kTangentSine * r}; }))
      return false;
    // The cone side through x and the line where Q's plane meets P's plane: in the pencil of the
    // two planes, dQ·nP + D·nQ passes through x, and σ orients it towards Q's part in front of P.
    const Vec3 nP = nP_;
    const double D = D_;
    const Vec3 on_P = (nP * dQ + nQ * D) * sigma;
    if (!clip(on_P, nP, -D, [&](const Vec3& v, double r) {
          return std::pair{dot(nP, v) + D, st::kShooterPlaneRel * D + st::kDotRoundingRel * r};
        }))
      return false;
    for (std::size_t j = 0; j < n_pyr_; ++j) {
      const Vec3 m = S.planes[j];
      const double band = st::kConeSideSine * S.plane_len[j];
      if (!clip(m, m, 0.0, [&](const Vec3& v, double r) { return std::pair{dot(m, v), band * r}; })) return false;
    }
    return true;
  }

  /// Step 3: the shadow cone's side planes are the clipped occluder's edge labels (appended
  /// after the pyramid's). False when it is seen edge-on after clipping (no solid angle).
  bool cone() {
    S.planes.resize(n_pyr_);
    S.plane_len.resize(n_pyr_);
    for (const Vec3& m : S.clip_a.m) {
      const double l = length(m);
      if (!(l > 0)) continue;  // an edge seen end-on
      S.planes.push_back(m);
      S.plane_len.push_back(l);
    }
    return S.planes.size() - n_pyr_ >= 3;
  }

  /// Step 4: subtract the cone from every visible piece. A piece wholly outside one side plane
  /// is kept as is; otherwise it is split side plane by side plane, the outer parts stay
  /// visible and what is left inside every side plane is in shadow. False when nothing is left.
  bool subtract_cone() {
    S.pieces_next.clear();
    S.offs_next.assign(1, 0u);
    for (std::size_t p = 0; p + 1 < S.offs.size(); ++p) {
      const auto lo = static_cast<std::ptrdiff_t>(S.offs[p]), hi = static_cast<std::ptrdiff_t>(S.offs[p + 1]);
      if (outside_cone(lo, hi)) {  // copied over untouched
        S.pieces_next.v.insert(S.pieces_next.v.end(), S.pieces.v.begin() + lo, S.pieces.v.begin() + hi);
        S.pieces_next.m.insert(S.pieces_next.m.end(), S.pieces.m.begin() + lo, S.pieces.m.begin() + hi);
        S.pieces_next.r.insert(S.pieces_next.r.end(), S.pieces.r.begin() + lo, S.pieces.r.begin() + hi);
        S.offs_next.push_back(static_cast<std::uint32_t>(S.pieces_next.size()));
        continue;
      }
      split_piece(lo, hi);
    }
    std::swap(S.pieces, S.pieces_next);
    std::swap(S.offs, S.offs_next);
    return S.offs.size() > 1;
  }

  /// Step 5: the kernel (x at the origin) over whichever set of pieces is smaller; the result is
  /// clamped to [0, F_un] against rounding.
  double visible_factor(double F_un) {
    if (S.offs_shadowed.size() < S.offs.size()) {
      const double F = F_un - sum_pieces(S.shadowed, S.offs_shadowed);
      if (F >= st::kComplementMinFraction * F_un) return std::min(F, F_un);
    }
    return std::clamp(sum_pieces(S.pieces, S.offs), 0.0, F_un);
  }

  bool cut = false;  // some piece was split

 private:
  /// Whether no corner of Q lies in front of one plane of the blocking region (x's tangent plane,
  /// P's plane, a pyramid side): every value <= 0 before snapping. Each clip keeps a polygon only
  /// if some snapped value is > 0, and the clips before it make corners on Q's edges (values <= 0
  /// up to rounding far below the snapping band), so such a Q is one clip_occluder rejects anyway:
  /// the same decision, found before any square root or construction.
  bool outside_region(const PolygonView& Q) const {
    const std::size_t c = Q.count;
    if (c > 8) return false;
    Vec3 v[8];
    for (std::size_t k = 0; k < c; ++k) v[k] = {Q.x[k] - x_.x, Q.y[k] - x_.y, Q.z[k] - x_.z};
    auto none_above = [&](auto&& value) {
      for (std::size_t k = 0; k < c; ++k)
        if (value(v[k]) > 0) return false;
      return true;
    };
    if (none_above([&](const Vec3& u) { return dot(n_, u); })) return true;
    if (none_above([&](const Vec3& u) { return dot(nP_, u) + D_; })) return true;
    for (std::size_t j = 0; j < n_pyr_; ++j) {
      const Vec3 m = S.planes[j];
      if (none_above([&](const Vec3& u) { return dot(m, u); })) return true;
    }
    return false;
  }

  /// Whether piece [lo, hi) lies wholly outside one of the cone's side planes.
  bool outside_cone(std::ptrdiff_t lo, std::ptrdiff_t hi) const {
    for (std::size_t j = n_pyr_; j < S.planes.size(); ++j) {
      const Vec3 m = S.planes[j];
      const double band = st::kConeSideSine * S.plane_len[j];
      bool any_pos = false;
      for (auto k = lo; k < hi && !any_pos; ++k) {
        const auto ku = static_cast<std::size_t>(k);
        any_pos = snap(dot(m, S.pieces.v[ku]), band * S.pieces.r[ku]) > 0;
      }
      if (!any_pos) return true;
    }
    return false;
  }

  /// A new corner of a piece: the ray where the plane of the edge it lies on meets the cutting
  /// plane, scaled onto P's plane — accurate relative to its own distance from x however long the
  /// edge. Interpolation only when the two planes are nearly parallel (then both are equally bad)
  /// or the ray grazes P's plane (kGrazingSine: its scale factor D / g would be rounding noise).
  Vec3 piece_corner(const Ring& in, std::size_t a, std::size_t b, const Vec3& cutm, double sa, double sb) const {
    const Vec3& me = in.m[a];
    const Vec3 d = cross(me, cutm);
    const double g = -dot(nP_, d), dl = length(d);
    if (!(dl > st::kEdgeSine * length(me) * length(cutm)) || !(std::fabs(g) > st::kGrazingSine * dl))
      return lerp(in.v[a], in.v[b], sa, sb);
    return d * (D_ / g);
  }

  /// Piece [lo, hi) cut side plane by side plane: the outer parts to pieces_next, the rest (if
  /// any) to the shadowed set.
  void split_piece(std::ptrdiff_t lo, std::ptrdiff_t hi) {
    Ring& in = S.work_in;
    in.v.assign(S.pieces.v.begin() + lo, S.pieces.v.begin() + hi);
    in.m.assign(S.pieces.m.begin() + lo, S.pieces.m.begin() + hi);
    in.r.assign(S.pieces.r.begin() + lo, S.pieces.r.begin() + hi);
    cut = true;
    for (std::size_t j = n_pyr_; j < S.planes.size(); ++j) {
      const Vec3 m = S.planes[j];
      const double band = st::kConeSideSine * S.plane_len[j];
      S.side.clear();
      bool pos = false, neg = false;
      for (std::size_t k = 0; k < in.size(); ++k) {
        const double s = snap(dot(m, in.v[k]), band * in.r[k]);
        pos |= s > 0;
        neg |= s < 0;
        S.side.push_back(s);
      }
      if (!pos) {  // the rest lies outside this side: visible after all
        emit(in, S.pieces_next, S.offs_next);
        return;
      }
      if (!neg) continue;
      split(in, S.side, m, m, &S.work_out, S.work_rest, [&](std::size_t i, std::size_t k) {
        return piece_corner(in, i, k, m, S.side[i], S.side[k]);
      });
      emit(S.work_out, S.pieces_next, S.offs_next);
      std::swap(in, S.work_rest);
      if (in.size() < 3) return;
    }
    emit(in, S.shadowed, S.offs_shadowed);
  }

  /// Σ of the kernel over the pieces, compensated (core's CompensatedSum).
  double sum_pieces(const Ring& R, const std::vector<std::uint32_t>& offs) {
    CompensatedSum sum;
    const Vec3 origin{0, 0, 0};
    for (std::size_t p = 0; p + 1 < offs.size(); ++p) {
      S.sx.clear();
      S.sy.clear();
      S.sz.clear();
      for (std::uint32_t k = offs[p]; k < offs[p + 1]; ++k) {
        S.sx.push_back(R.v[k].x);
        S.sy.push_back(R.v[k].y);
        S.sz.push_back(R.v[k].z);
      }
      sum.add(point_to_polygon(origin, n_, {S.sx.data(), S.sy.data(), S.sz.data(), S.sx.size()}));
    }
    if (stats_) stats_->pieces_summed += offs.size() - 1;
    return sum.value();
  }

  const Vec3& x_;
  const Vec3& n_;
  const PolygonView& P_;
  ShadowScratch& S;
  ShadowStats* stats_;
  Vec3 nP_;
  double D_ = 0;
  std::size_t n_pyr_ = 0;
};

}  // namespace

double occluded_point_to_polygon(const Vec3& x, const Vec3& n, const PolygonView& P,
                                 std::span<const PolygonView> occluders, ShadowScratch& S,
                                 ShadowStats* stats) {
  const double F_un = point_to_polygon(x, n, P);
  if (stats) stats->occluders_tested += occluders.size();
  if (!(F_un > 0) || occluders.empty()) return finish(stats, ShadowOutcome::Unoccluded, F_un);
  ShadowClipper c(x, n, P, S, stats);
  if (!c.pyramid()) return finish(stats, ShadowOutcome::Unoccluded, F_un);
  for (const PolygonView& Q : occluders) {
    if (!c.clip_occluder(Q)) continue;
    if (stats) ++stats->occluders_in_shaft;
    if (!c.cone()) continue;
    if (!c.subtract_cone()) return finish(stats, ShadowOutcome::Covered, 0.0);
  }
  if (!c.cut) return finish(stats, ShadowOutcome::Unoccluded, F_un);
  return finish(stats, ShadowOutcome::Partial, c.visible_factor(F_un));
}

namespace {

/// occluder_hides_pair's test for receiver points r[0..nr) with the receiver's unit normal nR.
bool hides(const Vec3* r, std::size_t nr, const Vec3& nR, const PolygonView& P, const PolygonView& Q, double min_margin) {
  if (P.count < 3 || Q.count < 3) return false;
  auto at = [](const PolygonView& p, std::size_t k) { return Vec3{p.x[k], p.y[k], p.z[k]}; };
  Vec3 lo = r[0], hi = lo;
  auto grow = [&](const Vec3& v) {
    lo = {std::min(lo.x, v.x), std::min(lo.y, v.y), std::min(lo.z, v.z)};
    hi = {std::max(hi.x, v.x), std::max(hi.y, v.y), std::max(hi.z, v.z)};
  };
  for (std::size_t k = 0; k < nr; ++k) grow(r[k]);
  for (const PolygonView* p : {&P, &Q})
    for (std::size_t k = 0; k < p->count; ++k) grow(at(*p, k));
  // On the scale the shaft slacks use (box diagonal + largest coordinate): 10x any of them.
  const double margin =
      std::max(st::kHideMarginRel * (length(hi - lo) + std::max(length(lo), length(hi))), min_margin);
  if (!(margin > 0)) return false;
  auto unit_normal = [&](const PolygonView& p, Vec3& u) {
    const Vec3 N = newell(p);
    const double l = length(N);
    if (!(l > 0)) return false;
    u = N / l;
    return true;
  };
  Vec3 nP, nQ;
  if (!unit_normal(P, nP) || !unit_normal(Q, nQ)) return false;
  // P in front of every receiver point's tangent plane, the receiver in front of P's plane.
  for (std::size_t a = 0; a < nr; ++a) {
    for (std::size_t k = 0; k < P.count; ++k)
      if (!(dot(nR, at(P, k) - r[a]) > margin)) return false;
    if (!(dot(nP, r[a] - at(P, 0)) > margin)) return false;
  }
  const Vec3 q0 = at(Q, 0);
  // Q's unit inward edge normals, once (the same values for every segment).
  constexpr std::size_t kLocalEdges = 16;
  Vec3 local[2 * kLocalEdges];
  std::vector<Vec3> heap(Q.count > kLocalEdges ? 2 * Q.count : 0);
  Vec3* e0s = Q.count > kLocalEdges ? heap.data() : local;
  Vec3* inwards = e0s + Q.count;
  for (std::size_t k = 0; k < Q.count; ++k) {
    const Vec3 e0 = at(Q, k), e1 = at(Q, k + 1 == Q.count ? 0 : k + 1);
    const Vec3 inward = cross(nQ, e1 - e0);  // Q's corners run counter-clockwise about nQ
    const double l = length(inward);
    if (!(l > 0)) return false;
    e0s[k] = e0;
    inwards[k] = inward / l;
  }
  for (std::size_t a = 0; a < nr; ++a) {
    const double hr = dot(nQ, r[a] - q0);
    for (std::size_t b = 0; b < P.count; ++b) {
      const Vec3 p = at(P, b);
      const double hp = dot(nQ, p - q0);
      // Both ends off Q's plane by the margin, on opposite sides.
      if (!((hr > margin && hp < -margin) || (hr < -margin && hp > margin))) return false;
      const Vec3 c = r[a] + (p - r[a]) * (hr / (hr - hp));  // where the segment meets Q's plane
      // Well inside both strict shaft planes (so the patches there are candidates, and kept).
      if (!(dot(nP, c - at(P, 0)) > margin) || !(dot(nR, c - r[a]) > margin)) return false;
      for (std::size_t k = 0; k < Q.count; ++k)
        if (!(dot(inwards[k], c - e0s[k]) > margin)) return false;
    }
  }
  return true;
}

}  // namespace

HidePretest::HidePretest(const PolygonView& Q) {
  if (Q.count < 3) return;
  const Vec3 N = newell(Q);
  const double l = length(N);
  if (!(l > 0)) return;
  nQ_ = N / l;  // as hides() computes them
  auto at = [&](std::size_t k) { return Vec3{Q.x[k], Q.y[k], Q.z[k]}; };
  q0_ = at(0);
  for (std::size_t k = 0; k < Q.count; ++k) {
    const Vec3 e0 = at(k), e1 = at(k + 1 == Q.count ? 0 : k + 1);
    const Vec3 inward = cross(nQ_, e1 - e0);
    const double il = length(inward);
    if (!(il > 0)) return;  // hides() refuses such a Q
    e0_.push_back(e0);
    inward_.push_back(inward / il);
  }
  ok_ = true;
}

bool HidePretest::may_hide_from(const PolygonView& P) const {
  if (!ok_ || P.count == 0) return false;
  // hides() needs |hp| > margin > 0 at every corner, all of one sign (opposite to the receiver's).
  bool all_pos = true, all_neg = true;
  for (std::size_t k = 0; k < P.count; ++k) {
    const double hp = dot(nQ_, Vec3{P.x[k], P.y[k], P.z[k]} - q0_);
    all_pos = all_pos && hp > 0;
    all_neg = all_neg && hp < 0;
  }
  return all_pos || all_neg;
}

bool HidePretest::may_hide(const Vec3& x, const Vec3& p) const {
  if (!ok_) return false;
  const double hr = dot(nQ_, x - q0_), hp = dot(nQ_, p - q0_);
  if (!((hr > 0 && hp < 0) || (hr < 0 && hp > 0))) return false;
  const Vec3 c = x + (p - x) * (hr / (hr - hp));
  for (std::size_t k = 0; k < e0_.size(); ++k)
    if (!(dot(inward_[k], c - e0_[k]) > 0)) return false;
  return true;
}

bool occluder_hides_point(const Vec3& x, const Vec3& n, const PolygonView& P, const PolygonView& Q, double min_margin_m) {
  return hides(&x, 1, n, P, Q, min_margin_m);
}

HideTest::HideTest(const PolygonView& P, const PolygonView& Q) : P_(P), Q_(Q) {
  if (P.count < 3 || Q.count < 3) return;
  if (P.count > kMaxP || Q.count > kMaxQ) {
    fallback_ = ok_ = true;
    return;
  }
  auto at = [](const PolygonView& p, std::size_t k) { return Vec3{p.x[k], p.y[k], p.z[k]}; };
  lo_ = hi_ = at(P, 0);
  for (const PolygonView* p : {&P, &Q})
    for (std::size_t k = 0; k < p->count; ++k) {
      const Vec3 v = at(*p, k);
      lo_ = {std::min(lo_.x, v.x), std::min(lo_.y, v.y), std::min(lo_.z, v.z)};
      hi_ = {std::max(hi_.x, v.x), std::max(hi_.y, v.y), std::max(hi_.z, v.z)};
    }
  const Vec3 NP = newell(P), NQ = newell(Q);
  const double lp = length(NP), lq = length(NQ);
  if (!(lp > 0) || !(lq > 0)) return;
  nP_ = NP / lp;
  nQ_ = NQ / lq;
  p0_ = at(P, 0);
  q0_ = at(Q, 0);
  np_ = static_cast<std::uint8_t>(P.count);
  nq_ = static_cast<std::uint8_t>(Q.count);
  for (std::size_t b = 0; b < P.count; ++b) {
    p_[b] = at(P, b);
    hp_[b] = dot(nQ_, p_[b] - q0_);
  }
  for (std::size_t k = 0; k < Q.count; ++k) {
    const Vec3 e0 = at(Q, k), e1 = at(Q, k + 1 == Q.count ? 0 : k + 1);
    const Vec3 inward = cross(nQ_, e1 - e0);
    const double l = length(inward);
    if (!(l > 0)) return;
    e0_[k] = e0;
    inward_[k] = inward / l;
  }
  ok_ = true;
}

bool HideTest::hides(const Vec3& x, const Vec3& n, double min_margin) const {
  if (!ok_) return false;
  if (fallback_) return occluder_hides_point(x, n, P_, Q_, min_margin);
  // hides() for the one point x: the same box, margin and tests (cheapest first).
  const Vec3 lo{std::min(lo_.x, x.x), std::min(lo_.y, x.y), std::min(lo_.z, x.z)};
  const Vec3 hi{std::max(hi_.x, x.x), std::max(hi_.y, x.y), std::max(hi_.z, x.z)};
  const double margin =
      std::max(st::kHideMarginRel * (length(hi - lo) + std::max(length(lo), length(hi))), min_margin);
  if (!(margin > 0)) return false;
  const double hr = dot(nQ_, x - q0_);
  if (!(hr > margin || hr < -margin)) return false;
  if (!(dot(nP_, x - p0_) > margin)) return false;
  for (std::size_t b = 0; b < np_; ++b) {
    if (!(dot(n, p_[b] - x) > margin)) return false;
    const double hp = hp_[b];
    if (!((hr > margin && hp < -margin) || (hr < -margin && hp > margin))) return false;
    const Vec3 c = x + (p_[b] - x) * (hr / (hr - hp));
    for (std::size_t k = 0; k < nq_; ++k)
      if (!(dot(inward_[k], c - e0_[k]) > margin)) return false;
    if (!(dot(nP_, c - p0_) > margin) || !(dot(n, c - x) > margin)) return false;
  }
  return true;
}

bool occluder_hides_points(std::span<const Vec3> x, const Vec3& n, const PolygonView& P, const PolygonView& Q,
                           double min_margin_m) {
  return !x.empty() && hides(x.data(), x.size(), n, P, Q, min_margin_m);
}

bool occluder_hides_pair(const PolygonView& R, const PolygonView& P, const PolygonView& Q) {
  if (R.count < 3 || R.count > 64) return false;
  Vec3 r[64];
  for (std::size_t k = 0; k < R.count; ++k) r[k] = {R.x[k], R.y[k], R.z[k]};
  const Vec3 N = newell(R);
  const double l = length(N);
  if (!(l > 0)) return false;
  // Every point of R has R's plane as its tangent plane; by convexity its corners stand for it.
  return hides(r, R.count, N / l, P, Q, 0.0);
}

}  // namespace cellrad::solver
