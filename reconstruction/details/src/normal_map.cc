#include "mirrorcap/details/normal_map.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace mirrorcap {


namespace {

// Height-field slopes of S_r = strength ln R over the mask's bounding box.
struct Slopes {
  cv::Rect box;
  cv::Mat du, drow;  // CV_32F over box
};

// Gaussian presmoothing and the 3x3 Sobel derivative in one separable filter per direction:
// along the derivative [-1 0 1] * G, across it [1 2 1] * G, the derivative scaled by
// strength / 8. Built once per image.
struct SlopeKernels {
  cv::Mat kd, ks;
  int border = 1;  // rows/columns of real neighbours a band needs on each side
};

SlopeKernels MakeSlopeKernels(const NormalMapOptions& o) {
  SlopeKernels k;
  k.border = (o.presmooth_sigma_px > 0 ? std::max(1, static_cast<int>(std::ceil(3 * o.presmooth_sigma_px))) : 0) + 1;
  cv::Mat g = (cv::Mat_<double>(1, 1) << 1.0);
  if (o.presmooth_sigma_px > 0) {
    const int r = std::max(1, static_cast<int>(std::ceil(3 * o.presmooth_sigma_px)));
    g = cv::getGaussianKernel(2 * r + 1, o.presmooth_sigma_px, CV_64F).t();
  }
  // The combined correlation kernels: filter2D correlates, so the derivative's comes out
  // mirrored (negated, G being symmetric); both are padded so the full support survives.
  auto full = [&](const cv::Mat& base, const cv::Mat& k3) {
    cv::Mat padded;
    cv::copyMakeBorder(base, padded, 0, 0, 1, 1, cv::BORDER_CONSTANT, 0);
    cv::Mat out;
    cv::filter2D(padded, out, CV_64F, k3, {-1, -1}, 0, cv::BORDER_CONSTANT);
    return out;
  };
  k.kd = full(g, (cv::Mat_<double>(1, 3) << -1, 0, 1));
  k.ks = full(g, (cv::Mat_<double>(1, 3) << 1, 2, 1));
  k.kd *= -o.strength / 8.0;
  return k;
}

// Height-field slopes of S_r = strength ln R over `box` (default: the mask's bounding box).
Slopes ComputeSlopes(const cv::Mat& ratio_luma, const cv::Mat& mask, const SlopeKernels& k,
                     cv::Rect box = {}) {
  Slopes s;
  const cv::Rect all(0, 0, ratio_luma.cols, ratio_luma.rows);
  s.box = box.area() > 0 ? box : mask.empty() ? all : cv::boundingRect(mask);
  if (s.box.empty()) return s;
  // A border of the filter's radius around the box so the filters see real neighbours at its
  // edge (a band then gives exactly what the whole image would).
  const int b = k.border;
  const cv::Rect ext = cv::Rect(s.box.x - b, s.box.y - b, s.box.width + 2 * b, s.box.height + 2 * b) & all;
  cv::Mat l;
  cv::max(ratio_luma(ext), 1e-3, l);
  cv::log(l, l);
  cv::Mat du, drow;
  cv::sepFilter2D(l, du, CV_32F, k.kd, k.ks, {-1, -1}, 0, cv::BORDER_REFLECT_101);
  cv::sepFilter2D(l, drow, CV_32F, k.ks, k.kd, {-1, -1}, 0, cv::BORDER_REFLECT_101);
  const cv::Rect in(s.box.x - ext.x, s.box.y - ext.y, s.box.width, s.box.height);
  s.du = du(in);
  s.drow = drow(in);
  return s;
}

// 8-bit code of a unit-vector component n in [-1, 1]: (n + 1) / 2 * 255, rounded (half up).
// Written with a truncating conversion so the encoding loops vectorise.
inline int EncodeUnit(float n) { return static_cast<int>(n * 127.5f + 128.0f); }

// Fills the rows [y0, y1) of an 8-bit 3-channel image with the code of (0, 0, 1) outside
// columns [x0, x1) (rows outside the box are filled whole), by copying a prepared row.
void FillFlatOutside(cv::Mat& out, cv::Rect box) {
  std::vector<uchar> row(static_cast<size_t>(out.cols) * 3);
  for (int x = 0; x < out.cols; ++x) {
    row[3 * x] = 255;
    row[3 * x + 1] = 128;
    row[3 * x + 2] = 128;
  }
  for (int y = 0; y < out.rows; ++y) {
    uchar* o = out.ptr<uchar>(y);
    if (y < box.y || y >= box.y + box.height) {
      std::memcpy(o, row.data(), row.size());
      continue;
    }
    std::memcpy(o, row.data(), 3 * static_cast<size_t>(box.x));
    const size_t right = 3 * static_cast<size_t>(box.x + box.width);
    std::memcpy(o + right, row.data() + right, row.size() - right);
  }
}

}  // namespace

