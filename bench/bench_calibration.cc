// The joint rig adjustment for 20 frames x 3 views x 54 corners, one thread, automatic
// derivatives, DENSE_SCHUR with poses eliminated first; compared in the same run with dense QR
// on the same problem (the shape the issue warns about).
// Run: build/bench/bench_calibration --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

#include <random>

#include <benchmark/benchmark.h>
#include <Eigen/Geometry>

#include "bundle_adjustment.h"
#include "mirrorcap/calib/rig.h"
#include "mirrorcap/calib/target.h"

namespace {

using namespace mirrorcap;
using namespace mirrorcap::internal;

// Truth rig, 20 board poses seen in all three views, 0.1 px noise; the start is perturbed.
BaProblem MakeProblem() {
  Rig rig;
  rig.image_size = {1280, 720};
  rig.camera = {1024, 1024, 643, 357, {-0.08, 0.03, 0.0006, -0.0004, 0}};
  rig.views = {{"front", false, std::nullopt},
               {"left", true, MirrorPlane{Eigen::Vector3d(-0.914, 0, 0.406).normalized(), 314}},
               {"right", true, MirrorPlane{Eigen::Vector3d(0.914, 0, 0.406).normalized(), 314}}};
  const TargetSpec target = ParseTargetSpec("chessboard:9x6:12");
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 0.1);
  std::uniform_real_distribution<double> angle(-0.4, 0.4);
  BaProblem p;
  p.view_is_mirror = {false, true, true};
  p.planes.resize(3);
  for (int v = 1; v < 3; ++v) {
    const auto& pl = *rig.views[v].plane;
    // Start about a degree and 10 mm off.
    Eigen::Vector3d n = (pl.normal + Eigen::Vector3d(0.01, 0.01, -0.01)).normalized();
    p.planes[v] = {n.x(), n.y(), n.z(), pl.d_mm + 10};
  }
  p.intrinsics = {1010, 1012, 640, 360, 0, 0, 0, 0, 0};
  for (int f = 0; f < 20; ++f) {
    const Eigen::Vector3d r(angle(rng), angle(rng), angle(rng) * 0.3);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(r.norm(), r.normalized()).toRotationMatrix();
    const Eigen::Vector3d t(-48 + 20 * angle(rng), -30 + 20 * angle(rng), 540 + 40 * angle(rng));
    p.poses.push_back({r.x() + 0.02, r.y() - 0.02, r.z(), t.x() + 3, t.y() - 3, t.z() + 10});
    for (int v = 0; v < 3; ++v) {
      for (int id = 0; id < target.CornerCount(); ++id) {
        auto uv = rig.Project(v, R * target.CornerPosition(id) + t);
        p.observations.push_back({f, v, target.CornerPosition(id),
                                  {(*uv)[0] + noise(rng), (*uv)[1] + noise(rng)}});
      }
    }
  }
  return p;
}

void Adjust(benchmark::State& state, BaOptions::LinearSolver solver, bool covariance) {
  const BaProblem start = MakeProblem();
  BaOptions options;
  options.num_threads = 1;
  options.linear_solver = solver;
  options.compute_covariance = covariance;
  for (auto _ : state) {
    BaProblem p = start;
    BaResult r = SolveBundleAdjustment(p, options);
    benchmark::DoNotOptimize(r.final_cost);
    if (!r.usable) state.SkipWithError("adjustment failed");
  }
  state.counters["residuals"] = static_cast<double>(start.observations.size());
}

void BM_DenseSchur(benchmark::State& s) { Adjust(s, BaOptions::LinearSolver::kDenseSchur, false); }
void BM_DenseSchurWithCovariance(benchmark::State& s) { Adjust(s, BaOptions::LinearSolver::kDenseSchur, true); }
void BM_SparseNormalCholesky(benchmark::State& s) { Adjust(s, BaOptions::LinearSolver::kSparseNormalCholesky, false); }
void BM_DenseQr(benchmark::State& s) { Adjust(s, BaOptions::LinearSolver::kDenseQr, false); }

}  // namespace

BENCHMARK(BM_DenseSchur)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DenseSchurWithCovariance)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SparseNormalCholesky)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DenseQr)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK_MAIN();
