// The V4L2 backend and the capture pipeline against the emulated device (fake_v4l2).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "live_test_util.h"
#include "mirrorcap/live/capture_pipeline.h"
#include "mirrorcap/live/live_camera.h"
#include "mirrorcap/live/pixel_convert.h"

namespace fs = std::filesystem;
using namespace mirrorcap;
using namespace live_test;

namespace {

// Smooth test images (gradients and soft blobs) so chroma subsampling stays small.
std::vector<cv::Mat> WriteSourceImages(const fs::path& dir, cv::Size size, int n) {
  std::vector<cv::Mat> images;
  for (int k = 0; k < n; ++k) {
    cv::Mat img(size, CV_8UC3);
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x)
        img.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>(40 + 150 * x / size.width),
                                            static_cast<uint8_t>(60 + 120 * y / size.height),
                                            static_cast<uint8_t>(90 + 40 * k));
    cv::circle(img, {size.width / 3 + 20 * k, size.height / 2}, size.height / 6, {30, 40, 200}, -1);
    cv::GaussianBlur(img, img, {0, 0}, 3);
    char name[32];
    std::snprintf(name, sizeof name, "src_%02d.png", k);
    cv::imwrite((dir / name).string(), img);
    images.push_back(img);
  }
  return images;
}

struct Collected {
  std::mutex mutex;
  std::vector<LiveFramePtr> frames;
  std::vector<uint64_t> lost;
};

std::unique_ptr<CallbackConsumer> Collector(Collected* c, bool decode = false) {
  return std::make_unique<CallbackConsumer>([c, decode](const LiveFramePtr& f, uint64_t lost) {
    if (decode) f->Bgr();
    std::lock_guard lock(c->mutex);
    c->frames.push_back(f);
    c->lost.push_back(lost);
  });
}

ConsumerOptions NoDrop(const std::string& name) {
  ConsumerOptions o;
  o.name = name;
  o.may_drop = false;
  o.max_frames = 10000;
  return o;
}

double MeanLuma(const cv::Mat& bgr) {
  cv::Mat g;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  return cv::mean(g)[0];
}

}  // namespace

TEST(LiveV4l2, EmulationIsLoaded) { ASSERT_TRUE(EmulationLoaded()) << "fake_v4l2 not preloaded"; }

TEST(LiveV4l2, EnumeratesFormatsSizesIntervalsAndControls) {
  FakeEnv env({{"FAKE_V4L2_FORMATS", "MJPG,YUYV,H264"}, {"FAKE_V4L2_FPS", "30,15"}});
  setenv("MIRRORCAP_V4L2_DEVICES", kFakeDevice, 1);
  EnumerateOptions only_v4l2;
  only_v4l2.libcamera = false;
  std::vector<CameraDescription> cams = EnumerateCameras(only_v4l2);
  unsetenv("MIRRORCAP_V4L2_DEVICES");
  auto it = std::find_if(cams.begin(), cams.end(), [](const auto& c) { return c.id == kFakeDevice; });
  ASSERT_NE(it, cams.end());
  EXPECT_EQ(it->backend, "v4l2");
  EXPECT_EQ(it->name, "MirrorCap emulated camera");
  ASSERT_EQ(it->formats.size(), 3u);
  EXPECT_EQ(it->formats[0].fourcc, kFourccMjpeg);
  EXPECT_TRUE(it->formats[0].compressed);
  EXPECT_TRUE(it->formats[1].convertible);
  EXPECT_FALSE(it->formats[2].convertible);  // H264
  ASSERT_EQ(it->formats[1].sizes.size(), 3u);
  EXPECT_EQ(it->formats[1].sizes[2].size, cv::Size(1920, 1080));
  ASSERT_EQ(it->formats[1].sizes[2].intervals.size(), 2u);
  EXPECT_DOUBLE_EQ(it->formats[1].sizes[2].intervals[0].Fps(), 30);
  EXPECT_DOUBLE_EQ(it->formats[1].sizes[2].intervals[1].Fps(), 15);
  auto ctl = [&](const std::string& name) {
    return std::find_if(it->controls.begin(), it->controls.end(),
                        [&](const ControlInfo& c) { return c.name == name; });
  };
  ASSERT_NE(ctl("auto_exposure"), it->controls.end());
  EXPECT_EQ(ctl("auto_exposure")->type, ControlType::kMenu);
  EXPECT_EQ(ctl("auto_exposure")->menu.size(), 2u);
  ASSERT_NE(ctl("exposure_time_absolute"), it->controls.end());
  EXPECT_TRUE(ctl("exposure_time_absolute")->inactive);  // auto exposure is on
  EXPECT_NE(ctl("white_balance_automatic"), it->controls.end());
  EXPECT_NE(ctl("gain"), it->controls.end());
}

