#pragma once
// Image statistics the details tests share (details_fixture_test.cc, details_sweep_test.cc).

#include <cmath>

#include <opencv2/core.hpp>

namespace test_util {

// Pearson correlation of two CV_32F images over the non-zero pixels of a CV_8U region; NaN
// with fewer than two pixels.
inline double MaskedPearson(const cv::Mat& a, const cv::Mat& b, const cv::Mat& region) {
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  long n = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x) {
      if (!region.at<uchar>(y, x)) continue;
      const double u = a.at<float>(y, x), v = b.at<float>(y, x);
      sa += u; sb += v; saa += u * u; sbb += v * v; sab += u * v; ++n;
    }
  if (n < 2) return NAN;
  const double cov = sab / n - sa / n * sb / n;
  return cov / std::sqrt((saa / n - sa / n * sa / n) * (sbb / n - sb / n * sb / n));
}

}  // namespace test_util
