// Replay: the libav reader (OpenReplay's default) against cv::VideoCapture (the previous
// reader, VideoBackend::kOpenCv) in the same run, at 1280x720; and a PNG sequence.
//   open time, 60- and 1,800-frame takes (FFV1 as the recorder writes it, H.264)
//   random access per frame (a shuffled order of all frames; no cache, no prefetch) for FFV1,
//     MJPEG and H.264 with a 30-frame GOP, and one sequential decode per frame for reference
//   a step backwards through an H.264 take (cache and prefetch on, as the GUI runs)
// Run: build/bench/bench_replay --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
// The takes are made once with the ffmpeg CLI under $TMPDIR/mirrorcap_bench_replay (about 2 GB).

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <random>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/capture/frame_cache.h"
#include "mirrorcap/capture/frame_source.h"
#include "synthetic_frame.h"

namespace fs = std::filesystem;
using mirrorcap::VideoBackend;

namespace {

constexpr int kFrames = 60;
const cv::Size kSize(1280, 720);


const fs::path& Dir() {
  static const fs::path dir = fs::temp_directory_path() / "mirrorcap_bench_replay";
  return dir;
}

struct Take {
  std::string name, file, options;
  int frames;
};

// FFV1 as the recorder writes raw takes (level 3, 16 slices, slice CRCs, every frame a
// keyframe), MJPEG as webcams send it, H.264 with a 30-frame GOP and B-frames.
const std::vector<Take>& Takes() {
  static const std::vector<Take> takes = {
      {"ffv1", "ffv1.mkv", "-c:v ffv1 -level 3 -slices 16 -slicecrc 1 -g 1 -pix_fmt yuv422p", kFrames},
      {"mjpeg", "mjpeg.mkv", "-c:v mjpeg -q:v 3 -pix_fmt yuvj422p", kFrames},
      {"h264", "h264.mp4", "-c:v libx264 -g 30 -bf 2 -crf 18 -pix_fmt yuv420p", kFrames},
      {"ffv1_1800", "ffv1_1800.mkv", "-c:v ffv1 -level 3 -slices 16 -slicecrc 1 -g 1 -pix_fmt yuv422p", 1800},
      {"h264_1800", "h264_1800.mp4", "-c:v libx264 -g 30 -bf 2 -crf 18 -pix_fmt yuv420p", 1800},
  };
  return takes;
}

fs::path MakeFixtures() {
  const fs::path d = Dir();
  const fs::path raw = bench_util::WriteSyntheticTake(d, kFrames, kSize);
  for (const Take& t : Takes()) {
    const fs::path file = d / t.file;
    if (fs::exists(file)) continue;
    // The 60 frames, looped for longer takes, at 30 Hz.
    const std::string cmd = "ffmpeg -nostdin -v error -y -stream_loop " +
                            std::to_string(t.frames / kFrames - 1) +
                            " -f rawvideo -pix_fmt bgr24 -s 1280x720 -r 30 -i '" + raw.string() +
                            "' " + t.options + " '" + (d / ("tmp_" + t.file)).string() + "'";
    std::fprintf(stderr, "making %s ...\n", t.file.c_str());
    if (std::system(cmd.c_str()) != 0) {
      std::fprintf(stderr, "failed: %s\n", cmd.c_str());
      std::exit(1);
    }
    fs::rename(d / ("tmp_" + t.file), file);
  }
  return d;
}

mirrorcap::ReplayOptions Options(VideoBackend backend, size_t cache_bytes, bool prefetch) {
  return {.sequence_fps = 30,
          .cache = std::make_shared<mirrorcap::FrameCache>(cache_bytes),
          .prefetch = prefetch,
          .video_backend = backend};
}

void Open(benchmark::State& state, fs::path file, VideoBackend backend) {
  for (auto _ : state) {
    auto source = mirrorcap::OpenReplay(file, Options(backend, 0, false));
    benchmark::DoNotOptimize(source->FrameCount());
  }
}

// A shuffled order of all frames; no cache and no prefetch: every read decodes.
void Random(benchmark::State& state, fs::path file, VideoBackend backend) {
  auto source = mirrorcap::OpenReplay(file, Options(backend, 0, false));
  std::vector<int> order(source->FrameCount());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(42));
  size_t k = 0;
  for (auto _ : state) {
    mirrorcap::Frame f = source->Read(order[k++ % order.size()]);
    benchmark::DoNotOptimize(f.image.data);
  }
}