TEST(LiveV4l2, NegotiationReportsEveryAdjustment) {
  FakeEnv env({{"FAKE_V4L2_MIN_BUFFERS", "6"}});
  auto cam = OpenCamera(kFakeDevice);
  StreamConfig cfg = cam->Configure({.fourcc = kFourccYuyv, .size = {1000, 700}, .fps = 50, .buffer_count = 4});
  EXPECT_EQ(cfg.fourcc, kFourccYuyv);
  EXPECT_EQ(cfg.size, cv::Size(1280, 720));
  EXPECT_DOUBLE_EQ(cfg.fps, 30);
  EXPECT_EQ(cfg.buffer_count, 6);
  EXPECT_EQ(cfg.bytes_per_line, 2560);
  auto has = [&](const std::string& s) {
    return std::find(cfg.adjustments.begin(), cfg.adjustments.end(), s) != cfg.adjustments.end();
  };
  EXPECT_TRUE(has("size 1000x700 -> 1280x720"));
  EXPECT_TRUE(has("fps 50.000 -> 30.000"));
  EXPECT_TRUE(has("buffers 4 -> 6"));
  EXPECT_EQ(cfg.adjustments.size(), 3u);

  StreamConfig exact = cam->Configure({.fourcc = kFourccMjpeg, .size = {640, 480}, .fps = 15, .buffer_count = 6});
  EXPECT_TRUE(exact.adjustments.empty()) << exact.adjustments.front();
  EXPECT_DOUBLE_EQ(exact.fps, 15);

  StreamConfig sub = cam->Configure({.fourcc = kFourccNv12, .size = {640, 480}, .fps = 30, .buffer_count = 6});
  EXPECT_EQ(sub.fourcc, kFourccNv12);  // offered: no change
  FakeEnv h264({{"FAKE_V4L2_FORMATS", "YUYV"}});
  auto cam2 = OpenCamera(kFakeDevice);
  StreamConfig swapped = cam2->Configure({.fourcc = kFourccMjpeg, .size = {640, 480}});
  EXPECT_EQ(swapped.fourcc, kFourccYuyv);
  EXPECT_EQ(swapped.adjustments.at(0), "format MJPG -> YUYV");
}

TEST(LiveV4l2, RefusesWhatItCannotUse) {
  ExpectInputError([] { OpenCamera("/nonexistent/video7"); }, "cannot open");
  ExpectInputError([] { OpenCamera("/dev/null"); }, "not a V4L2 device");
  ExpectInputError([] { OpenCamera("no-such-libcamera-camera"); }, "no-such-libcamera-camera");
  FakeEnv env({{"FAKE_V4L2_FORMATS", "H264"}});
  auto cam = OpenCamera(kFakeDevice);
  ExpectInputError([&] { cam->Configure({}); }, "cannot convert");
  ExpectInputError([&] { cam->Configure({.buffer_count = 2}); }, "buffer_count");
  ExpectInputError([&] { cam->Configure({.size = {640, 0}}); }, "frame size");
  ExpectInputError([&] { cam->Start(); }, "before Configure");
  std::string why;
  EXPECT_FALSE((PipelineOptions{.poll_periods = 0}).Check(&why));
}

