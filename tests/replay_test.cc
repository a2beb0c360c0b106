// Video replay through the libav reader (issue 12): random access equals a sequential decode
// pixel for pixel for every codec Debian's ffmpeg writes; damaged and truncated files; the
// frame cache and prefetch. Files are made here with the ffmpeg CLI (small, few frames).

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/pixdesc.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <random>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "mirrorcap/capture/frame_cache.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/common/errors.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace mirrorcap;

namespace {

constexpr int kFrames = 36;

bool HaveEncoder(const std::string& name) {
  static const std::string list = test_util::Shell("ffmpeg -hide_banner -encoders").out;
  return list.find(" " + name + " ") != std::string::npos;
}

// Makes `file` from 36 frames of FFmpeg's moving test pattern with the given output options.
bool Encode(const fs::path& file, const std::string& options, int frames = kFrames,
            const std::string& size = "160x96") {
  const auto r = test_util::Shell("ffmpeg -nostdin -v error -y -f lavfi -i testsrc2=size=" + size +
                                  ":rate=30 -frames:v " + std::to_string(frames) + " " + options +
                                  " '" + file.string() + "'");
  if (r.code != 0) std::fprintf(stderr, "ffmpeg failed: %s\n", r.out.c_str());
  return r.code == 0;
}

// The reference: every packet decoded in file order by a plain libav loop (one thread), the
// output converted as replay converts it (swscale, bicubic, BGR24 or BGR48).
struct Sequential {
  std::vector<int64_t> pts;
  std::vector<cv::Mat> images;
  double time_base = 0;
};

Sequential DecodeSequentially(const fs::path& file) {
  Sequential out;
  AVFormatContext* fmt = nullptr;
  if (avformat_open_input(&fmt, file.c_str(), nullptr, nullptr) < 0) return out;
  avformat_find_stream_info(fmt, nullptr);
  const int si = av_find_best_stream(fmt, AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
  const AVCodec* codec = avcodec_find_decoder(fmt->streams[si]->codecpar->codec_id);
  AVCodecContext* ctx = avcodec_alloc_context3(codec);
  avcodec_parameters_to_context(ctx, fmt->streams[si]->codecpar);
  ctx->pkt_timebase = fmt->streams[si]->time_base;
  ctx->thread_count = 1;
  avcodec_open2(ctx, codec, nullptr);
  out.time_base = av_q2d(fmt->streams[si]->time_base);
  AVPacket* pkt = av_packet_alloc();
  AVFrame* frame = av_frame_alloc();
  SwsContext* sws = nullptr;
  auto receive = [&] {
    while (avcodec_receive_frame(ctx, frame) == 0) {
      const auto* desc = av_pix_fmt_desc_get(static_cast<AVPixelFormat>(frame->format));
      const bool deep = desc->comp[0].depth > 8;
      sws = sws_getCachedContext(sws, frame->width, frame->height,
                                 static_cast<AVPixelFormat>(frame->format), frame->width,
                                 frame->height, deep ? AV_PIX_FMT_BGR48 : AV_PIX_FMT_BGR24,
                                 SWS_BICUBIC, nullptr, nullptr, nullptr);
      cv::Mat img(frame->height, frame->width, deep ? CV_16UC3 : CV_8UC3);
      uint8_t* dst[4] = {img.data, nullptr, nullptr, nullptr};
      int step[4] = {static_cast<int>(img.step[0]), 0, 0, 0};
      sws_scale(sws, frame->data, frame->linesize, 0, frame->height, dst, step);
      out.pts.push_back(frame->pts != AV_NOPTS_VALUE ? frame->pts : frame->best_effort_timestamp);
      out.images.push_back(img);
      av_frame_unref(frame);
    }
  };
  while (av_read_frame(fmt, pkt) >= 0) {
    if (pkt->stream_index == si) avcodec_send_packet(ctx, pkt);
    av_packet_unref(pkt);
    receive();
  }
  avcodec_send_packet(ctx, nullptr);
  receive();
  sws_freeContext(sws);
  av_frame_free(&frame);
  av_packet_free(&pkt);
  avcodec_free_context(&ctx);
  avformat_close_input(&fmt);
  return out;
}

bool Identical(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  cv::Mat d;
  cv::absdiff(a, b, d);
  return cv::countNonZero(d.reshape(1)) == 0;
}

void ExpectError(const std::function<void()>& f, const std::vector<std::string>& needles) {
  try {
    f();
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    for (const auto& n : needles) EXPECT_NE(what.find(n), std::string::npos) << what;
  }
}

std::vector<int> Shuffled(int n, unsigned seed) {
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(seed));
  return order;
}

struct CodecCase {
  std::string name, encoder, file, options;
  int depth = CV_8U;
};

void PrintTo(const CodecCase& c, std::ostream* os) { *os << c.name; }

}  // namespace

