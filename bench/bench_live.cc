// Live capture headroom: how many 1080p frames per second the capture pipeline can decode and
// record on this machine. A camera in memory serves pre-encoded frames as fast as the pipeline
// takes them (driver timestamps spaced at 30 fps), so items_per_second is the sustainable
// frame rate of the real pipeline + consumers; at a 30 fps camera the headroom is that / 30.
//
//   build/bench/bench_live --benchmark_min_time=1

#include <benchmark/benchmark.h>

#include <filesystem>
#include <thread>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/live/capture_pipeline.h"
#include "mirrorcap/live/live_camera.h"
#include "mirrorcap/live/pixel_convert.h"
#include "mirrorcap/live/recorder.h"

namespace fs = std::filesystem;
using namespace mirrorcap;

namespace {

cv::Mat Scene(cv::Size size, int k) {
  cv::Mat bgr(size, CV_8UC3);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x)
      bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(60 + 120 * x / size.width, 80 + 100 * y / size.height, 140);
  for (int i = 0; i < 60; ++i)
    cv::circle(bgr, {size.width * (1 + i % 12) / 13 + k, size.height * (1 + i / 12) / 6}, 8,
               {0, 0, 230}, cv::FILLED, cv::LINE_AA);
  cv::Mat noise(size, CV_8UC3);
  cv::randn(noise, 0, 3);
  bgr += noise;
  return bgr;
}

std::vector<std::vector<uint8_t>> Frames(uint32_t fourcc, cv::Size size, int n) {
  std::vector<std::vector<uint8_t>> out;
  for (int k = 0; k < n; ++k) {
    cv::Mat bgr = Scene(size, k);
    std::vector<uint8_t> f;
    if (fourcc == kFourccMjpeg) {
      cv::imencode(".jpg", bgr, f, {cv::IMWRITE_JPEG_QUALITY, 90});
    } else {  // YUYV (OpenCV's full-range YUV: the pixel values do not matter for timing)
      cv::Mat yuv;
      cv::cvtColor(bgr, yuv, cv::COLOR_BGR2YUV);
      f.resize(size.area() * 2);
      for (int i = 0; i < size.area(); i += 2) {
        const cv::Vec3b a = yuv.at<cv::Vec3b>(i), b = yuv.at<cv::Vec3b>(i + 1);
        f[2 * i] = a[0];
        f[2 * i + 1] = static_cast<uint8_t>((a[1] + b[1]) / 2);
        f[2 * i + 2] = b[0];
        f[2 * i + 3] = static_cast<uint8_t>((a[2] + b[2]) / 2);
      }
    }
    out.push_back(std::move(f));
  }
  return out;
}

// A camera in memory: frames on demand, consecutive sequence numbers, 30 fps timestamps.
class MemoryCamera : public LiveCamera {
 public:
  MemoryCamera(uint32_t fourcc, cv::Size size, std::vector<std::vector<uint8_t>> frames, int64_t count)
      : frames_(std::move(frames)), count_(count) {
    description_ = {"memory", "memory", "in-memory camera", "bench", {}, {}};
    config_.fourcc = fourcc;
    config_.size = size;
    config_.bytes_per_line = fourcc == kFourccMjpeg ? 0 : 2 * size.width;
    config_.interval = {1, 30};
    config_.fps = 30;
    config_.buffer_count = 4;
  }
  const CameraDescription& Description() const override { return description_; }
  StreamConfig Configure(const StreamRequest&) override { return config_; }
  const StreamConfig& Config() const override { return config_; }
  std::vector<ControlInfo> Controls() override { return {}; }
  void SetControl(const std::string&, double) override {}
  LockReport LockExposureAndWhiteBalance() override { return {}; }
  std::vector<std::pair<std::string, double>> ExposureControlValues() override { return {}; }
  void Start() override {}
  WaitStatus WaitFrame(int, RawFrame* f, std::string*) override {
    if (next_ >= count_) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
      return WaitStatus::kTimeout;
    }
    const auto& data = frames_[next_ % frames_.size()];
    f->data = data.data();
    f->bytes = data.size();
    f->fourcc = config_.fourcc;
    f->size = config_.size;
    f->bytes_per_line = config_.bytes_per_line;
    f->sequence = static_cast<uint32_t>(next_);
    f->timestamp_ns = 1000000000LL + next_ * 1000000000LL / 30;
    f->buffer_index = 0;
    ++next_;
    return WaitStatus::kFrame;
  }
  void Requeue(const RawFrame&) override {}
  void Stop() override {}

 private:
  CameraDescription description_;
  StreamConfig config_;
  std::vector<std::vector<uint8_t>> frames_;
  int64_t count_, next_ = 0;
};