TEST(LiveV4l2, EveryFormatStreamsAndConvertsToBgr) {
  const fs::path dir = TempDir("formats");
  const cv::Size size(640, 480);
  const std::vector<cv::Mat> source = WriteSourceImages(dir, size, 3);
  struct Case {
    uint32_t fourcc;
    int pad;
    double mean_tol, max_tol;
  };
  // Tolerances: YUV rounding and 4:2:2 / 4:2:0 chroma on smooth images; JPEG quality 90.
  for (const Case& c : {Case{kFourccYuyv, 0, 2.0, 40}, Case{kFourccYuyv, 64, 2.0, 40},
                        Case{kFourccNv12, 0, 2.5, 60}, Case{kFourccMjpeg, 0, 2.5, 60},
                        Case{kFourccGrey, 0, 0, 0}}) {
    SCOPED_TRACE(FourccToString(c.fourcc) + " pad " + std::to_string(c.pad));
    FakeEnv env({{"FAKE_V4L2_SOURCE", dir.string()}, {"FAKE_V4L2_PATTERN_FRAMES", "3"},
                 {"FAKE_V4L2_NO_AUTO", "1"}, {"FAKE_V4L2_PAD_BYTES", std::to_string(c.pad)}});
    auto cam = OpenCamera(kFakeDevice);
    StreamConfig cfg = cam->Configure({.fourcc = c.fourcc, .size = size, .fps = 30});
    ASSERT_TRUE(cfg.adjustments.empty());
    if (c.fourcc != kFourccMjpeg) {
      EXPECT_EQ(cfg.bytes_per_line, (c.fourcc == kFourccYuyv ? 2 * size.width : size.width) + c.pad);
    }
    Collected got;
    auto consumer = Collector(&got, true);
    CapturePipeline pipeline(*cam, {.max_frames = 6});
    pipeline.AddConsumer(consumer.get(), NoDrop("collector"));
    CaptureSummary s = pipeline.Run();
    EXPECT_EQ(s.end, CaptureEnd::kFrameLimit) << s.message;
    ASSERT_EQ(got.frames.size(), 6u);
    EXPECT_EQ(s.driver_dropped, 0);
    for (size_t i = 0; i < got.frames.size(); ++i) {
      const LiveFrame& f = *got.frames[i];
      EXPECT_EQ(f.index, static_cast<int64_t>(i));
      if (i > 0) {
        EXPECT_EQ(f.sequence, got.frames[i - 1]->sequence + 1);
        EXPECT_NEAR((f.timestamp_ns - got.frames[i - 1]->timestamp_ns) / 1e6, 1000.0 / 30, 0.01);
      }
      EXPECT_TRUE(f.driver_timestamp);
      const cv::Mat& bgr = f.Bgr();
      ASSERT_FALSE(bgr.empty()) << f.BgrError();
      cv::Mat truth = source[f.sequence % 3];
      if (c.fourcc == kFourccGrey) {
        cv::Mat g;
        cv::cvtColor(truth, g, cv::COLOR_BGR2GRAY);
        cv::cvtColor(g, truth, cv::COLOR_GRAY2BGR);
      }
      cv::Mat diff;
      cv::absdiff(bgr, truth, diff);
      double max_diff;
      cv::minMaxLoc(diff.reshape(1), nullptr, &max_diff);
      const double mean_diff = cv::mean(diff.reshape(1))[0];
      EXPECT_LE(mean_diff, c.mean_tol + 0.6) << "frame " << i;
      EXPECT_LE(max_diff, c.max_tol + 3) << "frame " << i;
    }
  }
  fs::remove_all(dir);
}

TEST(LiveV4l2, SlowPreviewDropsAndSaysSoRecordingQueueDoesNot) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}, {"FAKE_V4L2_FPS", "30"}});
  auto cam = OpenCamera(kFakeDevice);
  cam->Configure({.fourcc = kFourccYuyv, .fps = 30});
  Collected all;
  auto collector = Collector(&all);
  std::atomic<int> previewed{0};
  CallbackConsumer slow([&](const LiveFramePtr& f, uint64_t) {
    f->Bgr();
    ++previewed;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  });
  CapturePipeline pipeline(*cam, {.max_frames = 45});
  pipeline.AddConsumer(&slow, {.name = "preview", .may_drop = true, .max_frames = 2});
  pipeline.AddConsumer(collector.get(), NoDrop("recording"));
  CaptureSummary s = pipeline.Run();
  EXPECT_EQ(s.end, CaptureEnd::kFrameLimit);
  EXPECT_EQ(s.driver_dropped, 0);  // the driver never starves: buffers are requeued at once
  ASSERT_EQ(all.frames.size(), 45u);
  for (size_t i = 1; i < all.frames.size(); ++i)
    EXPECT_EQ(all.frames[i]->sequence, all.frames[i - 1]->sequence + 1);
  ASSERT_EQ(s.consumers.size(), 2u);
  EXPECT_EQ(s.consumers[0].name, "preview");
  EXPECT_GT(s.consumers[0].dropped, 20);
  // Every frame was either shown or counted as dropped (the queue drains at the end).
  EXPECT_EQ(previewed.load() + s.consumers[0].dropped, 45);
  EXPECT_EQ(s.consumers[1].dropped, 0);
  EXPECT_TRUE(s.IsComplete());  // preview drops do not make a take incomplete
}

