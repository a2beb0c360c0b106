// Take recording from the emulated camera, replayed through OpenReplay.

#include <sys/statvfs.h>

#include <chrono>
#include <fstream>
#include <cmath>
#include <mutex>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "live_test_util.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/live/capture_pipeline.h"
#include "mirrorcap/live/live_camera.h"
#include "mirrorcap/live/recorder.h"

extern "C" {
#include <libavformat/avformat.h>
}

namespace fs = std::filesystem;
using namespace mirrorcap;
using namespace live_test;

namespace {

// Every packet of the first video stream, as stored.
std::vector<std::vector<uint8_t>> ReadPackets(const fs::path& file, std::string* codec) {
  AVFormatContext* ctx = nullptr;
  std::vector<std::vector<uint8_t>> out;
  if (avformat_open_input(&ctx, file.c_str(), nullptr, nullptr) < 0) return out;
  avformat_find_stream_info(ctx, nullptr);
  *codec = avcodec_get_name(ctx->streams[0]->codecpar->codec_id);
  AVPacket* pkt = av_packet_alloc();
  while (av_read_frame(ctx, pkt) >= 0) {
    out.emplace_back(pkt->data, pkt->data + pkt->size);
    av_packet_unref(pkt);
  }
  av_packet_free(&pkt);
  avformat_close_input(&ctx);
  return out;
}

struct Take {
  CaptureSummary capture;
  TakeSummary take;
  std::vector<LiveFramePtr> live;  // every frame the pipeline delivered
  nlohmann::json metadata;
  int64_t previewed = 0;
};

// Records from the emulated device with a collector (and optionally a preview) beside the
// recorder. `during` runs on the calling thread while the capture runs.
Take Record(const StreamRequest& request, const PipelineOptions& popts, const RecorderOptions& ropts,
            bool preview = false, const std::function<void(CapturePipeline&)>& during = {}) {
  Take t;
  auto cam = OpenCamera(kFakeDevice);
  cam->Configure(request);
  Recorder recorder(ropts);
  std::mutex m;
  CallbackConsumer collector([&](const LiveFramePtr& f, uint64_t) {
    std::lock_guard lock(m);
    t.live.push_back(f);
  });
  PreviewConsumer view;
  CapturePipeline pipeline(*cam, popts);
  pipeline.AddConsumer(&recorder, recorder.QueueOptions());
  pipeline.AddConsumer(&collector, {.name = "collector", .may_drop = false, .max_frames = 100000});
  if (preview) pipeline.AddConsumer(&view, {.name = "preview", .may_drop = true, .max_frames = 2, .nice = 5});
  pipeline.Start();
  if (during) during(pipeline);
  t.capture = pipeline.Wait();
  t.take = recorder.Summary();
  t.previewed = view.Converted();
  t.metadata = ReadJsonFile(t.take.metadata);
  return t;
}

double MeanDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  return cv::mean(d.reshape(1))[0];
}

bool Identical(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  cv::Mat d;
  cv::absdiff(a, b, d);
  return cv::countNonZero(d.reshape(1)) == 0;
}

void ExpectMetadataMatches(const Take& t, int64_t frames) {
  const auto& j = t.metadata;
  EXPECT_EQ(j["format"], "mirrorcap-take");
  EXPECT_EQ(j["frames"].get<int64_t>(), frames);
  EXPECT_EQ(j["frame_sequence"].size(), static_cast<size_t>(frames));
  EXPECT_EQ(j["frame_timestamp_ns"].size(), static_cast<size_t>(frames));
  EXPECT_EQ(j["device"]["id"], kFakeDevice);
  EXPECT_FALSE(j["start_time_utc"].get<std::string>().empty());
  for (int64_t i = 0; i < frames && i < static_cast<int64_t>(t.live.size()); ++i) {
    EXPECT_EQ(j["frame_sequence"][i].get<uint32_t>(), t.live[i]->sequence);
    EXPECT_EQ(j["frame_timestamp_ns"][i].get<int64_t>(), t.live[i]->timestamp_ns);
  }
}

void ExpectNoTemporaryFiles(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().rfind(".tmp-", 0), std::string::npos) << e.path();
}

}  // namespace

