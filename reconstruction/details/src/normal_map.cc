#include "mirrorcap/details/normal_map.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace mirrorcap {

bool NormalMapOptions::Check(std::string* why) const {
  if (!(strength > 0) || !std::isfinite(strength)) {
    if (why) *why = "normal strength must be a positive number";
    return false;
  }
  if (!(presmooth_sigma_px >= 0 && presmooth_sigma_px <= 20)) {
    if (why) *why = "normal presmooth_sigma_px must be in [0, 20]";
    return false;
  }
  return true;
}

cv::Mat NormalsFromRatio(const cv::Mat& ratio_luma, const cv::Mat& mask,
                         const NormalMapOptions& options) {
  cv::Mat s;
  cv::max(ratio_luma, 1e-3, s);
  cv::log(s, s);
  if (options.presmooth_sigma_px > 0) {
    cv::GaussianBlur(s, s, {0, 0}, options.presmooth_sigma_px);
  }
  cv::Mat du, drow;
  cv::Sobel(s, du, CV_32F, 1, 0, 3, options.strength / 8.0);
  cv::Sobel(s, drow, CV_32F, 0, 1, 3, options.strength / 8.0);
  // dS/dv with v up = -dS/drow. Height-field normal: (-dS/du, -dS/dv, 1) = (-du, +drow, 1).
  const float ysign = options.directx ? -1.0f : 1.0f;
  cv::Mat n(s.size(), CV_32FC3);
  for (int y = 0; y < s.rows; ++y) {
    const float* a = du.ptr<float>(y);
    const float* b = drow.ptr<float>(y);
    const uchar* mk = mask.empty() ? nullptr : mask.ptr<uchar>(y);
    cv::Vec3f* o = n.ptr<cv::Vec3f>(y);
    for (int x = 0; x < s.cols; ++x) {
      if (mk && !mk[x]) {
        o[x] = {0, 0, 1};
        continue;
      }
      const float nx = -a[x], ny = b[x] * ysign;
      const float inv = 1.0f / std::sqrt(nx * nx + ny * ny + 1.0f);
      o[x] = {nx * inv, ny * inv, inv};
    }
  }
  return n;
}

cv::Mat EncodeNormalMap(const cv::Mat& normals) {
  cv::Mat bgr;
  cv::cvtColor(normals, bgr, cv::COLOR_RGB2BGR);  // (nx, ny, nz) -> stored as B=nz, G=ny, R=nx
  cv::Mat out;
  bgr.convertTo(out, CV_8U, 127.5, 127.5);
  return out;
}

double MeanAngularErrorDeg(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  double sum = 0;
  long count = 0;
  for (int y = 0; y < a.rows; ++y) {
    const cv::Vec3f* pa = a.ptr<cv::Vec3f>(y);
    const cv::Vec3f* pb = b.ptr<cv::Vec3f>(y);
    const uchar* m = mask.empty() ? nullptr : mask.ptr<uchar>(y);
    for (int x = 0; x < a.cols; ++x) {
      if (m && !m[x]) continue;
      const double d = std::clamp(static_cast<double>(pa[x].dot(pb[x])), -1.0, 1.0);
      sum += std::acos(d);
      ++count;
    }
  }
  return count ? sum / count * 180.0 / CV_PI : 0.0;
}

}  // namespace mirrorcap