class ReplayCodec : public ::testing::TestWithParam<CodecCase> {};

TEST_P(ReplayCodec, RandomAccessEqualsSequentialDecode) {
  const CodecCase& c = GetParam();
  if (!HaveEncoder(c.encoder)) GTEST_SKIP() << "ffmpeg here has no " << c.encoder << " encoder";
  const fs::path dir = test_util::ScratchDir("replay_" + c.name);
  const fs::path file = dir / c.file;
  ASSERT_TRUE(Encode(file, "-c:v " + c.encoder + " " + c.options));
  const Sequential ref = DecodeSequentially(file);
  ASSERT_EQ(ref.images.size(), static_cast<size_t>(kFrames));
  ASSERT_TRUE(std::is_sorted(ref.pts.begin(), ref.pts.end()));

  {
    auto src = OpenReplay(file, {.cache = std::make_shared<FrameCache>(64 << 20)});
    ASSERT_EQ(src->FrameCount(), kFrames);
    EXPECT_EQ(src->FrameSize(), cv::Size(160, 96));
    for (int i = 0; i < kFrames; ++i)
      ASSERT_NEAR(src->TimestampS(i), (ref.pts[i] - ref.pts[0]) * ref.time_base, 1e-9) << i;
    for (int i : Shuffled(kFrames, 12)) {
      const Frame f = src->Read(i);
      ASSERT_EQ(f.index, i);
      EXPECT_EQ(f.image.depth(), c.depth);
      ASSERT_TRUE(Identical(f.image, ref.images[i])) << c.name << " frame " << i;
    }
    // Stepping backwards, then forwards (cache and prefetch at work).
    for (int i = kFrames - 1; i >= 0; --i)
      ASSERT_TRUE(Identical(src->Read(i).image, ref.images[i])) << c.name << " back " << i;
    for (int i = 0; i < kFrames; ++i)
      ASSERT_TRUE(Identical(src->Read(i).image, ref.images[i])) << c.name << " forward " << i;
  }
  {
    // No cache, no prefetch: every read decodes; another shuffled order.
    auto src = OpenReplay(file, {.cache = std::make_shared<FrameCache>(0), .prefetch = false});
    for (int i : Shuffled(kFrames, 7))
      ASSERT_TRUE(Identical(src->Read(i).image, ref.images[i])) << c.name << " uncached " << i;
  }
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(
    Codecs, ReplayCodec,
    ::testing::Values(
        CodecCase{"ffv1_intra", "ffv1", "take.mkv", "-g 1 -level 3 -slices 4 -slicecrc 1"},
        CodecCase{"ffv1_gop", "ffv1", "take.mkv", "-g 12"},
        CodecCase{"ffv1_16bit", "ffv1", "take.mkv", "-g 1 -pix_fmt yuv444p16le", CV_16U},
        CodecCase{"ffvhuff", "ffvhuff", "take.mkv", ""},
        CodecCase{"mjpeg", "mjpeg", "take.avi", "-q:v 3"},
        CodecCase{"h264", "libx264", "take.mp4", "-g 12 -bf 3 -pix_fmt yuv420p"},
        // Variable frame rate and B-frames, in Matroska (no decode timestamps stored).
        CodecCase{"h264_vfr", "libx264", "take.mkv",
                  "-g 10 -bf 2 -pix_fmt yuv420p -fps_mode passthrough "
                  "-vf setpts='(N+N*N/20)/30/TB'"},
        // Open GOPs: leading pictures after a CRA need the GOP before.
        CodecCase{"h265", "libx265", "take.mkv",
                  "-x265-params keyint=12:min-keyint=12:open-gop=1:bframes=3:log-level=error "
                  "-pix_fmt yuv420p"},
        CodecCase{"vp9", "libvpx-vp9", "take.webm", "-g 12 -deadline realtime -cpu-used 8"},
        CodecCase{"mpeg4", "mpeg4", "take.mp4", "-g 12 -bf 2"}),
    [](const auto& info) { return info.param.name; });

TEST(Replay, VariableFrameRateTimestampsComeFromTheContainer) {
  if (!HaveEncoder("libx264")) GTEST_SKIP() << "no libx264";
  const fs::path dir = test_util::ScratchDir("replay_vfr");
  const fs::path file = dir / "vfr.mkv";
  // Frames 0-9 at 30 Hz, then 15 Hz.
  ASSERT_TRUE(Encode(file, "-c:v libx264 -g 8 -bf 2 -fps_mode passthrough "
                           "-vf setpts='(N+max(N-9\\,0))/30/TB'", 20));
  auto src = OpenReplay(file, {.cache = std::make_shared<FrameCache>(16 << 20)});
  ASSERT_EQ(src->FrameCount(), 20);
  EXPECT_NEAR(src->TimestampS(9), 9 / 30.0, 1e-3);
  EXPECT_NEAR(src->TimestampS(19), 29 / 30.0, 1e-3);
  fs::remove_all(dir);
}

TEST(Replay, CorruptedPacketReportsThatFrameOnly) {
  const fs::path dir = test_util::ScratchDir("replay_corrupt");
  struct Case { std::string name, options; int frame; };
  for (const Case& c : {Case{"ffv1.mkv", "-c:v ffv1 -g 1 -level 3 -slices 4 -slicecrc 1", 10},
                        Case{"mjpeg.avi", "-c:v mjpeg -q:v 3", 17},
                        Case{"ffv1_gop.mkv", "-c:v ffv1 -g 12 -level 3 -slicecrc 1", 14}}) {
    SCOPED_TRACE(c.name);
    const fs::path clean = dir / ("clean_" + c.name), file = dir / c.name;
    ASSERT_TRUE(Encode(clean, c.options));
    const Sequential ref = DecodeSequentially(clean);
    ASSERT_EQ(ref.images.size(), static_cast<size_t>(kFrames));
    // Where frame c.frame's packet lies (these files store frames in presentation order).
    int64_t pos = -1, size = 0;
    {
      AVFormatContext* fmt = nullptr;
      ASSERT_GE(avformat_open_input(&fmt, clean.c_str(), nullptr, nullptr), 0);
      AVPacket* pkt = av_packet_alloc();
      for (int n = 0; av_read_frame(fmt, pkt) >= 0; ++n) {
        if (n == c.frame) pos = pkt->pos, size = pkt->size;
        av_packet_unref(pkt);
      }
      av_packet_free(&pkt);
      avformat_close_input(&fmt);
    }
    ASSERT_GT(pos, 0);
    std::string bytes = test_util::ReadFile(clean);
    // The middle half of the packet: JPEG entropy data, FFV1 slices (with CRCs).
    const int64_t from = pos + size / 4, len = size / 2;
    for (int64_t i = from; i < from + len; ++i) bytes[i] = static_cast<char>(0x5A ^ (i * 37));
    std::ofstream(file, std::ios::binary) << bytes;

    auto src = OpenReplay(file, {.cache = std::make_shared<FrameCache>(16 << 20)});
    ASSERT_EQ(src->FrameCount(), kFrames);
    for (int pass = 0; pass < 2; ++pass) {  // twice: the error is not cached away
      ExpectError([&] { src->Read(c.frame); }, {c.name, "frame " + std::to_string(c.frame)});
    }
    // Long GOP: the frames after the damaged one up to the next keyframe (24) inherit the
    // damage (FFV1 carries its coder state on); they play as a sequential decode of the damaged
    // file gives them, or are reported.
    const bool gop = c.name == "ffv1_gop.mkv";
    const Sequential damaged = DecodeSequentially(file);
    for (int i : Shuffled(kFrames, 3)) {
      if (i == c.frame) continue;
      if (gop && i > c.frame && i < 24) {
        try {
          const Frame f = src->Read(i);
          const auto at = std::find(damaged.pts.begin(), damaged.pts.end(), ref.pts[i]);
          ASSERT_NE(at, damaged.pts.end());
          EXPECT_TRUE(Identical(f.image, damaged.images[at - damaged.pts.begin()])) << "frame " << i;
        } catch (const InputError& e) {
          EXPECT_NE(std::string(e.what()).find("frame " + std::to_string(i)), std::string::npos);
        }
        continue;
      }
      EXPECT_TRUE(Identical(src->Read(i).image, ref.images[i])) << "frame " << i;
    }
  }
  fs::remove_all(dir);
}

TEST(Replay, TruncatedFilesAreOneLineErrors) {
  const fs::path dir = test_util::ScratchDir("replay_cut");
  struct Case { std::string name, options; };
  std::vector<Case> cases = {{"ffv1.mkv", "-c:v ffv1 -g 1"}, {"mjpeg.avi", "-c:v mjpeg"}};
  if (HaveEncoder("libx264")) {
    cases.push_back({"h264.mp4", "-c:v libx264 -g 12 -movflags +faststart"});
    cases.push_back({"h264.mkv", "-c:v libx264 -g 12"});
  }
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path file = dir / c.name;
    ASSERT_TRUE(Encode(file, c.options, 60));
    ASSERT_EQ(OpenReplay(file)->FrameCount(), 60);
    fs::resize_file(file, fs::file_size(file) / 2);
    ExpectError([&] { OpenReplay(file); }, {c.name});
  }
  fs::remove_all(dir);
}

