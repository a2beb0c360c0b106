// Warp + ratio + normal map for one 720x480 front view with 300 markers, on one core, against
// OpenCV's ThinPlateSplineShapeTransformer::warpImage on the same frame and markers.
// Run: build/bench/bench_details --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// The TPS case also reports the difference between its warp and the RBF warp (px) as counters:
// warp_diff_* against the paper's exp kernel, warp_diff_matern_* against the refined path's.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/shape/shape_transformer.hpp>

#include "mirrorcap/details/normal_map.h"
#include "mirrorcap/details/ratio.h"
#include "mirrorcap/details/rbf_warp.h"

using namespace mirrorcap;

namespace {

const cv::Size kSize(720, 480);

cv::Point2d Motion(cv::Point2d p) {
  return {p.x + 5 * std::sin(p.y / 60 + 0.5) + 2 * std::sin(p.x / 25),
          p.y + 4 * std::sin(p.x / 70) - 2 * std::cos(p.y / 30 + 1)};
}

cv::Vec3b Skin(double x, double y, double shade) {
  const double b = 150 + 25 * std::sin(x / 41) * std::cos(y / 37) + 6 * std::sin(x / 3.1 + y / 5.3);
  return cv::Vec3b(cv::saturate_cast<uchar>(0.8 * b * shade), cv::saturate_cast<uchar>(0.9 * b * shade),
                   cv::saturate_cast<uchar>(b * shade));
}

struct Data {
  cv::Mat neutral, frame;
  MarkerSet m0, m1;
  std::vector<cv::Point2d> p0, p1;
};

const Data& GetData() {
  static const Data d = [] {
    Data d;
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> ux(20, kSize.width - 21), uy(20, kSize.height - 21);
    while (d.p0.size() < 300) {
      cv::Point2d p(ux(rng), uy(rng));
      bool ok = true;
      for (const auto& q : d.p0) ok = ok && cv::norm(p - q) >= 20;
      if (ok) d.p0.push_back(p);
    }
    d.neutral.create(kSize, CV_8UC3);
    d.frame.create(kSize, CV_8UC3);
    for (int y = 0; y < kSize.height; ++y)
      for (int x = 0; x < kSize.width; ++x) {
        d.neutral.at<cv::Vec3b>(y, x) = Skin(x, y, 1.0);
        // Frame: the neutral texture moved by the inverse of Motion (approximately), with a
        // wrinkle band.
        const cv::Point2d q = cv::Point2d(x, y) - (Motion({double(x), double(y)}) - cv::Point2d(x, y));
        const double shade = 1 - 0.15 * std::exp(-std::pow(std::fmod(q.y, 40.0) - 20, 2) / 4.0);
        d.frame.at<cv::Vec3b>(y, x) = Skin(q.x, q.y, shade);
      }
    for (size_t i = 0; i < d.p0.size(); ++i) {
      const std::string label = "M" + std::to_string(i);
      d.p1.push_back(Motion(d.p0[i]));
      d.m0[label] = d.p0[i];
      d.m1[label] = d.p1[i];
      cv::circle(d.neutral, cv::Point(cvRound(d.p0[i].x * 16), cvRound(d.p0[i].y * 16)), 56, {40, 190, 35}, -1, cv::LINE_AA, 4);
      cv::circle(d.frame, cv::Point(cvRound(d.p1[i].x * 16), cvRound(d.p1[i].y * 16)), 56, {40, 190, 35}, -1, cv::LINE_AA, 4);
    }
    return d;
  }();
  return d;
}

void RunPipeline(benchmark::State& state, const DetailOptions& o) {
  cv::setNumThreads(1);
  const Data& d = GetData();
  RatioExtractor ex(d.neutral, d.m0, {}, {}, o, "bench");
  NormalMapOptions no;
  double dropped = 0;
  FrameDetails::StageMs sum;  // where the time goes: mean ms per stage (wall clock)
  double normal_ms = 0;
  int n_iter = 0;
  for (auto _ : state) {
    FrameDetails fd = ex.Process(d.frame, d.m1);
    const auto t0 = std::chrono::steady_clock::now();
    cv::Mat n = NormalMapImage(fd.ratio_luma, ex.mask(), no);
    normal_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    benchmark::DoNotOptimize(n.data);
    dropped = fd.dropped_fraction;
    const auto& s = fd.stage_ms;
    sum.match += s.match, sum.warp += s.warp, sum.refine += s.refine, sum.ratio += s.ratio;
    sum.confidence += s.confidence, sum.fill += s.fill, sum.write += s.write, sum.summarise += s.summarise;
    ++n_iter;
  }
  state.counters["roi_px"] = ex.roi().area();
  state.counters["dropped_fraction"] = dropped;
  const double k = n_iter > 0 ? 1.0 / n_iter : 0.0;
  state.counters["ms_match"] = sum.match * k;
  state.counters["ms_warp"] = sum.warp * k;
  state.counters["ms_refine"] = sum.refine * k;
  state.counters["ms_ratio"] = sum.ratio * k;
  state.counters["ms_confidence"] = sum.confidence * k;
  state.counters["ms_fill"] = sum.fill * k;
  state.counters["ms_write"] = sum.write * k;
  state.counters["ms_summarise"] = sum.summarise * k;
  state.counters["ms_normal"] = normal_ms * k;
}

void BM_WarpRatioNormal_PlainRbf(benchmark::State& state) {
  DetailOptions o;
  o.refine.mode = RefineMode::kNone;
  o.refine.confidence = false;  // `mirrorcap ratio --plain` (smoothing stays at its default)
  RunPipeline(state, o);
}
BENCHMARK(BM_WarpRatioNormal_PlainRbf)->Unit(benchmark::kMillisecond);

void BM_WarpRatioNormal_Default(benchmark::State& state) {  // dense refinement + confidence
  RunPipeline(state, DetailOptions{});
}
BENCHMARK(BM_WarpRatioNormal_Default)->Unit(benchmark::kMillisecond);

void BM_NormalMapOnly(benchmark::State& state) {  // the normal map step alone
  cv::setNumThreads(1);
  const Data& d = GetData();
  DetailOptions o;
  o.refine.mode = RefineMode::kNone;
  o.refine.confidence = false;
  RatioExtractor ex(d.neutral, d.m0, {}, {}, o, "bench");
  const FrameDetails fd = ex.Process(d.frame, d.m1);
  NormalMapOptions no;
  for (auto _ : state) {
    cv::Mat n = NormalMapImage(fd.ratio_luma, ex.mask(), no);
    benchmark::DoNotOptimize(n.data);
  }
}
BENCHMARK(BM_NormalMapOnly)->Unit(benchmark::kMillisecond);

void BM_RbfFitAndMap(benchmark::State& state) {  // the warp alone: solve + dense map + remap
  cv::setNumThreads(1);
  const Data& d = GetData();
  RbfOptions o;
  o.grid_step_px = static_cast<int>(state.range(0));
  RbfBasis basis;
  basis.Factorize(d.p0, o);
  cv::Mat out;
  for (auto _ : state) {
    const RbfWarp2D w = RbfWarp2D::Fit(basis, d.p1);
    cv::remap(d.frame, out, w.EvalMap(kSize), cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    benchmark::DoNotOptimize(out.data);
  }
}
BENCHMARK(BM_RbfFitAndMap)->Arg(4)->Arg(8)->Arg(16)->Unit(benchmark::kMillisecond);

void BM_OpenCvTpsWarpImage(benchmark::State& state) {
  cv::setNumThreads(1);
  const Data& d = GetData();
  std::vector<cv::Point2f> a(d.p0.begin(), d.p0.end()), b(d.p1.begin(), d.p1.end());
  std::vector<cv::DMatch> matches;
  for (int i = 0; i < static_cast<int>(a.size()); ++i) matches.emplace_back(i, i, 0.f);
  cv::Mat out;
  cv::Ptr<cv::ThinPlateSplineShapeTransformer> tps = cv::createThinPlateSplineShapeTransformer();
  for (auto _ : state) {
    tps->estimateTransformation(a, b, matches);
    tps->warpImage(d.frame, out, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    benchmark::DoNotOptimize(out.data);
  }
  // The two warps differ between the markers (TPS kernel r^2 log r vs exp(-r/k)): compare the
  // mapped positions on a grid over the markers' hull area.
  std::vector<cv::Point2f> grid, mapped;
  for (int y = 40; y < kSize.height - 40; y += 8)
    for (int x = 40; x < kSize.width - 40; x += 8) grid.emplace_back(x, y);
  tps->applyTransformation(grid, mapped);
  // Against the paper's kernel (plain path) and the Matern 3/2 kernel (refined path).
  for (const RbfKernel kernel : {RbfKernel::kExp, RbfKernel::kMatern32}) {
    RbfOptions ro;
    ro.kernel = kernel;
    const RbfWarp2D w = FitRbfWarp(d.p0, d.p1, ro, "bench");
    std::vector<double> diff;
    for (size_t i = 0; i < grid.size(); ++i) diff.push_back(cv::norm(w(cv::Point2d(grid[i])) - cv::Point2d(mapped[i])));
    std::sort(diff.begin(), diff.end());
    const bool paper = kernel == RbfKernel::kExp;
    state.counters[paper ? "warp_diff_median_px" : "warp_diff_matern_median_px"] = diff[diff.size() / 2];
    state.counters[paper ? "warp_diff_max_px" : "warp_diff_matern_max_px"] = diff.back();
  }
}
BENCHMARK(BM_OpenCvTpsWarpImage)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
