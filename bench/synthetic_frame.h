#pragma once
// One face-like test frame for the replay and scrubbing benchmarks (bench_replay.cc,
// bench_gui.cc): smooth gradients, some texture, a moving disc and noise, so the codecs work as
// on real takes and every frame differs from the last.

#include <opencv2/core.hpp>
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

}  // namespace bench_util