TEST(LiveRecord, MjpegTakeStoresTheCameraBitstreamExactlyAndReplays) {
  FakeEnv env({});
  const fs::path dir = TempDir("mjpeg");
  Take t = Record({.fourcc = kFourccMjpeg, .size = {640, 480}, .fps = 30}, {.max_frames = 45},
                  {.out = dir / "take.mkv"});
  EXPECT_TRUE(t.take.complete) << t.take.message;
  EXPECT_EQ(t.take.end_reason, "frame_limit");
  ASSERT_EQ(t.take.frames_written, 45);
  ASSERT_EQ(t.live.size(), 45u);
  std::string codec;
  const auto packets = ReadPackets(dir / "take.mkv", &codec);
  EXPECT_EQ(codec, "mjpeg");
  ASSERT_EQ(packets.size(), 45u);
  for (size_t i = 0; i < packets.size(); ++i)
    EXPECT_TRUE(packets[i] == t.live[i]->data) << "packet " << i << " differs from what the camera sent";
  ExpectMetadataMatches(t, 45);
  EXPECT_EQ(t.metadata["status"], "complete");
  EXPECT_TRUE(t.metadata["complete"].get<bool>());
  EXPECT_EQ(t.metadata["stream"]["format"], "MJPG");
  EXPECT_EQ(t.metadata["container"], "matroska");

  auto replay = OpenReplay(dir / "take.mkv");
  ASSERT_EQ(replay->FrameCount(), 45);
  EXPECT_EQ(replay->FrameSize(), cv::Size(640, 480));
  EXPECT_NEAR(replay->Fps(), 30, 0.01);
  for (int i : {0, 1, 17, 44, 30, 2}) {
    const cv::Mat img = replay->Read(i).image;
    // FFmpeg's and libjpeg-turbo's JPEG decoders round differently by a level or so; the
    // frame order is exact: the replayed frame is far closer to its own live frame.
    const double own = MeanDiff(img, t.live[i]->Bgr());
    EXPECT_LT(own, 1.5) << "frame " << i;
    const int other = i == 44 ? 43 : i + 1;
    EXPECT_GT(MeanDiff(img, t.live[other]->Bgr()), own + 0.5) << "frame " << i;
    // No frame was dropped here, so the nominal grid and the driver clock agree.
    EXPECT_NEAR(replay->TimestampS(i), (t.live[i]->timestamp_ns - t.live[0]->timestamp_ns) / 1e9, 0.0011);
  }
  ExpectNoTemporaryFiles(dir);
  fs::remove_all(dir);
}

TEST(LiveRecord, RawTakesAreLosslessAndReplayPixelIdentical) {
  struct Case {
    uint32_t fourcc;
    std::string codec, expect_codec;
  };
  for (const Case& c : {Case{kFourccYuyv, "ffvhuff", "ffvhuff"}, Case{kFourccNv12, "ffv1", "ffv1"},
                        Case{kFourccGrey, "ffvhuff", "ffvhuff"}, Case{kFourccYuyv, "ffv1", "ffv1"}}) {
    SCOPED_TRACE(FourccToString(c.fourcc) + " " + c.codec);
    FakeEnv env({{"FAKE_V4L2_PATTERN_FRAMES", "7"}});  // auto exposure on: every frame differs
    const fs::path dir = TempDir("raw");
    Take t = Record({.fourcc = c.fourcc, .size = {640, 480}}, {.max_frames = 20},
                    {.out = dir / "take.mkv", .raw_codec = c.codec});
    EXPECT_TRUE(t.take.complete) << t.take.message;
    ASSERT_EQ(t.take.frames_written, 20);
    std::string codec;
    EXPECT_EQ(ReadPackets(dir / "take.mkv", &codec).size(), 20u);
    EXPECT_EQ(codec, c.expect_codec);
    ExpectMetadataMatches(t, 20);
    auto replay = OpenReplay(dir / "take.mkv");
    ASSERT_EQ(replay->FrameCount(), 20);
    for (int i : {0, 1, 2, 19, 10, 3, 4, 5}) {
      const cv::Mat img = replay->Read(i).image;
      EXPECT_TRUE(Identical(img, t.live[i]->Bgr()))
          << "frame " << i << " mean diff " << MeanDiff(img, t.live[i]->Bgr());
    }
    fs::remove_all(dir);
  }
}