constexpr int kFramesPerRun = 150;

void RunPipeline(benchmark::State& state, uint32_t fourcc, bool decode, bool record, const std::string& codec) {
  const cv::Size size(1920, 1080);
  const auto frames = Frames(fourcc, size, 8);
  const fs::path dir = fs::temp_directory_path() / ("mirrorcap_bench_live_" + std::to_string(::getpid()));
  int run = 0;
  int64_t written = 0;
  for (auto _ : state) {
    fs::remove_all(dir);
    fs::create_directories(dir);
    MemoryCamera cam(fourcc, size, frames, kFramesPerRun);
    CapturePipeline pipeline(cam, {.max_frames = kFramesPerRun});
    RecorderOptions ro;
    ro.out = dir / ("take" + std::to_string(run++) + ".mkv");
    ro.raw_codec = codec.empty() ? "ffvhuff" : codec;
    ro.reserve_mib = 0;
    Recorder recorder(ro);
    CallbackConsumer decoder([](const LiveFramePtr& f, uint64_t) { benchmark::DoNotOptimize(f->Bgr().data); });
    if (record) pipeline.AddConsumer(&recorder, recorder.QueueOptions());
    // Never drops here: every frame is decoded, so the rate is the decoder's sustainable one.
    if (decode) pipeline.AddConsumer(&decoder, {.name = "decode", .may_drop = false, .max_frames = 100000});
    pipeline.Run();
    if (record) written += recorder.Summary().frames_written;
  }
  fs::remove_all(dir);
  state.SetItemsProcessed(state.iterations() * kFramesPerRun);
  state.counters["frames_written"] = static_cast<double>(written) / std::max<int64_t>(1, state.iterations());
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations() * kFramesPerRun),
                                             benchmark::Counter::kIsRate);
}

void BM_Mjpeg1080p_DecodeAndRecord(benchmark::State& s) { RunPipeline(s, kFourccMjpeg, true, true, ""); }
void BM_Mjpeg1080p_RecordOnly(benchmark::State& s) { RunPipeline(s, kFourccMjpeg, false, true, ""); }
void BM_Mjpeg1080p_DecodeOnly(benchmark::State& s) { RunPipeline(s, kFourccMjpeg, true, false, ""); }
void BM_Yuyv1080p_RecordFfvhuff(benchmark::State& s) { RunPipeline(s, kFourccYuyv, false, true, "ffvhuff"); }
void BM_Yuyv1080p_RecordFfv1(benchmark::State& s) { RunPipeline(s, kFourccYuyv, false, true, "ffv1"); }

void BM_ConvertYuyv1080p(benchmark::State& state) {
  const auto f = Frames(kFourccYuyv, {1920, 1080}, 1);
  cv::Mat bgr;
  std::string why;
  for (auto _ : state) ConvertToBgr(f[0].data(), f[0].size(), kFourccYuyv, {1920, 1080}, 3840, &bgr, &why);
  state.SetItemsProcessed(state.iterations());
}

void BM_DecodeMjpeg1080p(benchmark::State& state) {
  const auto f = Frames(kFourccMjpeg, {1920, 1080}, 1);
  cv::Mat bgr;
  std::string why;
  for (auto _ : state) ConvertToBgr(f[0].data(), f[0].size(), kFourccMjpeg, {1920, 1080}, 0, &bgr, &why);
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

BENCHMARK(BM_Mjpeg1080p_DecodeAndRecord)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Mjpeg1080p_RecordOnly)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Mjpeg1080p_DecodeOnly)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Yuyv1080p_RecordFfvhuff)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Yuyv1080p_RecordFfv1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ConvertYuyv1080p)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DecodeMjpeg1080p)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
