#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>

#include <emmintrin.h>

#include "coupling.h"

namespace cellrad::solver::detail {

RowSums row_sums(const partition::FrozenScene& s, const std::uint32_t* recv, const double* fv, std::size_t count) {
  CompensatedSum received;
  std::array<CompensatedSum, 3> absorbed;
  for (std::size_t k = 0; k < count; ++k) {
    const double w = fv[k] * s.area[recv[k]];
    received.add(w);
    for (int b = 0; b < s.bands; ++b) absorbed[b].add((1.0 - s.reflectance[b][recv[k]]) * w);
  }
  RowSums r;
  r.received = received.value();
  for (int b = 0; b < s.bands; ++b) r.absorbed[b] = absorbed[b].value();
  return r;
}

std::array<double, 3> take_unshot(ShotState& st, std::size_t i) {
  std::array<double, 3> dB{};
  for (int b = 0; b < st.bands; ++b) {
    dB[b] = st.unshot[b][i];
    st.shot[b][i] += dB[b];
    st.unshot[b][i] = 0;
  }
  st.power[i] = 0;
  return dB;
}

namespace {

template <int Bands>
void update_range(ShotState& st, const std::array<double, 3>& dB, const std::uint32_t* recv, const double* fv,
                  std::size_t k0, std::size_t k1) {
  const double* area = st.s.area.data();
  const double* rho[3] = {st.s.reflectance[0].data(), st.s.reflectance[Bands > 1 ? 1 : 0].data(),
                          st.s.reflectance[Bands > 2 ? 2 : 0].data()};
  double* u[3] = {st.unshot[0].data(), st.unshot[Bands > 1 ? 1 : 0].data(), st.unshot[Bands > 2 ? 2 : 0].data()};
  double* h[3] = {st.irradiance[0].data(), st.irradiance[Bands > 1 ? 1 : 0].data(),
                  st.irradiance[Bands > 2 ? 2 : 0].data()};
  double* power = st.power.data();
  for (std::size_t k = k0; k < k1; ++k) {
    const std::uint32_t j = recv[k];
    double sum = 0;
    for (int b = 0; b < Bands; ++b) {
      const double got = dB[b] * fv[k];
      h[b][j] += got;
      const double v = u[b][j] + rho[b][j] * got;
      u[b][j] = v;
      sum += v;
    }
    power[j] = sum * area[j];
  }
}

template <int Bands>
void update(ShotState& st, const std::array<double, 3>& dB, const std::uint32_t* recv, const double* fv,
            std::size_t count) {
  if (count < kParallelUpdateMin) {
    update_range<Bands>(st, dB, recv, fv, 0, count);
    return;
  }
  // Receivers are distinct within a row, so the blocks write disjoint entries.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, kParallelUpdateMin / 4),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      update_range<Bands>(st, dB, recv, fv, r.begin(), r.end());
                    });
}

}  // namespace

std::array<double, 3> shoot_row(ShotState& st, const std::array<double, 3>& dB, const std::uint32_t* recv,
                                const double* fv, std::size_t count, const RowSums& sums,
                                std::array<CompensatedSum, 3>& absorbed) {
  switch (st.bands) {
    case 1: update<1>(st, dB, recv, fv, count); break;
    case 2: update<2>(st, dB, recv, fv, count); break;
    default: update<3>(st, dB, recv, fv, count); break;
  }
  std::array<double, 3> got{};
  for (int b = 0; b < st.bands; ++b) {
    got[b] = dB[b] * sums.received;
    absorbed[b].add(dB[b] * sums.absorbed[b]);
  }
  return got;
}

Selection select_shooter(const std::vector<double>& power, std::size_t begin, std::size_t end) {
  const double* p = power.data();
  // Four lanes (index mod 4 from `begin`) in two SSE2 registers: _mm_max_pd(x, m) is exactly
  // x > m ? x : m per lane, so this is the plain four-lane loop, vectorised.
  __m128d m01 = _mm_setzero_pd(), m23 = _mm_setzero_pd(), s01 = _mm_setzero_pd(), s23 = _mm_setzero_pd();
  std::size_t i = begin;
  for (; i + 4 <= end; i += 4) {
    const __m128d x01 = _mm_loadu_pd(p + i), x23 = _mm_loadu_pd(p + i + 2);
    m01 = _mm_max_pd(x01, m01);
    m23 = _mm_max_pd(x23, m23);
    s01 = _mm_add_pd(s01, x01);
    s23 = _mm_add_pd(s23, x23);
  }
  double m[4], s[4];
  _mm_storeu_pd(m, m01);
  _mm_storeu_pd(m + 2, m23);
  _mm_storeu_pd(s, s01);
  _mm_storeu_pd(s + 2, s23);
  for (; i < end; ++i) {
    m[0] = p[i] > m[0] ? p[i] : m[0];
    s[0] += p[i];
  }
  Selection sel{end, std::max(std::max(m[0], m[1]), std::max(m[2], m[3])), (s[0] + s[1]) + (s[2] + s[3])};
  if (sel.best_power > 0)
    for (std::size_t k = begin; k < end; ++k)
      if (p[k] == sel.best_power) { sel.best = k; break; }
  return sel;
}

}  // namespace cellrad::solver::detail
