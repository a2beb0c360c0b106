#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/common/errors.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace mirrorcap;

namespace {

fs::path TempDir(const std::string& name) { return test_util::ScratchDir(name); }

// A frame whose content encodes its index, so any off-by-one in replay shows.
cv::Mat NumberedFrame(int index, cv::Size size, int depth = CV_8U) {
  cv::Mat img(size, CV_8UC3, cv::Scalar(40, 80, 120));
  cv::rectangle(img, {8 + (index * 7) % (size.width - 40), 8, 24, 24}, {255, 255, 255}, -1);
  cv::putText(img, std::to_string(index), {10, size.height - 12}, cv::FONT_HERSHEY_SIMPLEX, 1.2,
              {0, 255, 0}, 2);
  if (depth == CV_16U) img.convertTo(img, CV_16U, 257);
  return img;
}

void WriteSequence(const fs::path& dir, int n, cv::Size size, const std::string& pattern,
                   int depth = CV_8U) {
  for (int i = 0; i < n; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, pattern.c_str(), i);
    ASSERT_TRUE(cv::imwrite((dir / name).string(), NumberedFrame(i, size, depth)));
  }
}

double MeanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  return cv::mean(d)[0];
}

void ExpectError(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "expected an InputError mentioning '" << needle << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(ImageSequence, ReadsPngJpegTiffAnd16Bit) {
  struct Case { std::string pattern; int depth; double tolerance; };
  for (const Case& c : {Case{"frame_%04d.png", CV_8U, 0}, Case{"img%06d.jpg", CV_8U, 6},
                        Case{"f_%03d.tif", CV_16U, 0}}) {
    fs::path dir = TempDir("seq");
    WriteSequence(dir, 5, {96, 64}, c.pattern, c.depth);
    auto src = OpenReplay(dir, {.sequence_fps = 25});
    ASSERT_EQ(src->FrameCount(), 5) << c.pattern;
    EXPECT_EQ(src->FrameSize(), cv::Size(96, 64));
    EXPECT_DOUBLE_EQ(src->Fps(), 25);
    EXPECT_DOUBLE_EQ(src->TimestampS(4), 4 / 25.0);
    for (int i : {3, 0, 4, 1}) {
      Frame f = src->Read(i);
      EXPECT_EQ(f.index, i);
      EXPECT_EQ(f.image.depth(), c.depth);
      EXPECT_LE(MeanAbsDiff(f.image, NumberedFrame(i, {96, 64}, c.depth)), c.tolerance * (c.depth == CV_16U ? 257 : 1) + 1e-9)
          << c.pattern << " frame " << i;
    }
    fs::remove_all(dir);
  }
}

TEST(ImageSequence, BadFoldersGiveClearErrors) {
  ExpectError([] { OpenReplay("/nonexistent/mirrorcap"); }, "does not exist");

  fs::path empty = TempDir("empty");
  ExpectError([&] { OpenReplay(empty); }, "no numbered");

  fs::path gap = TempDir("gap");
  WriteSequence(gap, 4, {32, 32}, "frame_%04d.png");
  fs::remove(gap / "frame_0002.png");
  ExpectError([&] { OpenReplay(gap); }, "frame 2 is missing");

  fs::path mixed = TempDir("mixed");
  WriteSequence(mixed, 2, {32, 32}, "frame_%04d.png");
  WriteSequence(mixed, 2, {32, 32}, "other_%04d.png");
  ExpectError([&] { OpenReplay(mixed); }, "mixed");

  // An un-numbered image beside the frames (a mask) is not a frame.
  fs::path extra = TempDir("extra");
  WriteSequence(extra, 3, {32, 32}, "frame_%04d.png");
  cv::imwrite((extra / "face_mask.png").string(), NumberedFrame(0, {32, 32}));
  EXPECT_EQ(OpenReplay(extra)->FrameCount(), 3);
  fs::remove_all(extra);

  fs::path sizes = TempDir("sizes");
  WriteSequence(sizes, 3, {32, 32}, "frame_%04d.png");
  cv::imwrite((sizes / "frame_0002.png").string(), NumberedFrame(2, {48, 32}));
  auto src = OpenReplay(sizes);
  EXPECT_NO_THROW(src->Read(1));
  ExpectError([&] { src->Read(2); }, "frame_0002.png");

  fs::path corrupt = TempDir("corrupt");
  WriteSequence(corrupt, 3, {32, 32}, "frame_%04d.png");
  std::ofstream(corrupt / "frame_0001.png", std::ios::trunc) << "not a png";
  auto src2 = OpenReplay(corrupt);
  ExpectError([&] { src2->Read(1); }, "frame 1");
  ExpectError([&] { src2->Read(3); }, "out of range");
  for (auto& d : {empty, gap, mixed, sizes, corrupt}) fs::remove_all(d);
}

namespace {

struct VideoCase {
  const char* name;
  const char* fourcc;
  double tolerance;  // mean abs difference allowed against the written frame
};

void PrintTo(const VideoCase& c, std::ostream* os) { *os << c.fourcc; }

bool WriteVideo(const fs::path& file, const char* fourcc, int n, cv::Size size, double fps) {
  cv::VideoWriter writer(file.string(), cv::CAP_FFMPEG,
                         cv::VideoWriter::fourcc(fourcc[0], fourcc[1], fourcc[2], fourcc[3]),
                         fps, size);
  if (!writer.isOpened()) return false;
  for (int i = 0; i < n; ++i) writer.write(NumberedFrame(i, size));
  return true;
}

}  // namespace

class VideoReplay : public ::testing::TestWithParam<VideoCase> {};

TEST_P(VideoReplay, ExactRandomAccess) {
  const VideoCase& c = GetParam();
  fs::path dir = TempDir(std::string("video_") + c.fourcc);
  fs::path file = dir / c.name;
  constexpr int kFrames = 60;
  if (!WriteVideo(file, c.fourcc, kFrames, {160, 96}, 30)) {
    GTEST_SKIP() << "OpenCV's FFmpeg backend cannot write " << c.fourcc << " here";
  }
  auto src = OpenReplay(file);
  ASSERT_EQ(src->FrameCount(), kFrames);
  EXPECT_NEAR(src->Fps(), 30, 0.01);
  EXPECT_EQ(src->FrameSize(), cv::Size(160, 96));
  EXPECT_NEAR(src->TimestampS(30), 1.0, 1e-3);
  // Scrub like the GUI does: backwards, far forwards, repeats, sequential runs.
  for (int i : {0, 1, 2, 45, 44, 10, 59, 3, 3, 58, 20, 21, 22, 0}) {
    Frame f = src->Read(i);
    ASSERT_EQ(f.index, i);
    // The best-matching reference frame must be the requested one.
    double best = 1e9; int best_i = -1;
    for (int k = std::max(0, i - 3); k <= std::min(kFrames - 1, i + 3); ++k) {
      double d = MeanAbsDiff(f.image, NumberedFrame(k, {160, 96}));
      if (d < best) { best = d; best_i = k; }
    }
    EXPECT_EQ(best_i, i) << c.fourcc << " read " << i;
    EXPECT_LE(best, c.tolerance) << c.fourcc << " read " << i;
  }
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Codecs, VideoReplay,
                         ::testing::Values(VideoCase{"take.mkv", "FFV1", 0.0},
                                           VideoCase{"take.avi", "MJPG", 4.0},
                                           VideoCase{"take.mp4", "avc1", 6.0}),
                         [](const auto& info) { return std::string(info.param.fourcc); });

TEST(VideoReplay, TruncatedAndGarbageFilesAreErrors) {
  fs::path dir = TempDir("video_bad");
  fs::path file = dir / "take.mkv";
  ASSERT_TRUE(WriteVideo(file, "FFV1", 90, {160, 96}, 30));
  // Cut the file in half: the container still declares 90 frames.
  const auto size = fs::file_size(file);
  fs::resize_file(file, size / 2);
  ExpectError([&] { OpenReplay(file); }, "take.mkv");

  fs::path garbage = dir / "garbage.mkv";
  std::ofstream(garbage) << std::string(4096, 'x');
  ExpectError([&] { OpenReplay(garbage); }, "garbage.mkv");

  fs::path empty = dir / "empty.mp4";
  std::ofstream(empty).close();
  ExpectError([&] { OpenReplay(empty); }, "empty");
  fs::remove_all(dir);
}
