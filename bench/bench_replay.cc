// Replay decode throughput: a 1280x720 PNG sequence and an FFV1/MKV file, sequential and
// scrubbing access. Run: build/bench/bench_replay --benchmark_repetitions=5
// --benchmark_report_aggregates_only=true

#include <filesystem>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "mirrorcap/capture/frame_source.h"

namespace fs = std::filesystem;

namespace {

constexpr int kFrames = 60;
const cv::Size kSize(1280, 720);

// Face-like content: smooth gradients, some texture and noise, so codecs work as on real takes.
cv::Mat SyntheticFrame(int i) {
  cv::Mat img(kSize, CV_8UC3);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(80 + (x + i) % 100, 90 + y % 80, 140 + ((x ^ y) & 31));
  cv::circle(img, {640 + 5 * i, 360}, 200, {120, 150, 200}, -1, cv::LINE_AA);
  cv::Mat noise(kSize, CV_8UC3);
  cv::randn(noise, 0, 3);
  img += noise;
  return img;
}

const fs::path& Fixture() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / "mirrorcap_bench_replay";
    fs::create_directories(d / "png");
    cv::VideoWriter writer((d / "take.mkv").string(), cv::CAP_FFMPEG,
                           cv::VideoWriter::fourcc('F', 'F', 'V', '1'), 30, kSize);
    for (int i = 0; i < kFrames; ++i) {
      cv::Mat f = SyntheticFrame(i);
      char name[32];
      std::snprintf(name, sizeof name, "frame_%04d.png", i);
      cv::imwrite((d / "png" / name).string(), f);
      writer.write(f);
    }
    return d;
  }();
  return dir;
}

void Sequential(benchmark::State& state, const fs::path& path) {
  auto source = mirrorcap::OpenReplay(path);
  int i = 0;
  for (auto _ : state) {
    mirrorcap::Frame f = source->Read(i);
    benchmark::DoNotOptimize(f.image.data);
    i = (i + 1) % source->FrameCount();
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["fps"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}

void Scrub(benchmark::State& state, const fs::path& path) {
  auto source = mirrorcap::OpenReplay(path);
  const int n = source->FrameCount();
  int i = 0;
  for (auto _ : state) {
    i = (i * 37 + 11) % n;  // jumps back and forth
    mirrorcap::Frame f = source->Read(i);
    benchmark::DoNotOptimize(f.image.data);
  }
  state.counters["fps"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}

void BM_PngSequential(benchmark::State& s) { Sequential(s, Fixture() / "png"); }
void BM_Ffv1Sequential(benchmark::State& s) { Sequential(s, Fixture() / "take.mkv"); }
void BM_PngScrub(benchmark::State& s) { Scrub(s, Fixture() / "png"); }
void BM_Ffv1Scrub(benchmark::State& s) { Scrub(s, Fixture() / "take.mkv"); }
void BM_Ffv1Open(benchmark::State& s) {
  for (auto _ : s) benchmark::DoNotOptimize(mirrorcap::OpenReplay(Fixture() / "take.mkv"));
}

}  // namespace

BENCHMARK(BM_PngSequential)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ffv1Sequential)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PngScrub)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ffv1Scrub)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ffv1Open)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK_MAIN();