cv::Mat NormalsFromRatio(const cv::Mat& ratio_luma, const cv::Mat& mask,
                         const NormalMapOptions& options) {
  cv::Mat n(ratio_luma.size(), CV_32FC3, cv::Scalar(0, 0, 1));
  const Slopes s = ComputeSlopes(ratio_luma, mask, MakeSlopeKernels(options));
  if (s.box.empty()) return n;
  // dS/dv with v up = -dS/drow. Height-field normal: (-dS/du, -dS/dv, 1) = (-du, +drow, 1).
  const float ysign = options.directx ? -1.0f : 1.0f;
  for (int y = 0; y < s.box.height; ++y) {
    const float* a = s.du.ptr<float>(y);
    const float* b = s.drow.ptr<float>(y);
    const uchar* mk = mask.empty() ? nullptr : mask.ptr<uchar>(s.box.y + y) + s.box.x;
    cv::Vec3f* o = n.ptr<cv::Vec3f>(s.box.y + y) + s.box.x;
    for (int x = 0; x < s.box.width; ++x) {
      if (mk && !mk[x]) continue;
      const float nx = -a[x], ny = b[x] * ysign;
      const float inv = 1.0f / std::sqrt(nx * nx + ny * ny + 1.0f);
      o[x] = {nx * inv, ny * inv, inv};
    }
  }
  return n;
}

cv::Mat EncodeNormalMap(const cv::Mat& normals) {
  CV_Assert(normals.type() == CV_32FC3);
  cv::Mat out(normals.size(), CV_8UC3);
  for (int y = 0; y < normals.rows; ++y) {
    const float* n = normals.ptr<float>(y);
    uchar* o = out.ptr<uchar>(y);
    for (int x = 0; x < normals.cols; ++x) {  // stored B = nz, G = ny, R = nx
      o[3 * x] = cv::saturate_cast<uchar>(EncodeUnit(n[3 * x + 2]));
      o[3 * x + 1] = cv::saturate_cast<uchar>(EncodeUnit(n[3 * x + 1]));
      o[3 * x + 2] = cv::saturate_cast<uchar>(EncodeUnit(n[3 * x]));
    }
  }
  return out;
}

cv::Mat NormalMapImage(const cv::Mat& ratio_luma, const cv::Mat& mask,
                       const NormalMapOptions& options) {
  // (0, 0, 1) encodes as R = G = 128 (127.5 rounded), B = 255.
  cv::Mat out(ratio_luma.size(), CV_8UC3);
  const cv::Rect box = mask.empty() ? cv::Rect(0, 0, ratio_luma.cols, ratio_luma.rows) : cv::boundingRect(mask);
  FillFlatOutside(out, box);
  const float ysign = options.directx ? -1.0f : 1.0f;
  // Bands of 64 rows: the filters' temporaries stay small and in cache. Each band's slopes
  // are computed with a border of the filters' radius, so they equal the whole-box result.
  const int kBand = 64;
  std::vector<int> cb(box.width), cg(box.width), cr(box.width);
  const SlopeKernels kernels = MakeSlopeKernels(options);
  for (int y0 = box.y; y0 < box.y + box.height; y0 += kBand) {
    const cv::Rect band(box.x, y0, box.width, std::min(kBand, box.y + box.height - y0));
    cv::Mat band_mask = mask.empty() ? cv::Mat() : cv::Mat(mask, band);
    const Slopes s = ComputeSlopes(ratio_luma, mask.empty() ? cv::Mat() : mask, kernels, band);
    for (int y = 0; y < band.height; ++y) {
      const float* a = s.du.ptr<float>(y);
      const float* b = s.drow.ptr<float>(y);
      const uchar* mk = band_mask.empty() ? nullptr : band_mask.ptr<uchar>(y);
      uchar* o = out.ptr<uchar>(band.y + y) + 3 * band.x;
      // Planar first (vectorises), then interleaved with the flat code where masked out.
      for (int x = 0; x < band.width; ++x) {
        const float nx = -a[x], ny = b[x] * ysign;
        const float inv = 1.0f / std::sqrt(nx * nx + ny * ny + 1.0f);
        cb[x] = EncodeUnit(inv);
        cg[x] = EncodeUnit(ny * inv);
        cr[x] = EncodeUnit(nx * inv);
      }
      for (int x = 0; x < band.width; ++x) {
        const bool in = !mk || mk[x];
        o[3 * x] = in ? static_cast<uchar>(std::clamp(cb[x], 0, 255)) : 255;
        o[3 * x + 1] = in ? static_cast<uchar>(std::clamp(cg[x], 0, 255)) : 128;
        o[3 * x + 2] = in ? static_cast<uchar>(std::clamp(cr[x], 0, 255)) : 128;
      }
    }
  }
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