// One sequential decode per frame (no cache, no prefetch), for the random-access ratio.
void Sequential(benchmark::State& state, fs::path file, VideoBackend backend) {
  auto source = mirrorcap::OpenReplay(file, Options(backend, 0, false));
  int i = 0;
  for (auto _ : state) {
    mirrorcap::Frame f = source->Read(i);
    benchmark::DoNotOptimize(f.image.data);
    i = (i + 1) % source->FrameCount();
  }
}

// Playback: reading on with the cache (256 MiB) and prefetch, as replay runs by default.
void Play(benchmark::State& state, fs::path file, VideoBackend backend) {
  auto source = mirrorcap::OpenReplay(file, Options(backend, 256u << 20, true));
  int i = 0;
  for (auto _ : state) {
    mirrorcap::Frame f = source->Read(i);
    benchmark::DoNotOptimize(f.image.data);
    i = (i + 1) % source->FrameCount();
  }
}

// Backwards from the last frame, one frame a step, as a GUI user steps back; the libav reader
// with the cache (256 MiB) and prefetch as replay runs by default.
void StepBack(benchmark::State& state, fs::path file, VideoBackend backend) {
  auto source = mirrorcap::OpenReplay(file, Options(backend, 256u << 20, true));
  int i = source->FrameCount() - 1;
  for (auto _ : state) {
    mirrorcap::Frame f = source->Read(i);
    benchmark::DoNotOptimize(f.image.data);
    i = i == 0 ? source->FrameCount() - 1 : i - 1;
  }
}

void PngSequential(benchmark::State& state, fs::path dir) {
  Sequential(state, dir, VideoBackend::kLibav);
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  const fs::path d = MakeFixtures();
  const auto ms = benchmark::kMillisecond;
  struct B { const char* name; VideoBackend backend; };
  for (const B& b : {B{"libav", VideoBackend::kLibav}, B{"opencv", VideoBackend::kOpenCv}}) {
    const bool cv = b.backend == VideoBackend::kOpenCv;
    for (const char* take : {"ffv1", "h264", "ffv1_1800", "h264_1800"}) {
      const std::string file = std::string(take) + (take[0] == 'f' ? ".mkv" : ".mp4");
      auto* r = benchmark::RegisterBenchmark((std::string("Open/") + take + "/" + b.name).c_str(),
                                             Open, d / file, b.backend)->Unit(ms);
      // cv::VideoCapture decodes the whole take at open: one iteration of the long ones, and
      // one repetition of the 1,800-frame FFV1 take (about a minute).
      const bool long_take = std::string(take).find("1800") != std::string::npos;
      r->Iterations(cv ? (long_take ? 1 : 3) : 10);
      if (cv && std::string(take) == "ffv1_1800") r->Repetitions(1);
    }
    for (const Take& t : Takes()) {
      if (t.frames != kFrames) continue;
      benchmark::RegisterBenchmark(("Random/" + t.name + "/" + b.name).c_str(), Random,
                                   d / t.file, b.backend)
          ->Unit(ms)->Iterations(cv ? 20 : 60);
      benchmark::RegisterBenchmark(("Sequential/" + t.name + "/" + b.name).c_str(), Sequential,
                                   d / t.file, b.backend)
          ->Unit(ms)->Iterations(60);
    }
    if (!cv) {
      for (const Take& t : Takes()) {
        if (t.frames != kFrames) continue;
        benchmark::RegisterBenchmark(("Play/" + t.name + "/libav").c_str(), Play, d / t.file,
                                     b.backend)->Unit(ms)->Iterations(60);
      }
    }
    benchmark::RegisterBenchmark((std::string("StepBack/h264/") + b.name).c_str(), StepBack,
                                 d / "h264.mp4", b.backend)
        ->Unit(ms)->Iterations(cv ? 10 : 60);
  }
  benchmark::RegisterBenchmark("Sequential/png", PngSequential, d / "png")->Unit(ms)->Iterations(60);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