TEST(LiveRecord, ImageSequenceTakesReplayPixelIdentical) {
  for (uint32_t fourcc : {kFourccMjpeg, kFourccYuyv}) {
    SCOPED_TRACE(FourccToString(fourcc));
    FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}});
    const fs::path dir = TempDir("seq");
    Take t = Record({.fourcc = fourcc}, {.max_frames = 12}, {.out = dir / "take"});
    EXPECT_TRUE(t.take.complete) << t.take.message;
    ASSERT_EQ(t.take.frames_written, 12);
    EXPECT_TRUE(fs::exists(dir / "take" / "take.json"));
    EXPECT_EQ(t.metadata["container"], "image_sequence");
    if (fourcc == kFourccMjpeg) {
      std::ifstream in(dir / "take" / "frame_000003.jpg", std::ios::binary);
      std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      EXPECT_TRUE(bytes == t.live[3]->data);
    }
    auto replay = OpenReplay(dir / "take");
    ASSERT_EQ(replay->FrameCount(), 12);
    for (int i : {0, 5, 11})
      EXPECT_TRUE(Identical(replay->Read(i).image, t.live[i]->Bgr())) << "frame " << i;
    fs::remove_all(dir);
  }
}

TEST(LiveRecord, UnpluggedMidTakeLeavesAPlayableFileMatchingItsMetadata) {
  FakeEnv env({{"FAKE_V4L2_VANISH_AFTER", "40"}});
  const fs::path dir = TempDir("unplug");
  Take t = Record({.fourcc = kFourccMjpeg, .size = {1280, 720}}, {.max_frames = 300},
                  {.out = dir / "take.mkv"});
  EXPECT_FALSE(t.take.complete);
  EXPECT_EQ(t.take.end_reason, "device_lost");
  EXPECT_EQ(t.take.frames_written, 40);
  EXPECT_EQ(t.metadata["status"], "incomplete");
  EXPECT_FALSE(t.metadata["complete"].get<bool>());
  ExpectMetadataMatches(t, 40);
  auto replay = OpenReplay(dir / "take.mkv");
  EXPECT_EQ(replay->FrameCount(), t.metadata["frames"].get<int>());
  EXPECT_FALSE(replay->Read(39).image.empty());
  ExpectNoTemporaryFiles(dir);
  fs::remove_all(dir);
}

TEST(LiveRecord, TakeWithCameraDropsReplaysEveryStoredFrameAndCountsTheGaps) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}, {"FAKE_V4L2_SKIP_SEQ", "3,4,5,10"}});
  const fs::path dir = TempDir("gaps");
  Take t = Record({.fourcc = kFourccYuyv}, {.max_frames = 30}, {.out = dir / "take.mkv"});
  EXPECT_FALSE(t.take.complete);  // frames are missing, though the take ended as asked
  EXPECT_EQ(t.take.end_reason, "frame_limit");
  EXPECT_EQ(t.take.dropped_by_camera, 4);
  EXPECT_EQ(t.metadata["dropped"]["camera"], 4);
  EXPECT_EQ(t.metadata["frame_sequence"][3], 6);
  ExpectMetadataMatches(t, 30);
  auto replay = OpenReplay(dir / "take.mkv");
  ASSERT_EQ(replay->FrameCount(), 30);
  for (int i : {2, 3, 29}) EXPECT_TRUE(Identical(replay->Read(i).image, t.live[i]->Bgr())) << i;
  fs::remove_all(dir);
}

TEST(LiveRecord, InterruptedTakeIsFinalisedAndMarkedIncomplete) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "640x480"}});
  const fs::path dir = TempDir("interrupt");
  Take t = Record({.fourcc = kFourccYuyv}, {}, {.out = dir / "take.mkv"}, false,
                  [](CapturePipeline& p) {
                    std::this_thread::sleep_for(std::chrono::milliseconds(700));
                    p.RequestStop(CaptureEnd::kInterrupted);
                  });
  EXPECT_FALSE(t.take.complete);
  EXPECT_EQ(t.take.end_reason, "interrupted");
  EXPECT_GT(t.take.frames_written, 5);
  ExpectMetadataMatches(t, t.take.frames_written);
  auto replay = OpenReplay(dir / "take.mkv");
  EXPECT_EQ(replay->FrameCount(), t.take.frames_written);
  const int last = replay->FrameCount() - 1;
  EXPECT_TRUE(Identical(replay->Read(last).image, t.live[last]->Bgr()));
  fs::remove_all(dir);
}

