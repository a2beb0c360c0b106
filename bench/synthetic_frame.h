#pragma once
// One face-like test frame for the replay and scrubbing benchmarks (bench_replay.cc,
// bench_gui.cc): smooth gradients, some texture, a moving disc and noise, so the codecs work as
// on real takes and every frame differs from the last.

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace bench_util {

inline cv::Mat SyntheticFaceLikeFrame(int index, cv::Size size) {
  cv::Mat img(size, CV_8UC3);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(80 + (x + index) % 100, 90 + y % 80, 140 + ((x ^ y) & 31));
  cv::circle(img, {size.width / 2 + 5 * index, size.height / 2}, 200, {120, 150, 200}, -1, cv::LINE_AA);
  cv::Mat noise(size, CV_8UC3);
  cv::randn(noise, 0, 3);
  img += noise;
  return img;
}

// `frames` such frames as <dir>/png/frame_NNNN.png and as raw BGR in <dir>/frames.bgr (the
// ffmpeg input for the video takes), made once; returns the raw file's path.
inline std::filesystem::path WriteSyntheticTake(const std::filesystem::path& dir, int frames, cv::Size size) {
  std::filesystem::create_directories(dir / "png");
  const std::filesystem::path raw = dir / "frames.bgr";
  char last[32];
  std::snprintf(last, sizeof last, "frame_%04d.png", frames - 1);
  if (std::filesystem::exists(dir / "png" / last) && std::filesystem::exists(raw)) return raw;
  std::ofstream out(raw, std::ios::binary);
  for (int i = 0; i < frames; ++i) {
    const cv::Mat f = SyntheticFaceLikeFrame(i, size);
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04d.png", i);
    cv::imwrite((dir / "png" / name).string(), f);
    out.write(reinterpret_cast<const char*>(f.data), f.total() * f.elemSize());
  }
  return raw;
}

}  // namespace bench_util
