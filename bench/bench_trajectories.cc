// Triangulation throughput: 100 markers x 1000 frames seen in 3 views of a synthetic mirror
// rig (0.2 px noise, 1 % outliers). Goal: under 0.5 s on one core for the whole take.
// Run: build/bench/bench_trajectories --benchmark_repetitions=5

#include <random>

#include <benchmark/benchmark.h>

#include "mirrorcap/trajectories/export.h"
#include "mirrorcap/trajectories/triangulation.h"
#include "trajectories_synthetic.h"

namespace mirrorcap {
namespace {

struct Take {
  Rig rig = testing::MakeRig();
  std::vector<Observation> obs;
  int frames = 0;
};

const Take& GetTake(int frames, int markers) {
  static Take take;
  if (take.frames == frames) return take;
  take.frames = frames;
  take.obs.clear();
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0, 0.2);
  std::uniform_real_distribution<double> u(0, 1);
  const auto base = testing::FacePoints(markers, 7);
  for (int f = 0; f < frames; ++f)
    for (int m = 0; m < markers; ++m) {
      const Eigen::Vector3d X = base[m] + Eigen::Vector3d(2 * std::sin(0.05 * f), 0, 0);
      for (int v = 0; v < 3; ++v) {
        auto uv = take.rig.Project(v, X);
        if (!uv || !testing::InImage(take.rig, *uv)) continue;
        Observation o;
        o.frame = f;
        o.view = take.rig.views[v].name;
        o.marker = testing::MarkerName(m);
        o.u_px = uv->x() + noise(rng) + (u(rng) < 0.01 ? 15.0 : 0.0);
        o.v_px = uv->y() + noise(rng);
        take.obs.push_back(o);
      }
    }
  return take;
}

void BM_TriangulateTake(benchmark::State& state) {
  const int frames = static_cast<int>(state.range(0));
  const Take& take = GetTake(frames, 100);
  TriangulationOptions opt;
  opt.use_ceres_solver = state.range(1) != 0;
  for (auto _ : state) {
    Trajectories t = TriangulateTracks(take.rig, take.obs, {}, frames, 30.0, opt);
    benchmark::DoNotOptimize(t.points.data());
  }
  state.SetItemsProcessed(state.iterations() * frames * 100);
  state.SetLabel(opt.use_ceres_solver ? "ceres::Solve per point" : "built-in LM (Ceres Jets)");
}
BENCHMARK(BM_TriangulateTake)->Args({1000, 0})->Args({100, 1})->Unit(benchmark::kMillisecond);

void BM_WriteC3d(benchmark::State& state) {
  const Take& take = GetTake(1000, 100);
  const Trajectories t = TriangulateTracks(take.rig, take.obs, {}, 1000, 30.0, {});
  for (auto _ : state) benchmark::DoNotOptimize(EncodeC3d(TrajectoriesToC3d(t)).size());
}
BENCHMARK(BM_WriteC3d)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace mirrorcap

BENCHMARK_MAIN();
