// Interaction lists (LOOP2): the row builds, their budget and arena, and the reverse-pair table.
#include <cellrad/solver/occluded_form_factor.h>
#include <cellrad/solver/progressive.h>
#include <cellrad/solver/visibility.h>
#include <cellrad/solver/tolerances.h>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <new>
#include <numeric>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>
#if defined(__x86_64__) || defined(__i386__)
#include <x86intrin.h>
#endif

#include "coupling.h"
#include "shadow/shadow_tolerances.h"
#include "facing.h"

namespace cellrad::solver {

namespace {

/// A cgroup's memory limit in bytes (v2 `memory.max`, v1 `memory.limit_in_bytes` of the
/// process's own group), or 0 when there is none or it cannot be read.
double cgroup_memory_limit() {
  std::ifstream self("/proc/self/cgroup");
  std::string line;
  while (std::getline(self, line)) {
    // "0::/path" (v2) or "N:memory:/path" (v1).
    const auto a = line.find(':'), b = line.find(':', a + 1);
    if (a == std::string::npos || b == std::string::npos) continue;
    const std::string controllers = line.substr(a + 1, b - a - 1), path = line.substr(b + 1);
    const char* file = controllers.empty() ? "/sys/fs/cgroup%s/memory.max"
                       : controllers.find("memory") != std::string::npos ? "/sys/fs/cgroup/memory%s/memory.limit_in_bytes"
                                                                          : nullptr;
    if (!file) continue;
    char name[4096];
    std::snprintf(name, sizeof name, file, path == "/" ? "" : path.c_str());
    std::ifstream in(name);
    std::string v;
    if (in >> v && v != "max") {
      const double x = std::strtod(v.c_str(), nullptr);
      if (x > 0 && x < 1e18) return x;  // v1 writes ~2^63 for "no limit"
    }
  }
  return 0;
}

}  // namespace

double memory_limit_bytes() {
  double limit = double(::sysconf(_SC_PHYS_PAGES)) * double(::sysconf(_SC_PAGESIZE));
  if (!(limit > 0)) limit = 4.0 * (1u << 30);
  for (int which : {RLIMIT_AS, RLIMIT_DATA}) {
    rlimit rl{};
    if (::getrlimit(which, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY) limit = std::min(limit, double(rl.rlim_cur));
  }
  if (const double cg = cgroup_memory_limit(); cg > 0) limit = std::min(limit, cg);
  return limit;
}

double default_cache_mb() { return memory_limit_bytes() / 4 / (1024.0 * 1024.0); }

namespace detail {

namespace {
// Anonymous memory: zero pages until written, so resident memory grows with the rows built
// (m/4 bytes each), not with the m²/4 reserved.
std::uint64_t* map_zeroed(std::size_t bytes) {
  void* p = ::mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) throw std::bad_alloc();
  // Huge pages only for a small table: a row's first write makes its whole 2 MiB page resident,
  // which for a large one is much of the table after a few rows (measured: peak RSS 472 MB for
  // largeroom_model_x10 after 1000 rows on huge pages, 139 MB on 4 KiB pages).
  constexpr std::size_t kHugeTableMax = std::size_t{64} << 20;
#ifdef MADV_HUGEPAGE
  if (bytes <= kHugeTableMax) ::madvise(p, bytes, MADV_HUGEPAGE);
#endif
  return static_cast<std::uint64_t*>(p);
}
std::size_t pair_bytes(std::uint32_t m) { return std::max<std::size_t>(1, PairVisibility::bytes_for(m)); }
}  // namespace

PairVisibility::PairVisibility(std::uint32_t begin, std::uint32_t m)
    : begin_(begin), words_((m + 31) / 32), bits_(map_zeroed(pair_bytes(m)), Free{pair_bytes(m)}) {}

void PairVisibility::Free::operator()(std::uint64_t* p) const { ::munmap(p, bytes); }

namespace {
/// Occluder sets up to this size are not queried through their BVH: every occluder is a
/// candidate of every group and the penumbra box test alone filters them (Cornell box: 10 faces);
/// their blockers' polygons keep their own penumbra planes (tighter; the per-blocker decisions
/// pay only for many polygons: Cornell box --patch-size 0.06, 1.134 G instructions with the
/// blocker's planes against 1.121 G for main's per-polygon planes).
constexpr std::size_t kDirectOccluders = 32;
}  // namespace

RowBuilder::RowBuilder(const partition::FrozenScene& s, double cache_mb, bool reuse_rays, const OccluderSet* shadows)
    : s_(s), plane_eps_(tol::kPlaneSideRel * s.diagonal), ray_offset_(tol::kRayOffsetRel * s.diagonal),
      budget_bytes_(static_cast<std::uint64_t>((cache_mb < 0 ? default_cache_mb() : cache_mb) * 1024.0 * 1024.0)),
      reuse_rays_(reuse_rays && !shadows), shadows_(shadows) {}

void ShooterOccluders::use(const OccluderSet& s, std::uint32_t i) {
  if (set_id == s.id() && shooter == i) return;
  if (set_id != s.id()) {
    slot.assign(s.size(), -1);
    touched.clear();
    bslot.assign(s.blockers(), -1);
    btouched.clear();
  }
  for (const auto o : touched) slot[o] = -1;
  touched.clear();
  for (const auto b : btouched) bslot[b] = -1;
  share = s.size() > kDirectOccluders;
  btouched.clear();
  bplanes.clear();
  info.clear();
  planes.clear();
  hide.clear();
  set = &s;
  set_id = s.id();
  shooter = i;
}

const ShooterOccluders::Info* ShooterOccluders::compute(std::uint32_t o, const PolygonView& S, const Vec3& nS,
                                                        const Vec3& cS, double plane_eps) {
  std::int32_t& k = slot[o];
  {
    touched.push_back(o);
    auto b = static_cast<std::uint32_t>(planes.size());
    auto e = b;
    bool can_block = false;
    if (const std::int32_t bl = share ? set->blocker_of(o) : -1; bl >= 0) {
      // A blocker's polygon takes the blocker's planes (built once for all of them): a looser
      // bound than its own, but valid for it (penumbra.cpp), and any extra polygon it lets through
      // is a back facet drop_back_facets removes or one the clip finds no shadow of.
      const PolygonView q = set->polygon(o);
      bool front = false;
      for (std::size_t c = 0; c < q.count && !front; ++c) front = dot(nS, Vec3{q.x[c], q.y[c], q.z[c]} - cS) > plane_eps;
      std::span<const SidePlane> pl;
      if (front && blocker_planes(bl, S, nS, cS, plane_eps, pl)) {
        can_block = true;
        b = static_cast<std::uint32_t>(pl.data() - planes.data());
        e = b + static_cast<std::uint32_t>(pl.size());
      }
    } else {
      can_block = penumbra_planes(S, nS, cS, set->polygon(o), plane_eps, planes);
      e = static_cast<std::uint32_t>(planes.size());
    }
    if (!can_block) {
      k = -2;
    } else {
      k = static_cast<std::int32_t>(info.size());
      // Its umbra test is built when a receiver first needs it (umbra_hides).
      const std::int32_t h = set->pretest(o).may_hide_from(S) ? -2 : -1;
      info.push_back({b, e, h});
    }
  }
  return k < 0 ? nullptr : &info[static_cast<std::size_t>(k)];
}

bool ShooterOccluders::blocker_planes(std::int32_t b, const PolygonView& S, const Vec3& nS, const Vec3& cS,
                                      double plane_eps, std::span<const SidePlane>& out) {
  std::int32_t& k = bslot[static_cast<std::size_t>(b)];
  if (k == -1) {
    btouched.push_back(static_cast<std::uint32_t>(b));
    const auto p0 = static_cast<std::uint32_t>(planes.size());
    if (!blocker_penumbra_planes(S, nS, cS, set->blocker_corners(b), set->blocker_edges(b), set->blocker_normals(b),
                                 plane_eps, planes)) {
      k = -2;
    } else {
      k = static_cast<std::int32_t>(bplanes.size());
      bplanes.push_back({p0, static_cast<std::uint32_t>(planes.size())});
    }
  }
  if (k < 0) return false;
  const auto& r = bplanes[static_cast<std::size_t>(k)];
  out = {planes.data() + r[0], r[1] - r[0]};
  return true;
}

bool ShooterOccluders::umbra_hides(std::uint32_t o, const PolygonView& S, const Vec3& x, const Vec3& n,
                                   double margin_m) {
  Info& in = info[static_cast<std::size_t>(slot[o])];
  if (in.hide == -1) return false;
  if (in.hide == -2) {
    in.hide = static_cast<std::int32_t>(hide.size());
    hide.emplace_back(S, set->polygon(o));
  }
  return hide[static_cast<std::size_t>(in.hide)].hides(x, n, margin_m);
}

namespace {

using Clock = std::chrono::steady_clock;
// Per-pair stage times are read from the CPU's time-stamp counter where there is one (a few ns a
// read; steady_clock through a VM's kvm-clock cost ~30 ns, ~10 % of the Cornell box's exact
// solve at two reads per pair), in ticks, and scaled to seconds per block by the block's
// steady-clock time (timed_in_ticks). Elsewhere steady_clock's own count stands in for ticks.
using Tick = std::uint64_t;
Tick now_ticks() {
#if defined(__x86_64__) || defined(__i386__)
  return __rdtsc();
#else
  return static_cast<Tick>(Clock::now().time_since_epoch().count());
#endif
}
double since(Tick t0) { return static_cast<double>(now_ticks() - t0); }

/// Runs body(loc) with a fresh SolveStats whose stage times it fills in ticks (since()), then adds
/// loc into st with those times scaled to seconds by the call's steady-clock time.
template <class Body>
void timed_in_ticks(SolveStats& st, Body&& body) {
  SolveStats loc;
  const auto w0 = Clock::now();
  const Tick k0 = now_ticks();
  body(loc);
  const double ticks = static_cast<double>(now_ticks() - k0);
  const double wall = std::chrono::duration<double>(Clock::now() - w0).count();
  const double scale = ticks > 0 ? wall / ticks : 0.0;
  for (double* t : {&loc.shadow_group_s, &loc.shadow_empty_s, &loc.shadow_unoccluded_s, &loc.shadow_covered_s,
                    &loc.shadow_partial_s})
    *t *= scale;
  add_shadow_counts(st, loc);
}
constexpr std::uint32_t kNoOccluder = 0xffffffffu;
/// Receivers per sub-group of a group of 64 (its own box test of the group's occluders).
constexpr std::size_t kShadowSubgroup = 8;
/// How far (m) a point must lie on the shooter's side of a penumbra plane to drop the occluder.
double penumbra_slack(const partition::FrozenScene& s) { return shadow_tol::kPenumbraSlackRel * s.diagonal; }

/// The pair (receiver j: centroid x, normal n) against the candidate occluders `ids` (ascending,
/// each with bounds in sc.vol for this shooter): those whose penumbra holds x and that have a
/// corner strictly (by plane_eps, the facing decisions' band) in front of x's tangent plane go
/// to the clip, unless one of them hides the shooter from x with a margin (Covered, no clip).
double fv_of_occluders(const OccluderSet& occ, std::span<const std::uint32_t> ids, const Vec3& x, const Vec3& n,
                       const PolygonView& poly, double F, double plane_eps, double slack, PairShadowScratch& sc,
                       SolveStats& st, Tick t0, std::uint32_t* hider = nullptr) {
  const Vec3 p0{poly.x[0], poly.y[0], poly.z[0]};
  auto& occluders = sc.pair.occluders;
  auto& ids_kept = sc.pair.occluder_ids;
  occluders.clear();
  ids_kept.clear();
  // The occluder that hid the previous receiver first (neighbours are mostly hidden by the same
  // one): any occluder hiding the shooter settles the pair as Covered, whichever is found.
  if (hider && *hider != kNoOccluder) {
    const auto& in = sc.vol.info[static_cast<std::size_t>(sc.vol.slot[*hider])];
    if (in.hide != -1 && occ.pretest(*hider).may_hide(x, p0) && sc.vol.umbra_hides(*hider, poly, x, n, 2 * plane_eps)) {
      st.shadow_occluders += 1;
      ++st.shadow_covered;
      st.shadow_covered_s += since(t0);
      return 0.0;
    }
  }
  std::int32_t last_blocker = -1;  // a blocker's polygons share its planes: its answer once
  bool last_outside = false;
  for (const std::uint32_t o : ids) {
    const auto& in = sc.vol.info[static_cast<std::size_t>(sc.vol.slot[o])];
    if (const std::int32_t b = sc.vol.share ? occ.blocker_of(o) : -1; b >= 0) {
      if (b != last_blocker) {
        last_blocker = b;
        last_outside = outside_penumbra(sc.vol.planes_of(in), x, slack);
      }
      if (last_outside) continue;
    } else if (outside_penumbra(sc.vol.planes_of(in), x, slack)) {
      continue;
    }
    const PolygonView q = occ.polygon(o);
    bool front_r = false;
    for (std::size_t c = 0; c < q.count && !front_r; ++c) front_r = dot(n, Vec3{q.x[c], q.y[c], q.z[c]} - x) > plane_eps;
    if (!front_r) continue;
    // In O's umbra: O hides all of the shooter from x with a margin, so the clip would end
    // Covered (0) once O is subtracted (occluder_hides_point).
    if (in.hide != -1 && occ.pretest(o).may_hide(x, p0) && sc.vol.umbra_hides(o, poly, x, n, 2 * plane_eps)) {
      if (hider) *hider = o;
      st.shadow_occluders += occluders.size() + 1;
      ++st.shadow_covered;
      st.shadow_covered_s += since(t0);
      return 0.0;
    }
    occluders.push_back(q);
    ids_kept.push_back(o);
  }
  if (occluders.empty()) {
    ++st.shadow_empty_shaft;
    st.shadow_empty_s += since(t0);
    return F;
  }
  // A convex blocker's facets that face away from x add nothing to its shadow (convex_blockers.cpp).
  occ.drop_back_facets(x, poly, ids_kept, occluders);
  if (occluders.empty()) {  // what the clip would have found: no shadow of positive area
    ++st.shadow_unoccluded;
    st.shadow_unoccluded_s += since(t0);
    return F;
  }
  // A blocker that hides the shooter as a whole (at a box's edge no single facet does).
  for (std::size_t k = 0; k < ids_kept.size(); ++k)
    if (const std::int32_t b = occ.blocker_of(ids_kept[k]);
        b >= 0 && (k == 0 || occ.blocker_of(ids_kept[k - 1]) != b) && occ.blocker_hides(b, x, poly, 2 * plane_eps)) {
      st.shadow_occluders += occluders.size();
      ++st.shadow_covered;
      st.shadow_covered_s += since(t0);
      return 0.0;
    }
  ShadowStats one;
  const double fv = occluded_point_to_polygon(x, n, poly, occluders, sc.pair.shadow, &one);
  st.shadow_occluders += occluders.size();
  const double dt = since(t0);
  switch (one.last) {
    case ShadowOutcome::Unoccluded: ++st.shadow_unoccluded; st.shadow_unoccluded_s += dt; return F;  // the kernel's value
    case ShadowOutcome::Covered: ++st.shadow_covered; st.shadow_covered_s += dt; return 0.0;
    case ShadowOutcome::Partial: ++st.shadow_partial; st.shadow_partial_s += dt; return fv;
  }
  return fv;
}

}  // namespace

double exact_shadow_fv(const partition::FrozenScene& s, const OccluderSet& occ, std::uint32_t j, std::uint32_t i,
                       const PolygonView& poly, double F, double plane_eps, PairShadowScratch& sc, SolveStats& st) {
  double fv = F;
  timed_in_ticks(st, [&](SolveStats& loc) {
    const Tick t0 = now_ticks();
    const Vec3 x = s.centroid(j), n = s.normal(j), ci = s.centroid(i), ni = s.normal(i);
    point_shaft(x, n, poly, sc.pair.shaft);
    occ.candidates(sc.pair.shaft, sc.pair.candidates, sc.units);
    sc.vol.use(occ, i);
    std::erase_if(sc.pair.candidates, [&](std::uint32_t o) { return !sc.vol.get(o, poly, ni, ci, plane_eps); });
    fv = fv_of_occluders(occ, sc.pair.candidates, x, n, poly, F, plane_eps, penumbra_slack(s), sc, loc, t0);
  });
  return fv;
}

void exact_shadow_block(const partition::FrozenScene& s, const OccluderSet& occ, std::uint32_t i,
                        const PolygonView& poly, const std::uint32_t* idx, const double* F, std::size_t m,
                        double plane_eps, BlockShadowScratch& sc, SolveStats& st_total, double* fv) {
  timed_in_ticks(st_total, [&](SolveStats& st) {
    // Groups of kShadowGroup consecutive receivers (neighbours in the patch order, so their box
    // and shaft stay thin): one shaft query per group.
    constexpr std::size_t kShadowGroup = 64;
    const double slack = penumbra_slack(s);
    const Vec3 ci = s.centroid(i), ni = s.normal(i);
    sc.pair.vol.use(occ, i);
    // Sets of up to kDirectOccluders skip the BVH. (One query per block of 256 receivers instead
    // of one per group of 64 was tried: largeroom_model --patch-size 0.7, 21.1 s against 20.6 s
    // user, no gain.)
    const bool direct = occ.size() <= kDirectOccluders;
    std::size_t g[kShadowGroup];
    // A new blocker count (another occluder set on this thread): the marks restart, and so does the
    // list of those set, whose indices belong to the old set (reset_blockers would write past the end).
    if (sc.blocker_out.size() != occ.blockers()) {
      sc.blocker_out.assign(occ.blockers(), 0);
      sc.blockers_seen.clear();
    }
    // Whether the box [blo, bhi] lies outside blocker b's penumbra, once per box and blocker.
    auto blocker_outside = [&](std::int32_t b, const Vec3& blo, const Vec3& bhi) {
      std::int8_t& d = sc.blocker_out[static_cast<std::size_t>(b)];
      if (d == 0) {
        sc.blockers_seen.push_back(b);
        std::span<const SidePlane> pl;
        d = !sc.pair.vol.blocker_planes(b, poly, ni, ci, plane_eps, pl) || box_outside_penumbra(pl, blo, bhi, slack) ? 1 : 2;
      }
      return d == 1;
    };
    // Whether occluder o can block the shooter and its penumbra may reach the box [blo, bhi]: a
    // blocker's polygon by the blocker's planes first (the node test of the occluder hierarchy:
    // it drops nothing their own planes would keep, penumbra.cpp; a polygon of a blocker has the
    // blocker's planes, so the blocker's answer is its own), then its own bounds (got once per
    // shooter).
    auto reaches = [&](std::uint32_t o, const Vec3& blo, const Vec3& bhi) {
      auto& vol = sc.pair.vol;
      if (const std::int32_t b = vol.share ? occ.blocker_of(o) : -1; b >= 0)
        return !blocker_outside(b, blo, bhi) && vol.get(o, poly, ni, ci, plane_eps);
      const auto* in = vol.get(o, poly, ni, ci, plane_eps);
      return in && !box_outside_penumbra(vol.planes_of(*in), blo, bhi, slack);
    };
    auto reset_blockers = [&] {
      for (const std::int32_t b : sc.blockers_seen) sc.blocker_out[static_cast<std::size_t>(b)] = 0;
      sc.blockers_seen.clear();
    };
    for (std::size_t k0 = 0; k0 < m;) {
      sc.x.clear();
      sc.n.clear();
      std::size_t count = 0;
      for (; k0 < m && count < kShadowGroup; ++k0)
        if (F[k0] > 0) {
          g[count++] = k0;
          sc.x.push_back(s.centroid(idx[k0]));
          sc.n.push_back(s.normal(idx[k0]));
        }
      if (count == 0) break;
      const auto t_group = now_ticks();
      if (direct) {
        sc.candidates.resize(occ.size());
        std::iota(sc.candidates.begin(), sc.candidates.end(), 0u);
      } else {
        points_shaft(sc.x, sc.n, poly, sc.shaft);
        occ.candidates(sc.shaft, sc.candidates, sc.units);
      }
      // Of those, the occluders that can block the shooter and whose penumbra may reach the
      // group's box (a box wholly on the shooter's side of one separating plane is outside it).
      sc.kept.clear();
      Vec3 lo = sc.x[0], hi = sc.x[0];
      for (const Vec3& p : sc.x) {
        lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
        hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
      }
      reset_blockers();
      for (const std::uint32_t o : sc.candidates)
        if (reaches(o, lo, hi)) sc.kept.push_back(o);
      if (sc.kept.empty()) {  // no pair of the group has a candidate: the kernel's F each
        st.shadow_empty_shaft += count;
        for (std::size_t q = 0; q < count; ++q) fv[g[q]] = F[g[q]];
        st.shadow_group_s += since(t_group);
        continue;
      }
      st.shadow_group_s += since(t_group);
      std::uint32_t hider = kNoOccluder;
      const auto t0 = now_ticks();
      fv[g[0]] = fv_of_occluders(occ, sc.kept, sc.x[0], sc.n[0], poly, F[g[0]], plane_eps, slack, sc.pair, st, t0, &hider);
      if (hider != kNoOccluder && count > 1 && std::all_of(sc.n.begin(), sc.n.end(), [&](const Vec3& v) {
            return v.x == sc.n[0].x && v.y == sc.n[0].y && v.z == sc.n[0].z;
          })) {
        // The first receiver lies in an occluder's umbra: when the group's box does too (all its
        // receivers on planes of one normal), every pair of the group is Covered.
        const Vec3 box[8] = {{lo.x, lo.y, lo.z}, {hi.x, lo.y, lo.z}, {lo.x, hi.y, lo.z}, {hi.x, hi.y, lo.z},
                             {lo.x, lo.y, hi.z}, {hi.x, lo.y, hi.z}, {lo.x, hi.y, hi.z}, {hi.x, hi.y, hi.z}};
        if (occluder_hides_points(box, sc.n[0], poly, occ.polygon(hider), 2 * plane_eps)) {
          for (std::size_t q = 1; q < count; ++q) fv[g[q]] = 0.0;
          st.shadow_covered += count - 1;
          st.shadow_occluders += count - 1;
          st.shadow_covered_s += since(t0);
          continue;
        }
      }
      // Sub-groups of kShadowSubgroup receivers: the group's occluders filtered again by the
      // sub-group's box, so that each receiver tests only those whose penumbra may reach near it.
      for (std::size_t a = 0; a < count; a += kShadowSubgroup) {
        const std::size_t b = std::min(count, a + kShadowSubgroup);
        const auto t_sub = now_ticks();
        Vec3 slo = sc.x[a], shi = sc.x[a];
        for (std::size_t q = a + 1; q < b; ++q) {
          slo = {std::min(slo.x, sc.x[q].x), std::min(slo.y, sc.x[q].y), std::min(slo.z, sc.x[q].z)};
          shi = {std::max(shi.x, sc.x[q].x), std::max(shi.y, sc.x[q].y), std::max(shi.z, sc.x[q].z)};
        }
        sc.sub.clear();
        reset_blockers();
        for (const std::uint32_t o : sc.kept)
          if (reaches(o, slo, shi)) sc.sub.push_back(o);
        st.shadow_group_s += since(t_sub);
        for (std::size_t q = std::max<std::size_t>(a, 1); q < b; ++q) {
          const std::size_t k = g[q];
          fv[k] = fv_of_occluders(occ, sc.sub, sc.x[q], sc.n[q], poly, F[k], plane_eps, slack, sc.pair, st,
                                  now_ticks(), &hider);
        }
      }
    }
  });
}

}  // namespace detail

Expected<std::vector<double>> exact_shadow_coupling(const partition::FrozenScene& s) {
  auto bvh = detail::occluder_bvh(s);
  if (!bvh) return bvh.error();
  const std::size_t N = s.size();
  const auto n32 = static_cast<std::uint32_t>(N);
  const double plane_eps = tol::kPlaneSideRel * s.diagonal;
  std::vector<double> M(N * N, 0.0);
  // Row by row as RowBuilder::build_many computes them (the same block factors and shadow blocks).
  tbb::parallel_for(std::uint32_t{0}, n32, [&](std::uint32_t i) {
    static thread_local detail::BlockShadowScratch sc;
    SolveStats st;
    const Vec3 ci = s.centroid(i), ni = s.normal(i);
    const auto poly = detail::polygon_of(s, i);
    for (std::uint32_t b0 = 0; b0 < n32; b0 += 256) {
      const std::uint32_t b1 = std::min(n32, b0 + 256);
      std::uint8_t cls[256];
      std::uint32_t idx[256];
      double F[256], fv[256];
      const std::size_t m = detail::block_factors(s, b0, b1, i, ci, ni, poly, plane_eps, cls, idx, F);
      detail::exact_shadow_block(s, *bvh, i, poly, idx, F, m, plane_eps, sc, st, fv);
      for (std::size_t k = 0; k < m; ++k)
        if (F[k] > 0) M[std::size_t{idx[k]} * N + i] = fv[k];
    }
  });
  return M;
}

namespace detail {

std::uint64_t RowBuilder::pair_table_bytes(std::uint32_t begin, std::uint32_t end) const {
  const auto it = pairs_.find(begin);
  return it == pairs_.end() || !it->second ? 0 : PairVisibility::bytes_for(end - begin);
}

PairVisibility* RowBuilder::pairs_for(std::uint32_t begin, std::uint32_t end, SolveStats& stats) {
  if (!reuse_rays_) return nullptr;
  auto it = pairs_.find(begin);
  if (it == pairs_.end()) {
    const std::uint64_t bytes = PairVisibility::bytes_for(end - begin);
    const bool fits = claim(bytes);
    if (fits) {
      pair_bytes_ += bytes;
      stats.pair_table_bytes = pair_bytes_;
    }
    it = pairs_.emplace(begin, fits ? std::make_unique<PairVisibility>(begin, end - begin) : nullptr).first;
  }
  return it->second.get();
}

std::size_t block_factors(const partition::FrozenScene& s, std::uint32_t b0, std::uint32_t b1, std::uint32_t skip,
                          const Vec3& ci, const Vec3& ni, const PolygonView& poly, double plane_eps, std::uint8_t* cls,
                          std::uint32_t* idx, double* F) {
  classify_receivers({s.cx.data() + b0, s.cy.data() + b0, s.cz.data() + b0, s.nx.data() + b0, s.ny.data() + b0,
                      s.nz.data() + b0, b1 - b0},
                     ci, ni, poly, plane_eps, cls);
  if (skip >= b0 && skip < b1) cls[skip - b0] = 0;
  alignas(32) double px[256], py[256], pz[256], qx[256], qy[256], qz[256];
  std::size_t m = 0;
  for (std::uint32_t j = b0; j < b1; ++j) {
    if ((cls[j - b0] & kFacingMask) != kFacingWhole) continue;
    idx[m] = j;
    px[m] = s.cx[j]; py[m] = s.cy[j]; pz[m] = s.cz[j];
    qx[m] = s.nx[j]; qy[m] = s.ny[j]; qz[m] = s.nz[j];
    ++m;
  }
  point_to_polygon_unclipped(poly, {px, py, pz, qx, qy, qz, m}, F);
  for (std::uint32_t j = b0; j < b1; ++j) {
    if ((cls[j - b0] & kFacingMask) != kFacingClipped) continue;
    idx[m] = j;
    F[m] = point_to_polygon(s.centroid(j), s.normal(j), poly);
    ++m;
  }
  return m;
}

const std::vector<RowBuilder::BlockBound>& RowBuilder::bounds_for(std::uint32_t begin, std::uint32_t end) {
  auto it = bounds_.find(begin);
  if (it != bounds_.end()) return it->second;
  std::vector<BlockBound> out((end - begin + 255) / 256);
  for (std::size_t blk = 0; blk < out.size(); ++blk) {
    const std::uint32_t b0 = begin + static_cast<std::uint32_t>(blk * 256);
    const std::uint32_t b1 = std::min<std::uint32_t>(end, b0 + 256);
    BlockBound& b = out[blk];
    b.lo = b.hi = s_.centroid(b0);
    b.n = s_.normal(b0);
    b.spread = 0;
    b.min_nc = dot(b.n, s_.centroid(b0));
    for (std::uint32_t j = b0; j < b1; ++j) {
      const Vec3 c = s_.centroid(j);
      b.lo = {std::min(b.lo.x, c.x), std::min(b.lo.y, c.y), std::min(b.lo.z, c.z)};
      b.hi = {std::max(b.hi.x, c.x), std::max(b.hi.y, c.y), std::max(b.hi.z, c.z)};
      b.spread = std::max(b.spread, length(s_.normal(j) - b.n));
      b.min_nc = std::min(b.min_nc, dot(b.n, c));
    }
  }
  return bounds_.emplace(begin, std::move(out)).first->second;
}

bool RowBuilder::block_faces_away(const BlockBound& b, const Vec3& ci, const Vec3& ni, const PolygonView& poly) const {
  // facing() needs dot(ni, cj − ci) > eps and some corner v with dot(nj, v − cj) > eps. The
  // bounds below exceed every receiver's value by more than its rounding (≤ 1e-15 diag against
  // margins of eps/4 = 2.5e-11 diag), so a skipped block has no receiver facing() accepts:
  // skipping changes no result. (About 15% of the blocks of the data scenes' rows.)
  const double margin = 0.25 * plane_eps_;
  const double front = std::max(ni.x * b.lo.x, ni.x * b.hi.x) + std::max(ni.y * b.lo.y, ni.y * b.hi.y) +
                       std::max(ni.z * b.lo.z, ni.z * b.hi.z) - dot(ni, ci);
  if (front <= plane_eps_ - margin) return true;  // the whole block is behind the shooter's plane
  // A common normal (to within spread·diag ≤ margin): n_j·(v − c_j) ≤ n·v − n·c_j + spread·diag.
  if (b.spread * s_.diagonal > margin) return false;
  double nv = -INFINITY;
  for (std::size_t k = 0; k < poly.count; ++k) nv = std::max(nv, b.n.x * poly.x[k] + b.n.y * poly.y[k] + b.n.z * poly.z[k]);
  return nv - b.min_nc + b.spread * s_.diagonal <= plane_eps_ - margin;  // the shooter is behind them all
}

void RowBuilder::build(std::size_t i, std::uint32_t begin, std::uint32_t end, const RayCaster& rays, Row& row,
                       SolveStats& stats) {
  Row* r = &row;
  build_many(&i, &r, 1, begin, end, rays, stats);
}

void RowBuilder::build_many(const std::size_t* shooters, Row* const* rows, std::size_t count, std::uint32_t begin,
                            std::uint32_t end, const RayCaster& rays, SolveStats& stats) {
  const std::size_t blocks = (end - begin + 255) / 256;
  // Each (row, block) task leaves its non-zero entries, in receiver order, in its own 256 slots
  // of these buffers (kept between builds: no fresh pages each time; only the entries written
  // are ever read, so nothing is cleared and a row costs memory traffic for its entries only).
  const std::size_t tasks = count * blocks;
  if (task_recv_.size() < tasks * 256) {
    task_recv_.resize(tasks * 256);
    task_fv_.resize(tasks * 256);
  }
  std::vector<std::uint32_t> task_count(tasks, 0);
  std::vector<std::uint64_t> rays_per_task(tasks, 0), reused_per_task(tasks, 0), near_per_task(tasks, 0);
  std::vector<SolveStats> shadow_per_task(shadows_ ? tasks : 0);
  std::vector<std::uint64_t> visibility_skipped_per_task(tasks, 0), skipped_blocks_per_task(tasks, 0);
  PairVisibility* pv = pairs_for(begin, end, stats);
  const auto& bounds = bounds_for(begin, end);
  // Only rows built by earlier batches hold answers (the rows of this batch are being written,
  // see PairVisibility): a byte per patch says which, so receivers whose row was never built
  // cost no read of the (large, strided) pair table.
  if (pv && recorded_.size() != s_.size()) recorded_.assign(s_.size(), 0);
  // Each receiver's value is computed independently, so the rows do not depend on threads.
  tbb::parallel_for(std::size_t{0}, count * blocks, [&](std::size_t t) {
    // Block-major: the rows of a batch take a receiver block in turn, so it is read from memory
    // once per batch rather than once per row (what matters once the receivers outgrow the cache).
    // With exact shadows row-major instead: a thread's consecutive tasks then mostly share the
    // shooter, whose occluder bounds (ShooterOccluders) it keeps. `task` names the slot either way.
    const std::size_t blk = shadows_ ? t % blocks : t / count, r = shadows_ ? t / blocks : t % count;
    const std::size_t task = blk * count + r;
    const std::size_t i = shooters[r];
    const auto si = static_cast<std::uint32_t>(i);
    const Vec3 ci = s_.centroid(i), ni = s_.normal(i);
    const auto poly = polygon_of(s_, i);
    double row_fv[256];  // this block's F·V, dense, by receiver - b0
    std::uint64_t cast = 0;
    const std::uint32_t b0 = begin + static_cast<std::uint32_t>(blk * 256);
    const std::uint32_t b1 = std::min<std::uint32_t>(end, b0 + 256);
    // No patch of the block can be lit, so none faces any shooter: skipped before its bounds test
    // (which rejects such blocks too when their normals agree; a block of mixed normals it cannot).
    if (receivers_ && std::all_of(receivers_->begin() + b0, receivers_->begin() + b1, [](std::uint8_t r) { return r == 0; })) {
      skipped_blocks_per_task[task] = 1;
      return;
    }
    if (block_faces_away(bounds[blk], ci, ni, poly)) return;
    std::fill(row_fv, row_fv + (b1 - b0), 0.0);
    // Which receivers of this block face the shooter (vectorised), then the ones that see the
    // whole polygon in front gathered for the SIMD kernel, and the ones that need clipping after.
    std::uint8_t cls[256];
    std::uint32_t idx[256];
    double F[256];
    const std::size_t m = block_factors(s_, b0, b1, si, ci, ni, poly, plane_eps_, cls, idx, F);
    // Per-thread scratch: Vec3's initialisers would otherwise zero 12 KB per block.
    struct Rays {
      Vec3 from[256], to[256];
    };
    static thread_local Rays scratch;
    Vec3* from = scratch.from;
    Vec3* to = scratch.to;
    std::uint32_t hit_idx[256];
    double hit_F[256];
    bool symmetric[256];
    std::uint64_t reused = 0, near_contact = 0;
    if (!occlusion_) {  // nothing can occlude: V = 1, as an empty shaft or an open ray decides it
      std::uint64_t skipped = 0;
      for (std::size_t k = 0; k < m; ++k) {
        if (!(F[k] > 0)) continue;
        const std::uint32_t j = idx[k];
        if (!occlusion_exact_ && !ray_endpoints(s_.centroid(j), s_.normal(j), ci, ni, poly,
                                                (cls[j - b0] & kSeesCentroid) != 0, ray_offset_, from[0], to[0]))
          continue;
        row_fv[j - b0] = F[k];
        ++skipped;
      }
      visibility_skipped_per_task[task] = skipped;
    } else if (shadows_) {
      static thread_local BlockShadowScratch shadow_scratch;
      double fv[256];
      exact_shadow_block(s_, *shadows_, si, poly, idx, F, m, plane_eps_, shadow_scratch, shadow_per_task[task], fv);
      for (std::size_t k = 0; k < m; ++k)
        if (F[k] > 0) row_fv[idx[k] - b0] = fv[k];
    }
    for (std::size_t k = 0; k < (shadows_ || !occlusion_ ? 0 : m); ++k) {
      if (!(F[k] > 0)) continue;
      const std::uint32_t j = idx[k];
      const Vec3 cj = s_.centroid(j), nj = s_.normal(j);
      // The segment between the offset centroids (the receiver sees the shooter's centroid):
      // the reverse pair's ray is the same segment (facing() put cj in front of the shooter),
      // cast in the same direction (pair_ray), so its recorded answer is this pair's answer.
      const bool sym = (cls[j - b0] & kSeesCentroid) != 0;
      if (sym && pv && recorded_[j]) {
        if (const int known = pv->found(j, si); known >= 0) {  // j's row cast this segment
          if (known) row_fv[j - b0] = F[k];
          ++reused;
          continue;
        }
      }
      if (!pair_ray(cj, nj, j, ci, ni, si, poly, sym, ray_offset_, from[cast], to[cast])) continue;
      if (sym && below_ray_resolution(cj, nj, ci, ni, s_.diagonal)) ++near_contact;
      hit_idx[cast] = j;
      hit_F[cast] = F[k];
      symmetric[cast] = sym;
      ++cast;
    }
    bool open[256];
    rays.unoccluded_many(from, to, cast, open);
    for (std::size_t k = 0; k < cast; ++k) {
      if (open[k]) row_fv[hit_idx[k] - b0] = hit_F[k];
      if (symmetric[k] && pv) pv->record(si, hit_idx[k], open[k]);  // for the reverse pair
    }
    rays_per_task[task] = cast;
    near_per_task[task] = near_contact;
    reused_per_task[task] = reused;
    std::uint32_t* out_r = task_recv_.data() + task * 256;
    double* out_f = task_fv_.data() + task * 256;
    std::uint32_t q = 0;
    for (std::uint32_t j = b0; j < b1; ++j)
      if (row_fv[j - b0] > 0) {
        out_r[q] = j;
        out_f[q++] = row_fv[j - b0];
      }
    task_count[task] = q;
  });
  for (std::size_t task = 0; task < count * blocks; ++task) {
    stats.rays += rays_per_task[task];
    stats.rays_reused += reused_per_task[task];
    stats.pairs_tested += rays_per_task[task] + reused_per_task[task];
    stats.pairs_below_ray_resolution += near_per_task[task];
    stats.pairs_visibility_skipped += visibility_skipped_per_task[task];
    stats.pairs_tested += visibility_skipped_per_task[task];
    stats.receiver_blocks_skipped += skipped_blocks_per_task[task];
  }
  for (const auto& t : shadow_per_task) {
    add_shadow_counts(stats, t);
    stats.pairs_tested += t.shadow_empty_shaft + t.shadow_unoccluded + t.shadow_covered + t.shadow_partial;
  }
  if (pv)
    for (std::size_t r = 0; r < count; ++r) recorded_[shooters[r]] = 1;
  store_rows(rows, count, blocks, task_count, stats);
}

void RowBuilder::store_rows(Row* const* rows, std::size_t count, std::size_t blocks,
                            const std::vector<std::uint32_t>& task_count, SolveStats& stats) {
  // Compaction and sums per row, in parallel; the budget, the counters and the storage in row
  // order in between.
  const std::size_t tasks = count * blocks;
  std::vector<std::size_t> nonzero(count, 0);
  for (std::size_t task = 0; task < tasks; ++task) nonzero[task % count] += task_count[task];
  std::vector<std::uint32_t*> out_receiver(count);
  std::vector<double*> out_fv(count);
  for (std::size_t r = 0; r < count; ++r) {
    Row& row = *rows[r];
    row.clear();
    ++stats.cache_misses;
    if (!row.built) {
      ++stats.interaction_lists;
      stats.interactions += nonzero[r];
    }
    row.built = true;
    row.count = nonzero[r];
    row.stored = arena_rows_ && reserve(nonzero[r] * (sizeof(std::uint32_t) + sizeof(double)), stats);
    if (row.stored) {
      try {
        out_receiver[r] = static_cast<std::uint32_t*>(arena_.allocate(nonzero[r] * sizeof(std::uint32_t)));
        out_fv[r] = static_cast<double*>(arena_.allocate(nonzero[r] * sizeof(double)));
      } catch (const std::bad_alloc&) {
        // The budget said yes, the system no (a limit the budget did not see): keep what is
        // cached, store nothing more, and rebuild the rest at every shot instead of failing.
        row.stored = false;
        budget_bytes_ = used_bytes_;
        ++stats.cache_rows_unstored;
      }
    }
    if (!row.stored) {
      row.scratch_receiver.resize(nonzero[r]);
      row.scratch_fv.resize(nonzero[r]);
      out_receiver[r] = row.scratch_receiver.data();
      out_fv[r] = row.scratch_fv.data();
    }
    row.receiver = out_receiver[r];
    row.fv = out_fv[r];
  }
  tbb::parallel_for(std::size_t{0}, count, [&](std::size_t r) {
    std::size_t q = 0;
    for (std::size_t blk = 0; blk < blocks; ++blk) {
      const std::size_t task = blk * count + r;
      std::copy_n(task_recv_.data() + task * 256, task_count[task], out_receiver[r] + q);
      std::copy_n(task_fv_.data() + task * 256, task_count[task], out_fv[r] + q);
      q += task_count[task];
    }
    rows[r]->sums = row_sums(s_, rows[r]->receiver, rows[r]->fv, rows[r]->count);
  });
}

RowArena::~RowArena() {
  for (const auto& c : chunks_) ::munmap(c.p, c.size);
}

void* RowArena::allocate(std::size_t bytes) {
  constexpr std::size_t kHuge = std::size_t{2} << 20, kChunk = 16 * kHuge;
  bytes = (std::max<std::size_t>(bytes, 1) + 15) / 16 * 16;
  if (bytes > left_) {
    const std::size_t size = std::max(kChunk, (bytes + kHuge - 1) / kHuge * kHuge);
    void* p = ::mmap(nullptr, size + kHuge, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
    // Align the start to 2 MiB so the kernel can back the chunk with huge pages (advice only).
    auto* base = reinterpret_cast<char*>((reinterpret_cast<std::uintptr_t>(p) + kHuge - 1) / kHuge * kHuge);
#ifdef MADV_HUGEPAGE
    ::madvise(base, size, MADV_HUGEPAGE);
#endif
    chunks_.push_back({p, size + kHuge});
    cur_ = base;
    left_ = size;
  }
  void* out = cur_;
  cur_ += bytes;
  left_ -= bytes;
  return out;
}

bool RowBuilder::claim(std::uint64_t bytes) {
  if (used_bytes_ + bytes > budget_bytes_) return false;
  used_bytes_ += bytes;
  return true;
}

bool RowBuilder::reserve(std::uint64_t bytes, SolveStats& stats) {
  if (!claim(bytes)) {
    ++stats.cache_rows_unstored;
    return false;
  }
  stats.cache_bytes = used_bytes_ - pair_bytes_;
  return true;
}

}  // namespace detail

}  // namespace cellrad::solver