TEST(LiveV4l2, MissedFramesAreCountedFromSequenceGaps) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}, {"FAKE_V4L2_SKIP_SEQ", "5,6,20"}});
  auto cam = OpenCamera(kFakeDevice);
  cam->Configure({.fourcc = kFourccMjpeg});
  Collected got;
  auto collector = Collector(&got);
  CapturePipeline pipeline(*cam, {.max_frames = 30});
  pipeline.AddConsumer(collector.get(), NoDrop("recording"));
  CaptureSummary s = pipeline.Run();
  EXPECT_EQ(s.driver_dropped, 3);
  EXPECT_FALSE(s.IsComplete());
  ASSERT_EQ(got.frames.size(), 30u);
  EXPECT_EQ(got.frames[5]->sequence, 7u);
  EXPECT_EQ(got.frames[5]->dropped_before, 2u);
  EXPECT_EQ(got.frames[18]->sequence, 21u);
  EXPECT_EQ(got.frames[18]->dropped_before, 1u);
  // The gap shows in the driver timestamps too: three periods, not one.
  EXPECT_NEAR((got.frames[5]->timestamp_ns - got.frames[4]->timestamp_ns) / 1e6, 3000.0 / 30, 0.01);
}

TEST(LiveV4l2, DeviceVanishingEndsTheCaptureCleanly) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}, {"FAKE_V4L2_VANISH_AFTER", "20"}});
  auto cam = OpenCamera(kFakeDevice);
  cam->Configure({.fourcc = kFourccYuyv});
  Collected got;
  auto collector = Collector(&got);
  CapturePipeline pipeline(*cam, {.max_frames = 100});
  pipeline.AddConsumer(collector.get(), NoDrop("recording"));
  CaptureSummary s = pipeline.Run();
  EXPECT_EQ(s.end, CaptureEnd::kDeviceLost);
  EXPECT_NE(s.message.find("ENODEV"), std::string::npos) << s.message;
  EXPECT_EQ(s.frames_delivered, 20);
  EXPECT_EQ(got.frames.size(), 20u);
  EXPECT_FALSE(s.IsComplete());
}

TEST(LiveV4l2, ExposureLockHoldsBrightnessConstant) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}, {"FAKE_V4L2_PATTERN_FRAMES", "1"}});
  auto run = [](bool lock, LockReport* report) {
    auto cam = OpenCamera(kFakeDevice);
    cam->Configure({.fourcc = kFourccYuyv});
    std::vector<double> luma;
    CallbackConsumer c([&](const LiveFramePtr& f, uint64_t) { luma.push_back(MeanLuma(f->Bgr())); });
    CapturePipeline pipeline(*cam, {.max_frames = 30, .warm_up_frames = 2, .lock_exposure = lock});
    pipeline.AddConsumer(&c, NoDrop("luma"));
    pipeline.Run();
    if (report) {
      for (const ControlInfo& ci : cam->Controls()) {
        if (ci.name == "auto_exposure") {
          EXPECT_EQ(ci.value, 1);
        }
        if (ci.name == "gain_automatic" || ci.name == "white_balance_automatic") {
          EXPECT_EQ(ci.value, 0);
        }
        if (ci.name == "exposure_time_absolute") {
          EXPECT_FALSE(ci.inactive);
        }
      }
    }
    auto [lo, hi] = std::minmax_element(luma.begin(), luma.end());
    return *hi - *lo;
  };
  // Auto exposure drifts over a second of frames; once locked, nothing moves.
  EXPECT_GT(run(false, nullptr), 8.0);
  LockReport report;
  EXPECT_LT(run(true, &report), 0.01);

  auto cam = OpenCamera(kFakeDevice);
  LockReport direct = cam->LockExposureAndWhiteBalance();
  EXPECT_TRUE(direct.ok) << (direct.problems.empty() ? "" : direct.problems[0]);
  auto held = [&](const std::string& prefix) {
    return std::any_of(direct.held.begin(), direct.held.end(),
                       [&](const std::string& h) { return h.rfind(prefix, 0) == 0; });
  };
  EXPECT_TRUE(held("auto_exposure=1"));
  EXPECT_TRUE(held("exposure_time_absolute="));
  EXPECT_TRUE(held("gain_automatic=0"));
  EXPECT_TRUE(held("gain="));
  EXPECT_TRUE(held("white_balance_automatic=0"));
  EXPECT_TRUE(held("white_balance_temperature="));
  EXPECT_TRUE(held("exposure_dynamic_framerate=0"));

  FakeEnv manual_only({{"FAKE_V4L2_NO_AUTO", "1"}});
  auto plain = OpenCamera(kFakeDevice);
  LockReport none = plain->LockExposureAndWhiteBalance();
  EXPECT_FALSE(none.ok);
  ASSERT_FALSE(none.problems.empty());
  EXPECT_NE(none.problems.back().find("nothing to lock"), std::string::npos);
}