TEST(Replay, NotAVideoAndUnknownCodecAreOneLineErrors) {
  const fs::path dir = test_util::ScratchDir("replay_bad");
  const fs::path audio = dir / "tone.wav";
  ASSERT_EQ(test_util::Shell("ffmpeg -nostdin -v error -y -f lavfi -i sine=duration=0.2 '" +
                             audio.string() + "'").code, 0);
  ExpectError([&] { OpenReplay(audio); }, {"tone.wav", "no video stream"});

  const fs::path text = dir / "notes.mkv";
  std::ofstream(text) << std::string(4096, 'x');
  ExpectError([&] { OpenReplay(text); }, {"notes.mkv", "cannot open video"});

  // An FFV1 file relabelled with a codec tag FFmpeg does not know.
  const fs::path good = dir / "good.mkv", odd = dir / "odd.mkv";
  ASSERT_TRUE(Encode(good, "-c:v ffv1", 5));
  std::string bytes = test_util::ReadFile(good);
  const size_t at = bytes.find("FFV1");
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at, 4, "ZQ9X");
  std::ofstream(odd, std::ios::binary) << bytes;
  ExpectError([&] { OpenReplay(odd); }, {"odd.mkv", "cannot be decoded"});
  fs::remove_all(dir);
}

TEST(Replay, OpenReadsNoPicturesAndStepsBackThroughAGopOnce) {
  if (!HaveEncoder("libx264")) GTEST_SKIP() << "no libx264";
  const fs::path dir = test_util::ScratchDir("replay_gop");
  const fs::path file = dir / "take.mp4";
  ASSERT_TRUE(Encode(file, "-c:v libx264 -g 12 -bf 3"));
  const Sequential ref = DecodeSequentially(file);
  auto cache = std::make_shared<FrameCache>(64 << 20);
  auto src = OpenReplay(file, {.cache = cache, .prefetch = false});
  EXPECT_EQ(cache->Stats().inserted, 0u);  // opening decodes nothing into the cache
  for (int i = kFrames - 1; i >= 0; --i)
    ASSERT_TRUE(Identical(src->Read(i).image, ref.images[i])) << i;
  // One decode per GOP (3 GOPs of 12): every other step back is a cache hit.
  const FrameCacheStats s = cache->Stats();
  EXPECT_EQ(s.misses, 3u);
  EXPECT_EQ(s.hits, static_cast<uint64_t>(kFrames - 3));
  fs::remove_all(dir);
}

