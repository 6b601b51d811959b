// Google Benchmark suite for the solver's inner kernels, on the rows of a real scene
// (data/largeroom_model.obj unless CELLRAD_BENCH_SCENE names another):
//   BM_FormFactor/scalar   point_to_polygon, one receiver at a time (the portable path)
//   BM_FormFactor/simd     point_to_polygon_unclipped (the CPU path in the label: avx2 runs four
//                          receivers per call; CELLRAD_CPU_PATH=scalar|sse2|avx2|avx512 forces one)
//   BM_Rays/single         RayCaster::unoccluded, one Embree call per ray
//   BM_Rays/packet16       RayCaster::unoccluded_many (16-ray incoherent packets, what rows use)
// each on 1 and 2 threads (every thread runs the whole set; items_per_second is the sum over
// threads). The items are the facing (receiver, shooter) pairs of 64 shooters spread over the
// scene, so the mix of distances, angles and occlusion is the solver's own.
//
//   build/bench/bench_kernels [--benchmark_filter=Rays] [--benchmark_out=f.json ...]
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/cpu_path.h>
#include <cellrad/solver/form_factor.h>
#include <cellrad/solver/visibility.h>
#include <cellrad/testing/files.h>

#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

using namespace cellrad;

namespace {

struct Workload {
  partition::FrozenScene scene;
  std::unique_ptr<solver::RayCaster> rays;
  // Form factors: per shooter, the receivers that see its whole polygon in front (SoA).
  struct Row {
    std::size_t shooter;
    std::vector<double> x, y, z, nx, ny, nz;
  };
  std::vector<Row> rows;
  std::size_t pairs = 0;
  // Rays: the segments between the offset centroids of mutually facing pairs.
  std::vector<Vec3> from, to;
};

const Workload& workload() {
  static const std::unique_ptr<Workload> w = [] {
    auto out = std::make_unique<Workload>();
    const char* env = std::getenv("CELLRAD_BENCH_SCENE");
    const std::string path = env ? env : cellrad::testing::data("largeroom_model.obj").string();
    auto pr = pipeline::prepare(path, {});
    if (!pr) {
      std::fprintf(stderr, "bench_kernels: %s\n", pr.error().to_string().c_str());
      std::exit(2);
    }
    out->scene = std::move(pr->scene);
    const auto& s = out->scene;
    auto rc = solver::RayCaster::build(s);
    if (!rc) std::exit(2);
    out->rays = std::make_unique<solver::RayCaster>(std::move(*rc));
    const double off = 1e-5 * s.diagonal;
    const std::size_t stride = std::max<std::size_t>(1, s.size() / 64);
    for (std::size_t i = 0; i < s.size(); i += stride) {
      Workload::Row row{i, {}, {}, {}, {}, {}, {}};
      const Vec3 ci = s.centroid(i), ni = s.normal(i);
      for (std::size_t j = 0; j < s.size(); ++j) {
        if (j == i) continue;
        const Vec3 cj = s.centroid(j), nj = s.normal(j);
        if (!(dot(ni, cj - ci) > 0) || !(dot(nj, ci - cj) > 0)) continue;
        bool behind = false;
        for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c)
          behind = behind || dot(nj, s.corner(c) - cj) < 0;
        out->from.push_back(ci + ni * off);
        out->to.push_back(cj + nj * off);
        if (behind) continue;
        row.x.push_back(cj.x); row.y.push_back(cj.y); row.z.push_back(cj.z);
        row.nx.push_back(nj.x); row.ny.push_back(nj.y); row.nz.push_back(nj.z);
      }
      out->pairs += row.x.size();
      out->rows.push_back(std::move(row));
    }
    return out;
  }();
  return *w;
}

solver::PolygonView polygon(const partition::FrozenScene& s, std::size_t i) {
  const auto b = s.corner_offset[i];
  return {s.vx.data() + b, s.vy.data() + b, s.vz.data() + b, s.corners(i)};
}

void BM_FormFactor(benchmark::State& state, bool simd) {
  const auto& w = workload();
  std::vector<double> out;
  double checksum = 0;
  for (auto _ : state) {
    for (const auto& r : w.rows) {
      const auto poly = polygon(w.scene, r.shooter);
      out.resize(r.x.size());
      const solver::PointsView pts{r.x.data(), r.y.data(), r.z.data(), r.nx.data(), r.ny.data(), r.nz.data(), r.x.size()};
      if (simd) {
        solver::point_to_polygon_unclipped(poly, pts, out.data());
      } else {
        for (std::size_t k = 0; k < r.x.size(); ++k)
          out[k] = solver::point_to_polygon({r.x[k], r.y[k], r.z[k]}, {r.nx[k], r.ny[k], r.nz[k]}, poly);
      }
      checksum += out.empty() ? 0.0 : out[out.size() / 2];
    }
    benchmark::DoNotOptimize(checksum);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * w.pairs));
  if (simd) state.SetLabel(solver::kernel::active_path());
}

void BM_Rays(benchmark::State& state, bool stream) {
  const auto& w = workload();
  std::vector<unsigned char> open(w.from.size());
  std::size_t n_open = 0;
  for (auto _ : state) {
    if (stream) {
      constexpr std::size_t kChunk = 2048;  // what one row block hands over at most
      bool buf[kChunk];
      for (std::size_t b = 0; b < w.from.size(); b += kChunk) {
        const std::size_t m = std::min(kChunk, w.from.size() - b);
        w.rays->unoccluded_many(w.from.data() + b, w.to.data() + b, m, buf);
        for (std::size_t k = 0; k < m; ++k) open[b + k] = buf[k];
      }
    } else {
      for (std::size_t k = 0; k < w.from.size(); ++k) open[k] = w.rays->unoccluded(w.from[k], w.to[k]);
    }
    n_open = 0;
    for (auto o : open) n_open += o;
    benchmark::DoNotOptimize(n_open);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * w.from.size()));
  state.counters["open_fraction"] = benchmark::Counter(
      static_cast<double>(n_open) / static_cast<double>(w.from.size()), benchmark::Counter::kAvgThreads);
}

}  // namespace

BENCHMARK_CAPTURE(BM_FormFactor, scalar, false)->Threads(1)->Threads(2)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_FormFactor, simd, true)->Threads(1)->Threads(2)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Rays, single, false)->Threads(1)->Threads(2)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Rays, packet16, true)->Threads(1)->Threads(2)->UseRealTime()->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