TEST(LiveV4l2, ControlsAreSettableAndCheckedByName) {
  FakeEnv env({});
  auto cam = OpenCamera(kFakeDevice);
  cam->SetControl("brightness", 77);
  auto controls = cam->Controls();
  auto b = std::find_if(controls.begin(), controls.end(), [](const auto& c) { return c.name == "brightness"; });
  ASSERT_NE(b, controls.end());
  EXPECT_EQ(b->value, 77);
  ExpectInputError([&] { cam->SetControl("no_such_control", 1); }, "no control named");
  ExpectInputError([&] { cam->SetControl("brightness", 999); }, "outside 0..255");
  // Exposure cannot be written while auto exposure owns it: the driver's refusal is reported.
  ExpectInputError([&] { cam->SetControl("exposure_time_absolute", 100); }, "cannot set control");
}

TEST(LivePixelConvert, RawFormatsMatchOpenCvReferenceAndRejectBadBuffers) {
  const cv::Size size(64, 32);
  cv::Mat yuyv(size.height, size.width * 2, CV_8U);
  cv::RNG rng(7);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width * 2; ++x)
      yuyv.at<uint8_t>(y, x) = static_cast<uint8_t>((x % 2) ? 100 + rng.uniform(0, 50) : 30 + rng.uniform(0, 190));
  cv::Mat mine, ref;
  std::string why;
  ASSERT_TRUE(ConvertToBgr(yuyv.data, yuyv.total(), kFourccYuyv, size, size.width * 2, &mine, &why)) << why;
  cv::cvtColor(yuyv.reshape(2), ref, cv::COLOR_YUV2BGR_YUY2);
  cv::Mat diff;
  cv::absdiff(mine, ref, diff);
  double max_diff;
  cv::minMaxLoc(diff.reshape(1), nullptr, &max_diff);
  EXPECT_LE(max_diff, 12);  // two BT.601 implementations; chroma interpolation differs slightly
  EXPECT_LE(cv::mean(diff.reshape(1))[0], 3);

  EXPECT_FALSE(ConvertToBgr(yuyv.data, 100, kFourccYuyv, size, size.width * 2, &mine, &why));
  EXPECT_NE(why.find("short buffer"), std::string::npos) << why;
  EXPECT_FALSE(ConvertToBgr(yuyv.data, yuyv.total(), kFourccYuyv, {63, 32}, 128, &mine, &why));
  EXPECT_NE(why.find("even"), std::string::npos) << why;
  const uint8_t junk[] = {1, 2, 3, 4, 5, 6};
  EXPECT_FALSE(ConvertToBgr(junk, sizeof junk, kFourccMjpeg, size, 0, &mine, &why));
  EXPECT_NE(why.find("SOI"), std::string::npos) << why;
  std::vector<uchar> jpeg;
  cv::imencode(".jpg", cv::Mat(size, CV_8UC3, cv::Scalar(10, 200, 30)), jpeg);
  jpeg.resize(jpeg.size() / 3);  // truncated in transfer
  cv::Mat out;
  const bool ok = ConvertToBgr(jpeg.data(), jpeg.size(), kFourccMjpeg, size, 0, &out, &why);
  if (ok) {
    EXPECT_EQ(out.size(), size);  // libjpeg may pad a truncated scan; it never crashes
  }
  EXPECT_FALSE(ConvertToBgr(junk, sizeof junk, MakeFourcc('H', '2', '6', '4'), size, 0, &mine, &why));
  EXPECT_EQ(FourccToString(kFourccMjpeg), "MJPG");
  EXPECT_EQ(ParseFourcc("gray", "--format"), kFourccGrey);
  ExpectInputError([] { ParseFourcc("bogus", "--format"); }, "--format: unknown pixel format 'bogus'");
}
