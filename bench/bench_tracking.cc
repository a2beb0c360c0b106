// Detection plus frame-to-frame tracking of 100 markers in a 1280x720 frame with three views
// (the synthetic mirror-rig scene of the tracking tests), on one core, against OpenCV's
// SimpleBlobDetector plus calcOpticalFlowPyrLK over the same frames. Goal: <= 5 ms median per
// frame for MirrorCap's tracker. Run: build/bench/bench_tracking
//   --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "mirrorcap/tracking/tracker.h"
#include "tracking_synth.h"

using namespace mirrorcap;

namespace {

constexpr int kFrames = 24;

struct Take {
  synth::SynthScene scene{100, true};
  std::vector<cv::Mat> frames;
  Take() {
    for (int i = 0; i < kFrames; ++i) frames.push_back(scene.Render(i * 0.5, i));
  }
};

const Take& GetTake() {
  static const Take take;
  return take;
}

// MirrorCap: MarkerDetector + Tracker::Step (constant velocity, LK fallback, gated Hungarian,
// rig cross-view checks), one frame per iteration; re-initialised when the take wraps.
void BM_MirrorCapTracker(benchmark::State& state) {
  cv::setNumThreads(1);
  const Take& take = GetTake();
  const bool with_rig = state.range(0) != 0;
  Tracker tracker(take.scene.layout, with_rig ? &take.scene.rig : nullptr, TrackerOptions{});
  Tracks2D tracks;
  tracker.Initialize(take.frames[0], 0, &tracks);
  int f = 1;
  for (auto _ : state) {
    if (f == kFrames) {
      state.PauseTiming();
      tracks = Tracks2D();
      tracker.Initialize(take.frames[0], 0, &tracks);
      f = 1;
      state.ResumeTiming();
    }
    const TrackFrameReport rep = tracker.Step(take.frames[f], f, &tracks);
    benchmark::DoNotOptimize(rep.tracks);
    ++f;
  }
  state.SetLabel(with_rig ? "3 views, rig" : "3 views, no rig");
}
BENCHMARK(BM_MirrorCapTracker)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

// Detection alone (the share of the frame time the detector takes).
void BM_MirrorCapDetectOnly(benchmark::State& state) {
  cv::setNumThreads(1);
  const Take& take = GetTake();
  MarkerDetector det(take.scene.layout, DetectorOptions{});
  det.Detect(take.frames[0]);
  int f = 0;
  for (auto _ : state) {
    auto d = det.Detect(take.frames[f]);
    benchmark::DoNotOptimize(d.data());
    f = (f + 1) % kFrames;
  }
}
BENCHMARK(BM_MirrorCapDetectOnly)->Unit(benchmark::kMillisecond);

// OpenCV: SimpleBlobDetector on each view crop (colour distance to green -> 8-bit image, dark
// blobs) plus pyramidal LK of every marker from the previous frame.
void BM_OpenCvBlobPlusLK(benchmark::State& state) {
  cv::setNumThreads(1);
  const Take& take = GetTake();
  cv::SimpleBlobDetector::Params p;
  p.filterByColor = true;
  p.blobColor = 255;
  p.minArea = 3;
  p.maxArea = 4000;
  p.filterByCircularity = false;
  p.filterByInertia = true;
  p.minInertiaRatio = 0.05f;
  p.filterByConvexity = false;
  p.minThreshold = 60;
  p.maxThreshold = 200;
  p.thresholdStep = 20;
  auto blob = cv::SimpleBlobDetector::create(p);
  std::vector<cv::Rect> rois;
  for (size_t v = 0; v < take.scene.layout.views.size(); ++v)
    rois.push_back(cv::boundingRect(ViewMask(take.scene.layout, static_cast<int>(v))));
  auto greenness = [](const cv::Mat& bgr) {
    // G - max(R, B): marker dots bright, skin and background dark.
    std::vector<cv::Mat> ch;
    cv::split(bgr, ch);
    cv::Mat rb, g;
    cv::max(ch[0], ch[2], rb);
    cv::subtract(ch[1], rb, g);
    cv::Mat out;
    cv::normalize(g, out, 0, 255, cv::NORM_MINMAX);
    return out;
  };
  std::vector<cv::Point2f> prev_pts;
  cv::Mat prev_gray;
  int f = 0;
  for (auto _ : state) {
    const cv::Mat& frame = take.frames[f];
    std::vector<cv::KeyPoint> kps;
    for (const cv::Rect& r : rois) {
      std::vector<cv::KeyPoint> k;
      blob->detect(greenness(frame(r)), k);
      for (auto& kp : k) {
        kp.pt += cv::Point2f(static_cast<float>(r.x), static_cast<float>(r.y));
        kps.push_back(kp);
      }
    }
    cv::Mat gray;
    cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
    if (!prev_pts.empty()) {
      std::vector<cv::Point2f> next;
      std::vector<uchar> ok;
      std::vector<float> err;
      cv::calcOpticalFlowPyrLK(prev_gray, gray, prev_pts, next, ok, err, cv::Size(21, 21), 3);
      benchmark::DoNotOptimize(next.data());
    }
    prev_pts.clear();
    for (const auto& kp : kps) prev_pts.push_back(kp.pt);
    prev_gray = gray;
    state.counters["blobs"] = static_cast<double>(kps.size());
    f = (f + 1) % kFrames;
  }
}
BENCHMARK(BM_OpenCvBlobPlusLK)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