TEST(LiveRecord, DiskNearlyFullEndsTheTakeBeforeFramesAreLost) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}});
  const fs::path dir = TempDir("diskfull");
  struct statvfs s {};
  ASSERT_EQ(statvfs(dir.c_str(), &s), 0);
  const int64_t free_mib = static_cast<int64_t>(s.f_bavail) * s.f_frsize >> 20;
  // A reserve above the free space: the first check finds the disk "nearly full".
  Take t = Record({.fourcc = kFourccMjpeg}, {.max_frames = 300},
                  {.out = dir / "take.mkv", .reserve_mib = free_mib + 64});
  EXPECT_FALSE(t.take.complete);
  EXPECT_EQ(t.take.end_reason, "disk_full");
  EXPECT_NE(t.take.message.find("disk nearly full"), std::string::npos) << t.take.message;
  EXPECT_EQ(t.capture.end, CaptureEnd::kConsumerEnded);
  EXPECT_LT(t.take.frames_written, 300);
  EXPECT_EQ(t.take.lost_writing, 0);  // the queued frames were still written
  EXPECT_EQ(t.take.frames_written, static_cast<int64_t>(t.live.size()));
  auto replay = OpenReplay(dir / "take.mkv");
  EXPECT_EQ(replay->FrameCount(), t.metadata["frames"].get<int>());
  fs::remove_all(dir);
}

TEST(LiveRecord, OutputPathsAndOptionsAreChecked) {
  const fs::path dir = TempDir("paths");
  ExpectInputError([&] { Recorder r({.out = dir / "missing" / "take.mkv"}); }, "does not exist");
  WriteFileAtomic(dir / "old.mkv", "x");
  ExpectInputError([&] { Recorder r({.out = dir / "old.mkv"}); }, "already exists");
  ExpectInputError([&] { Recorder r({.out = dir / "take.avi"}); }, "must be a .mkv file or a folder");
  fs::create_directories(dir / "full");
  WriteFileAtomic(dir / "full" / "frame_000000.png", "x");
  ExpectInputError([&] { Recorder r({.out = dir / "full"}); }, "not an empty folder");
  ExpectInputError([&] { Recorder r({.out = dir / "t.mkv", .raw_codec = "x264"}); }, "raw codec");
  ExpectInputError([&] { Recorder r({.out = ""}); }, "no output path");
  EXPECT_EQ(Recorder::MetadataPathFor("/a/b/take.mkv"), fs::path("/a/b/take.json"));
  EXPECT_EQ(Recorder::MetadataPathFor("/a/b/take"), fs::path("/a/b/take/take.json"));
  fs::remove_all(dir);
}

namespace {

// The acceptance run: 1080p MJPEG at 30 fps decoded (preview), recorded, replayed.
void AcceptanceRun(double seconds) {
  FakeEnv env({});
  const fs::path dir = TempDir("accept");
  const auto start = std::chrono::steady_clock::now();
  Take t = Record({.fourcc = kFourccMjpeg, .size = {1920, 1080}, .fps = 30},
                  {.max_seconds = seconds}, {.out = dir / "take.mkv"}, true);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const int64_t expected = std::llround(seconds * 30);
  std::printf("[ acceptance ] %.0f s 1080p MJPEG: %lld frames recorded, %lld dropped by camera, "
              "%lld lost in queue, %lld previewed (decoded), %.1f s wall\n",
              seconds, static_cast<long long>(t.take.frames_written),
              static_cast<long long>(t.take.dropped_by_camera), static_cast<long long>(t.take.lost_in_queue),
              static_cast<long long>(t.previewed), wall);
  EXPECT_TRUE(t.take.complete) << t.take.message;
  EXPECT_EQ(t.take.frames_written, expected);
  EXPECT_EQ(t.take.dropped_by_camera, 0);
  EXPECT_EQ(t.take.lost_in_queue, 0);
  EXPECT_EQ(t.capture.driver_dropped, 0);
  // Preview may drop under load; it says how many, and shows or drops every frame.
  ASSERT_EQ(t.capture.consumers.size(), 3u);
  const ConsumerStats& preview = t.capture.consumers[2];
  EXPECT_GT(t.previewed, 0);
  EXPECT_EQ(t.previewed + preview.dropped, expected);
  std::printf("[ acceptance ] preview: %lld shown, %lld dropped\n", static_cast<long long>(t.previewed),
              static_cast<long long>(preview.dropped));
  auto replay = OpenReplay(dir / "take.mkv");
  EXPECT_EQ(replay->FrameCount(), expected);
  EXPECT_EQ(t.metadata["frames"].get<int64_t>(), expected);
  fs::remove_all(dir);
}

}  // namespace

TEST(LiveRecord, Acceptance1080pMjpeg5s) { AcceptanceRun(5); }
// The full 60 s run, by hand: live_test --gtest_also_run_disabled_tests --gtest_filter=*60s*
TEST(LiveRecord, DISABLED_Acceptance1080pMjpeg60s) { AcceptanceRun(60); }
