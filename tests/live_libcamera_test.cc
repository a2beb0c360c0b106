// libcamera backend: hardware tests skip where no camera exists; everything around them
// (format mapping, adjustment reports, the lock derived from frame metadata, errors) runs.

#include <libcamera/libcamera.h>

#include "libcamera_camera.h"
#include "live_test_util.h"
#include "mirrorcap/live/capture_pipeline.h"
#include "mirrorcap/live/live_camera.h"

using namespace mirrorcap;
using namespace mirrorcap::live_internal;
namespace lc = libcamera;

TEST(LiveLibcamera, StreamsFromARealCamera) {
  const std::vector<CameraDescription> cams = EnumerateLibcameraCameras();
  if (cams.empty()) GTEST_SKIP() << "no libcamera camera on this machine (needs real hardware)";
  auto cam = OpenCamera(cams[0].id);
  StreamConfig cfg = cam->Configure({.buffer_count = 4});
  EXPECT_TRUE(IsConvertibleFourcc(cfg.fourcc));
  int frames = 0;
  CallbackConsumer c([&](const LiveFramePtr& f, uint64_t) {
    EXPECT_FALSE(f->Bgr().empty()) << f->BgrError();
    ++frames;
  });
  CapturePipeline p(*cam, {.max_frames = 20, .lock_exposure = true});
  p.AddConsumer(&c, {.name = "c", .may_drop = false, .max_frames = 100});
  CaptureSummary s = p.Run();
  EXPECT_EQ(s.end, CaptureEnd::kFrameLimit) << s.message;
  EXPECT_EQ(frames, 20);
}

TEST(LiveLibcamera, EnumerationWithoutCamerasIsEmptyNotAnError) {
  EXPECT_NO_THROW(EnumerateLibcameraCameras());
  EnumerateOptions only_libcamera;
  only_libcamera.v4l2 = false;
  EXPECT_NO_THROW(EnumerateCameras(only_libcamera));
}

TEST(LiveLibcamera, UnknownCameraIdIsAnInputError) {
  live_test::ExpectInputError([] { OpenCamera("imx219-not-here"); }, "imx219-not-here");
}

TEST(LiveLibcamera, FormatsMapToV4l2Fourccs) {
  EXPECT_EQ(LibcameraFourccFor(kFourccGrey), lc::formats::R8.fourcc());
  EXPECT_EQ(V4l2FourccFor(lc::formats::R8.fourcc()), kFourccGrey);
  for (uint32_t f : {kFourccYuyv, kFourccMjpeg, kFourccNv12}) {
    EXPECT_EQ(V4l2FourccFor(LibcameraFourccFor(f)), f);
  }
  EXPECT_EQ(LibcameraFourccFor(kFourccMjpeg), lc::formats::MJPEG.fourcc());
  EXPECT_EQ(LibcameraFourccFor(kFourccNv12), lc::formats::NV12.fourcc());
}

TEST(LiveLibcamera, ValidationAdjustmentsAreReported) {
  lc::StreamConfiguration asked, got;
  asked.pixelFormat = lc::formats::MJPEG;
  asked.size = {1000, 700};
  asked.bufferCount = 4;
  got = asked;
  EXPECT_TRUE(DescribeAdjustments(asked, got).empty());
  got.pixelFormat = lc::formats::YUYV;
  got.size = {1280, 720};
  got.bufferCount = 6;
  const auto adj = DescribeAdjustments(asked, got);
  ASSERT_EQ(adj.size(), 3u);
  EXPECT_EQ(adj[0], "format MJPEG -> YUYV");
  EXPECT_EQ(adj[1], "size 1000x700 -> 1280x720");
  EXPECT_EQ(adj[2], "buffers 4 -> 6");
}

TEST(LiveLibcamera, LockHoldsTheValuesOfTheLastFrame) {
  lc::ControlInfoMap::Map map;
  map.emplace(&lc::controls::AeEnable, lc::ControlInfo(false, true));
  map.emplace(&lc::controls::ExposureTime, lc::ControlInfo(100, 66000));
  map.emplace(&lc::controls::AnalogueGain, lc::ControlInfo(1.0f, 16.0f));
  map.emplace(&lc::controls::AwbEnable, lc::ControlInfo(false, true));
  map.emplace(&lc::controls::ColourGains, lc::ControlInfo(0.0f, 32.0f));
  const lc::ControlInfoMap available(std::move(map), lc::controls::controls);
  lc::ControlList metadata(lc::controls::controls);
  metadata.set(lc::controls::ExposureTime, 12000);
  metadata.set(lc::controls::AnalogueGain, 2.5f);
  metadata.set(lc::controls::ColourGains, {1.8f, 1.4f});

  lc::ControlList out(available);
  LockReport report;
  LockControlsFromMetadata(metadata, available, &out, &report);
  EXPECT_TRUE(report.ok) << (report.problems.empty() ? "" : report.problems[0]);
  EXPECT_EQ(out.get(lc::controls::AeEnable), false);
  EXPECT_EQ(out.get(lc::controls::ExposureTime), 12000);
  EXPECT_FLOAT_EQ(*out.get(lc::controls::AnalogueGain), 2.5f);
  EXPECT_EQ(out.get(lc::controls::AwbEnable), false);
  const auto gains = out.get(lc::controls::ColourGains);
  ASSERT_TRUE(gains.has_value());
  EXPECT_FLOAT_EQ((*gains)[0], 1.8f);
  EXPECT_FLOAT_EQ((*gains)[1], 1.4f);

  // Metadata without the values: the lock says what it could not hold.
  lc::ControlList empty_md(lc::controls::controls);
  lc::ControlList out2(available);
  LockReport partial;
  LockControlsFromMetadata(empty_md, available, &out2, &partial);
  EXPECT_FALSE(partial.ok);
  EXPECT_EQ(partial.problems.size(), 3u);

  // A camera without AE or AWB controls: nothing to lock, and it says so.
  const lc::ControlInfoMap none(lc::ControlInfoMap::Map{}, lc::controls::controls);
  lc::ControlList out3(none);
  LockReport nothing;
  LockControlsFromMetadata(metadata, none, &out3, &nothing);
  EXPECT_FALSE(nothing.ok);
  EXPECT_TRUE(out3.empty());
}