TEST(Replay, PrefetchDecodesAheadInTheDirectionOfReading) {
  const fs::path dir = test_util::ScratchDir("replay_prefetch");
  const fs::path file = dir / "take.mkv";
  ASSERT_TRUE(Encode(file, "-c:v ffv1 -g 1"));
  auto cache = std::make_shared<FrameCache>(64 << 20);
  auto src = OpenReplay(file, {.cache = cache});
  src->Read(20);
  src->Read(19);  // moving backwards
  for (int wait = 0; wait < 200 && cache->Stats().prefetched < 8; ++wait)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_GE(cache->Stats().prefetched, 8u);
  const uint64_t hits = cache->Stats().hits;
  for (int i = 18; i >= 11; --i) src->Read(i);
  EXPECT_EQ(cache->Stats().hits, hits + 8);

  // A second reader of the same file shares the decoded frames.
  auto other = OpenReplay(file, {.cache = cache, .prefetch = false});
  const uint64_t before = cache->Stats().hits;
  other->Read(15);
  EXPECT_EQ(cache->Stats().hits, before + 1);
  fs::remove_all(dir);
}

TEST(FrameCache, ByteBudgetLeastRecentlyUsedAndStats) {
  const cv::Mat img(10, 10, CV_8UC3, cv::Scalar(1, 2, 3));  // 300 bytes
  FrameCache cache(1000);
  for (int i = 0; i < 3; ++i) cache.Put(7, i, img);
  cv::Mat out;
  EXPECT_TRUE(cache.Get(7, 0, &out));  // 0 becomes most recent
  cache.Put(7, 3, img);                // evicts 1, the least recently used
  EXPECT_FALSE(cache.Contains(7, 1));
  EXPECT_TRUE(cache.Contains(7, 0) && cache.Contains(7, 2) && cache.Contains(7, 3));
  EXPECT_FALSE(cache.Get(8, 0, &out));  // other source
  FrameCacheStats s = cache.Stats();
  EXPECT_EQ(s.hits, 1u);
  EXPECT_EQ(s.misses, 1u);
  EXPECT_EQ(s.bytes, 900u);
  EXPECT_EQ(s.frames, 3u);
  EXPECT_EQ(s.evicted, 1u);
  cache.Put(7, 9, cv::Mat(20, 20, CV_8UC3));  // 1200 bytes: larger than the budget
  EXPECT_FALSE(cache.Contains(7, 9));
  cache.SetBudget(300);
  EXPECT_EQ(cache.Stats().frames, 1u);
  EXPECT_TRUE(cache.Contains(7, 3));
  cache.EraseSource(7);
  EXPECT_EQ(cache.Stats().bytes, 0u);

  // Many threads at once.
  FrameCache shared(30 * 300);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      cv::Mat m;
      for (int i = 0; i < 2000; ++i) {
        shared.Put(t, i % 50, img);
        shared.Get(t, (i * 7) % 50, &m);
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_LE(shared.Stats().bytes, 30u * 300);
  EXPECT_EQ(shared.Stats().hits + shared.Stats().misses, 8000u);
}
