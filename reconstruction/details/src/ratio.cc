#include "mirrorcap/details/ratio.h"

#include <algorithm>
#include <ctime>
#include <cmath>
#include <numeric>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#include <immintrin.h>
#endif

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "mirrorcap/common/errors.h"
#include "cpu_features.h"


namespace mirrorcap {

namespace {

void ToFloatLevels(const cv::Mat& image, cv::Mat& out) {
  // 8-bit levels whatever the stored depth, so thresholds mean the same on 16-bit takes.
  const double scale = image.depth() == CV_16U ? 1.0 / 257.0 : image.depth() == CV_8U ? 1.0 : 255.0;
  image.convertTo(out, CV_32F, scale);
  if (out.channels() == 1) cv::cvtColor(out, out, cv::COLOR_GRAY2BGR);
}

cv::Mat ToFloatLevels(const cv::Mat& image) {
  cv::Mat out;
  ToFloatLevels(image, out);
  return out;
}

cv::Mat BilinearSample(const cv::Mat& img, double x, double y) {
  cv::Mat patch;
  cv::getRectSubPix(img, {1, 1}, cv::Point2f(static_cast<float>(x), static_cast<float>(y)), patch,
                    CV_32F);
  return patch;
}

}  // namespace




cv::Mat FaceMask(cv::Size size, const std::vector<cv::Point2d>& markers, double margin_px,
                 const std::vector<cv::Point2d>& polygon, const cv::Mat& view_mask) {
  cv::Mat mask = cv::Mat::zeros(size, CV_8U);
  std::vector<cv::Point> pts;
  if (polygon.size() >= 3) {
    for (const auto& p : polygon) pts.emplace_back(cvRound(p.x), cvRound(p.y));
  } else if (markers.size() >= 3) {
    std::vector<cv::Point2f> f(markers.begin(), markers.end());
    std::vector<cv::Point2f> hull;
    cv::convexHull(f, hull);
    for (const auto& p : hull) pts.emplace_back(cvRound(p.x), cvRound(p.y));
  }
  if (pts.size() >= 3) cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{pts}, 255);
  if (polygon.size() < 3 && margin_px != 0) {
    const int r = static_cast<int>(std::lround(std::abs(margin_px)));
    if (r > 0) {
      cv::Mat k = cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * r + 1, 2 * r + 1});
      if (margin_px > 0) cv::dilate(mask, mask, k); else cv::erode(mask, mask, k);
    }
  }
  if (!view_mask.empty()) cv::bitwise_and(mask, view_mask, mask);
  return mask;
}

double EstimateMarkerRadius(const cv::Mat& image_bgr, const std::vector<cv::Point2d>& markers) {
  if (markers.empty()) return 4.0;
  const cv::Mat img = ToFloatLevels(image_bgr);
  std::vector<double> radii;
  const int kRay = 24;
  for (size_t m = 0; m < markers.size(); ++m) {
    double nn = 1e9;
    for (size_t j = 0; j < markers.size(); ++j)
      if (j != m) nn = std::min(nn, cv::norm(markers[m] - markers[j]));
    const double r_max = std::clamp(0.45 * nn, 4.0, 30.0);
    auto ring = [&](double r) {
      cv::Vec3d s(0, 0, 0);
      for (int a = 0; a < kRay; ++a) {
        const double t = 2 * CV_PI * a / kRay;
        cv::Mat p = BilinearSample(img, markers[m].x + r * std::cos(t), markers[m].y + r * std::sin(t));
        s += cv::Vec3d(p.at<cv::Vec3f>(0));
      }
      return s / kRay;
    };
    const cv::Vec3d skin = (ring(r_max) + ring(r_max - 1)) * 0.5;
    cv::Mat c = BilinearSample(img, markers[m].x, markers[m].y);
    const cv::Vec3d dot(c.at<cv::Vec3f>(0));
    const double contrast = cv::norm(dot - skin);
    if (contrast < 20) continue;  // dot not distinguishable here (hidden, or a bad track)
    for (double r = 0.5; r <= r_max; r += 0.25) {
      if (cv::norm(ring(r) - skin) < 0.5 * contrast) {
        radii.push_back(r);
        break;
      }
    }
  }
  if (radii.empty()) return 4.0;
  std::nth_element(radii.begin(), radii.begin() + radii.size() / 2, radii.end());
  return std::max(1.0, radii[radii.size() / 2]);
}

namespace {

// Width of the band past the marker discs whose colour (not luminance) the ratio's disc fill
// replaces, px (docs/details.md, step 2).
constexpr int kChromaGuardPx = 2;

// Fill of holes from their surroundings, precomputed once per hole layout: every hole pixel
// looks along 8 directions for the first pixel outside the holes and takes an inverse-distance
// weighted mean of those (a Shepard interpolation of the hole's rim). Applied per frame it
// costs 8 taps per hole pixel. (Hand-written: OpenCV's inpaint solves a PDE per call and is
// two orders of magnitude slower for 300 small discs.)
struct FillStencil {
  int cols = 0;
  std::vector<int> hole;        // pixel index y * cols + x of each hole pixel
  std::vector<int> begin;       // taps of hole k: [begin[k], begin[k + 1])
  std::vector<int> tap;         // pixel index of each tap
  std::vector<float> weight;    // normalised per hole pixel (sum 1)
};

FillStencil BuildFillStencil(const cv::Mat& holes) {
  FillStencil st;
  st.cols = holes.cols;
  st.begin.push_back(0);
  static const int kDir[8][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}, {1, 1}, {-1, 1}, {1, -1}, {-1, -1}};
  const int max_steps = 64;
  for (int y = 0; y < holes.rows; ++y) {
    const uchar* h = holes.ptr<uchar>(y);
    for (int x = 0; x < holes.cols; ++x) {
      if (!h[x]) continue;
      const size_t first = st.tap.size();
      float sum = 0;
      for (const auto& d : kDir) {
        int xx = x, yy = y;
        for (int k = 1; k <= max_steps; ++k) {
          xx += d[0];
          yy += d[1];
          if (xx < 0 || yy < 0 || xx >= holes.cols || yy >= holes.rows) break;
          if (!holes.at<uchar>(yy, xx)) {
            const float w = 1.0f / (k * ((d[0] && d[1]) ? 1.41421356f : 1.0f));
            st.tap.push_back(yy * holes.cols + xx);
            st.weight.push_back(w);
            sum += w;
            break;
          }
        }
      }
      if (st.tap.size() == first) continue;  // nothing outside within reach: left as it is
      for (size_t t = first; t < st.tap.size(); ++t) st.weight[t] /= sum;
      st.hole.push_back(y * holes.cols + x);
      st.begin.push_back(static_cast<int>(st.tap.size()));
    }
  }
  return st;
}

// Applies the fill to a continuous CV_32FC(C) image of the stencil's layout. Written as
// v0 + sum w_j (v_j - v0), so a constant image stays exactly constant.
template <int C>
void ApplyFillT(const FillStencil& st, float* img) {
  for (size_t k = 0; k < st.hole.size(); ++k) {
    const int b = st.begin[k], e = st.begin[k + 1];
    const float* v0 = img + static_cast<size_t>(st.tap[b]) * C;
    float acc[C];
    for (int c = 0; c < C; ++c) acc[c] = 0;
    for (int t = b + 1; t < e; ++t) {
      const float* v = img + static_cast<size_t>(st.tap[t]) * C;
      const float w = st.weight[t];
      for (int c = 0; c < C; ++c) acc[c] += w * (v[c] - v0[c]);
    }
    float* o = img + static_cast<size_t>(st.hole[k]) * C;
    for (int c = 0; c < C; ++c) o[c] = v0[c] + acc[c];
  }
}

#if defined(__SSE2__)
// Four channels (the ratio's B, G, R, L): one vector per tap, the same sums in the same order.
template <>
void ApplyFillT<4>(const FillStencil& st, float* img) {
  for (size_t k = 0; k < st.hole.size(); ++k) {
    const int b = st.begin[k], e = st.begin[k + 1];
    const __m128 v0 = _mm_loadu_ps(img + static_cast<size_t>(st.tap[b]) * 4);
    __m128 acc = _mm_setzero_ps();
    for (int t = b + 1; t < e; ++t) {
      const __m128 v = _mm_loadu_ps(img + static_cast<size_t>(st.tap[t]) * 4);
      acc = _mm_add_ps(acc, _mm_mul_ps(_mm_set1_ps(st.weight[t]), _mm_sub_ps(v, v0)));
    }
    _mm_storeu_ps(img + static_cast<size_t>(st.hole[k]) * 4, _mm_add_ps(v0, acc));
  }
}
#endif

void ApplyFill(const FillStencil& st, cv::Mat& img) {
  CV_Assert(img.depth() == CV_32F && img.isContinuous() && img.cols == st.cols);
  float* p = img.ptr<float>();
  switch (img.channels()) {
    case 1: ApplyFillT<1>(st, p); break;
    case 2: ApplyFillT<2>(st, p); break;
    case 3: ApplyFillT<3>(st, p); break;
    case 4: ApplyFillT<4>(st, p); break;
    default: CV_Error(cv::Error::StsBadArg, "ApplyFill: 1-4 channels");
  }
}

// Per-tap weights for the luminance channel (3) of the ratio's fill: each hole's geometric
// weights, those of its taps darker in the neutral than the median of its taps scaled by
// (den / median)^2 (den = neutral + 1 level, the ratio's denominator), renormalised. The ratio's
// noise at a tap grows as 1 / den, and where JPEG undershoots next to a dot (a dark ring of a
// few levels on dark skin) its quotient is a bias of +50-200 % that the fill spread over the
// disc. Taps at or above the median keep their weight (a wrinkle's taps are not outvoted).
std::vector<float> LumaFillWeights(const FillStencil& st, const cv::Mat& den4) {
  CV_Assert(den4.type() == CV_32FC4 && den4.isContinuous() && den4.cols == st.cols);
  const float* den = den4.ptr<float>();
  std::vector<float> w(st.weight.size());
  std::vector<float> d;
  for (size_t k = 0; k < st.hole.size(); ++k) {
    const int b = st.begin[k], e = st.begin[k + 1];
    d.clear();
    for (int t = b; t < e; ++t) d.push_back(den[4 * static_cast<size_t>(st.tap[t]) + 3]);
    std::vector<float> sorted = d;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double med = sorted[sorted.size() / 2];
    double sum = 0;
    for (int t = b; t < e; ++t) {
      const double f = std::min(1.0, d[t - b] / med);
      w[t] = static_cast<float>(st.weight[t] * f * f);
      sum += w[t];
    }
    for (int t = b; t < e; ++t) w[t] = static_cast<float>(w[t] / sum);
  }
  return w;
}

// The fill of channel `c` only of a continuous CV_32FC4 image, with per-tap weights `w` (the
// stencil's layout; each hole's sum 1), as v0 + sum w_j (v_j - v0): a constant stays constant.
void ApplyFillChannel(const FillStencil& st, const std::vector<float>& w, cv::Mat& img, int c) {
  CV_Assert(img.type() == CV_32FC4 && img.isContinuous() && img.cols == st.cols);
  float* p = img.ptr<float>();
  for (size_t k = 0; k < st.hole.size(); ++k) {
    const int b = st.begin[k], e = st.begin[k + 1];
    const float v0 = p[4 * static_cast<size_t>(st.tap[b]) + c];
    float acc = 0;
    for (int t = b + 1; t < e; ++t) acc += w[t] * (p[4 * static_cast<size_t>(st.tap[t]) + c] - v0);
    p[4 * static_cast<size_t>(st.hole[k]) + c] = v0 + acc;
  }
}

// The chroma fill of the ratio's B, G, R channels (CV_32FC4 B, G, R, luminance): each of them
// minus the luminance channel, interpolated from the stencil's taps, plus the pixel's own
// luminance channel: o_c = o_L + sum_j w_j (v_c - v_L)_j. Shading (wrinkles) changes the four
// channels alike and stays in o_L; what the dot's colour adds to one channel does not.
void ApplyChromaFill(const FillStencil& st, cv::Mat& img) {
  CV_Assert(img.type() == CV_32FC4 && img.isContinuous() && img.cols == st.cols);
  float* p = img.ptr<float>();
  for (size_t k = 0; k < st.hole.size(); ++k) {
    const int b = st.begin[k], e = st.begin[k + 1];
#if defined(__SSE2__)
    __m128 acc = _mm_setzero_ps();
    for (int t = b; t < e; ++t) {
      const __m128 v = _mm_loadu_ps(p + static_cast<size_t>(st.tap[t]) * 4);
      const __m128 l = _mm_shuffle_ps(v, v, _MM_SHUFFLE(3, 3, 3, 3));
      acc = _mm_add_ps(acc, _mm_mul_ps(_mm_set1_ps(st.weight[t]), _mm_sub_ps(v, l)));
    }
    float* o = p + static_cast<size_t>(st.hole[k]) * 4;
    float a[4];
    _mm_storeu_ps(a, acc);
    for (int c = 0; c < 3; ++c) o[c] = o[3] + a[c];
#else
    float acc[3] = {0, 0, 0};
    for (int t = b; t < e; ++t) {
      const float* v = p + static_cast<size_t>(st.tap[t]) * 4;
      for (int c = 0; c < 3; ++c) acc[c] += st.weight[t] * (v[c] - v[3]);
    }
    float* o = p + static_cast<size_t>(st.hole[k]) * 4;
    for (int c = 0; c < 3; ++c) o[c] = o[3] + acc[c];
#endif
  }
}

cv::Mat DiscMask(cv::Size size, const std::vector<cv::Point2d>& centres, double radius_px, cv::Point offset = {}) {
  // Pixels whose centre lies within radius_px of a marker centre (sub-pixel centres, no
  // rounding of the radius: every extra ring of a disc is skin whose ratio is replaced).
  cv::Mat holes = cv::Mat::zeros(size, CV_8U);
  const double r2 = radius_px * radius_px;
  for (const auto& c : centres) {
    const double cx = c.x - offset.x, cy = c.y - offset.y;
    const int ya = std::max(0, static_cast<int>(std::ceil(cy - radius_px))),
              yb = std::min(size.height - 1, static_cast<int>(std::floor(cy + radius_px)));
    for (int y = ya; y <= yb; ++y) {
      const double h2 = r2 - (y - cy) * (y - cy);
      if (h2 < 0) continue;
      const double h = std::sqrt(h2);
      const int xa = std::max(0, static_cast<int>(std::ceil(cx - h))),
                xb = std::min(size.width - 1, static_cast<int>(std::floor(cx + h)));
      uchar* row = holes.ptr<uchar>(y);
      for (int x = xa; x <= xb; ++x) row[x] = 255;
    }
  }
  return holes;
}

// Sensor noise sd (levels) of a CV_32F image over `mask`: Immerkaer's 3x3 operator
// [1 -2 1; -2 4 -2; 1 -2 1] cancels smooth shading and has gain 6 on white noise; the median of
// its magnitude (x 1.4826, a Gaussian's MAD) ignores the edges and texture it also responds to.
double EstimateNoiseSigma(const cv::Mat& luma, const cv::Mat& mask) {
  cv::Mat r;
  const cv::Matx33f k(1, -2, 1, -2, 4, -2, 1, -2, 1);
  cv::filter2D(luma, r, CV_32F, k);
  cv::Mat inner;
  cv::erode(mask, inner, cv::Mat());
  std::vector<float> v;
  for (int y = 1; y + 1 < r.rows; ++y) {
    const float* p = r.ptr<float>(y);
    const uchar* mk = inner.ptr<uchar>(y);
    for (int x = 1; x + 1 < r.cols; ++x)
      if (mk[x]) v.push_back(std::abs(p[x]));
  }
  if (v.size() < 100) return 1.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return 1.4826 * v[v.size() / 2] / 6.0;
}

// Each dot's own footprint (full-image px) into `holes` (roi layout, offset `roi.tl()`): the
// pixels within its window whose colour lies toward the dot's colour from the surrounding skin by
// more than 3 noise sd (projected on that direction; at least 5 % of the contrast), 4-connected to
// its centre, then grown by `margin_px`. Dots on a curved face are ellipses, so a circle of the
// median radius leaves the ends of their long axes - and their colour - outside the disc: the
// warped frame's dot edge then divides by skin and every marker becomes a coloured blotch.
void AddDotFootprints(const cv::Mat& img, const std::vector<cv::Point2d>& markers, double noise_sigma,
                      double margin_px, cv::Rect roi, cv::Mat& holes) {
  cv::Mat fp = cv::Mat::zeros(holes.size(), CV_8U);
  std::vector<cv::Point> stack;
  for (size_t m = 0; m < markers.size(); ++m) {
    double nn = 1e9;
    for (size_t j = 0; j < markers.size(); ++j)
      if (j != m) nn = std::min(nn, cv::norm(markers[m] - markers[j]));
    const double R = std::clamp(0.45 * nn, 4.0, 30.0);
    const cv::Point2d c = markers[m];
    const int x0 = std::max(0, cvFloor(c.x - R)), x1 = std::min(img.cols - 1, cvCeil(c.x + R));
    const int y0 = std::max(0, cvFloor(c.y - R)), y1 = std::min(img.rows - 1, cvCeil(c.y + R));
    std::vector<float> ring[3];
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double d = std::hypot(x - c.x, y - c.y);
        if (d < R - 1.5 || d > R) continue;
        const cv::Vec3f p = img.at<cv::Vec3f>(y, x);
        for (int k = 0; k < 3; ++k) ring[k].push_back(p[k]);
      }
    if (ring[0].size() < 8) continue;
    cv::Vec3f skin;
    for (int k = 0; k < 3; ++k) {
      std::nth_element(ring[k].begin(), ring[k].begin() + ring[k].size() / 2, ring[k].end());
      skin[k] = ring[k][ring[k].size() / 2];
    }
    const int cx = cvRound(c.x), cy = cvRound(c.y);
    if (cx < 1 || cy < 1 || cx >= img.cols - 1 || cy >= img.rows - 1) continue;
    cv::Vec3f dot(0, 0, 0);
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) dot += img.at<cv::Vec3f>(cy + dy, cx + dx) / 9.0f;
    const cv::Vec3f dir = dot - skin;
    const double c2 = dir.dot(dir), contrast = std::sqrt(c2);
    if (contrast < 20) continue;  // as EstimateMarkerRadius: no distinguishable dot here
    const double thr = std::max(0.05, 3 * noise_sigma / contrast);
    auto toward = [&](int x, int y) { return (img.at<cv::Vec3f>(y, x) - skin).dot(dir) / c2; };
    auto inside = [&](int x, int y) {
      return x >= x0 && x <= x1 && y >= y0 && y <= y1 && std::hypot(x - c.x, y - c.y) <= R - 1.5 &&
             roi.contains({x, y});
    };
    if (!inside(cx, cy) || toward(cx, cy) <= thr) continue;
    stack.assign(1, {cx, cy});
    fp.at<uchar>(cy - roi.y, cx - roi.x) = 255;
    while (!stack.empty()) {
      const cv::Point p = stack.back();
      stack.pop_back();
      static const int kN[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
      for (const auto& d : kN) {
        const int x = p.x + d[0], y = p.y + d[1];
        if (!inside(x, y) || fp.at<uchar>(y - roi.y, x - roi.x) || toward(x, y) <= thr) continue;
        fp.at<uchar>(y - roi.y, x - roi.x) = 255;
        stack.push_back({x, y});
      }
    }
  }
  if (margin_px > 0) {
    const int r = static_cast<int>(std::floor(margin_px));
    cv::Mat k = cv::Mat::zeros(2 * r + 1, 2 * r + 1, CV_8U);
    for (int y = -r; y <= r; ++y)
      for (int x = -r; x <= r; ++x) k.at<uchar>(y + r, x + r) = std::hypot(x, y) <= margin_px ? 1 : 0;
    cv::dilate(fp, fp, k);
  }
  cv::bitwise_or(holes, fp, holes);
}

}  // namespace

void FillDiscs(cv::Mat& image, const std::vector<cv::Point2d>& centres, double radius_px) {
  if (centres.empty() || radius_px <= 0 || image.empty()) return;
  CV_Assert(image.channels() >= 1 && image.channels() <= 4);
  const cv::Mat holes = DiscMask(image.size(), centres, radius_px);
  const FillStencil st = BuildFillStencil(holes);
  cv::Mat f;
  image.convertTo(f, CV_32F);
  if (!f.isContinuous()) f = f.clone();
  ApplyFill(st, f);
  cv::Mat back;
  f.convertTo(back, image.type());
  back.copyTo(image, holes);
}

cv::Mat Luminance(const cv::Mat& bgr32f) {
  cv::Mat y;
  cv::transform(bgr32f, y, cv::Matx13f(0.114f, 0.587f, 0.299f));
  return y;
}

cv::Mat CosineBlend(const cv::Mat& a, const cv::Mat& b, double t) {
  const double w = 0.5 * (1.0 - std::cos(CV_PI * std::clamp(t, 0.0, 1.0)));
  cv::Mat out;
  cv::addWeighted(a, 1.0 - w, b, w, 0.0, out);
  return out;
}

// ------------------------------------------------------------------------------------------

// Everything that depends only on the neutral frame is computed once here, restricted to the
// mask's bounding box `roi`: per frame, only the roi is warped, divided, filled and smoothed.
struct RatioExtractor::Impl {
  DetailOptions options;
  RbfOptions rbf;        // options.rbf with the kernel the refinement asks for
  std::string context;
  cv::Size size;
  cv::Rect roi;          // bounding box of the mask (full-image px)
  MarkerSet neutral_markers;
  cv::Mat view_mask;     // CV_8U, 255 inside the front view (full image if none given)
  bool view_full = true; // view_mask is 255 everywhere
  cv::Mat neutral;       // CV_32FC3 levels, markers filled (inside roi)
  cv::Mat neutral_luma;  // CV_32F
  cv::Mat mask;          // CV_8U face & not dark, full image
  cv::Mat mask_roi;      // mask(roi), continuous
  cv::Mat den_roi;       // CV_32FC4 (B, G, R, L) of the neutral + guard, over roi
  cv::Mat conf_base;     // CV_32F neutral-only confidence over roi (gradient risk x mask)
  cv::Mat risk;          // CV_32F |grad ln F_0| (max over channels, 3x3 max) over roi
  cv::Mat risk_energy;   // CV_32F its local mean square (residual_sigma_px) + edge_floor^2
  cv::Mat noise_energy;  // CV_32F residual energy the sensor noise alone explains, x margin
  cv::Mat lk_gx, lk_gy;  // CV_32F grad ln L_0 over roi (shift projection)
  cv::Mat lk_ixx, lk_ixy, lk_iyy;  // CV_32F inverse of G * (g g^T) + edge_floor^2 I
  cv::Mat lk_gr, lk_grb;  // CV_32FC2 work buffers: g r and its Gaussian
  cv::Mat holes_full;    // CV_8U the discs, full image
  cv::Mat dev_noise_var; // CV_32F noise variance of the (smoothed) ratio deviation over roi
  double noise_sigma = 1;  // luminance noise sd, levels
  cv::Mat log_luma0;     // CV_32F ln of the neutral's luminance over roi
  FillStencil holes;     // neutral marker discs, roi layout
  std::vector<float> holes_luma_w;  // the ratio's luminance fill weights over `holes` (LumaFillWeights)
  FillStencil chroma_holes;  // the discs grown by kChromaGuardPx: the ratio's chroma fill
  cv::Mat holes_roi;     // CV_8U the discs over roi
  cv::Mat highpass0;     // CV_8U log-intensity high-pass of the neutral (flow input, flow scale)
  cv::Mat texture_w;     // CV_32F flow weights at flow scale: texture strength inside the mask
  cv::Mat energy0;       // CV_32F local high-pass energy of the neutral at flow scale
  cv::Mat h0;            // CV_32F highpass0 in ln units
  cv::Mat irls_small, irls_small_blurred;  // CV_32FC3 work buffers of the IRLS at half flow scale
  double texture_prior = 0;
  int flow_scale = 1;
  double radius_px = 4;
  std::vector<std::string> basis_labels;  // cache of the factorised system
  RbfBasis basis;
  cv::Ptr<cv::DISOpticalFlow> flow;
  // Work buffers reused between frames (fresh large allocations cost page faults per frame).
  cv::Mat frame_f, map, warped, warped8, dev, dev_s, conf, flow_small, composed, log_ratio;
  cv::Mat frame_src;  // with the flow: the frame as resampled, CV_8UC4 (8-bit BGR frames) or CV_32FC4 levels
  cv::Mat warped_luma;  // CV_32F with the flow: the RBF-warped frame's luminance (roi)
  bool luma_kept = false;  // Ratio left max(luminance, 1) of the warped frame in log_ratio
  int mask_count = 0;      // non-zero pixels of mask_roi
  int trusted_count = -1;  // this frame's mask pixels with confidence >= 0.5 (-1: not counted)
};

namespace {

inline float LumaOf(float b, float g, float r) { return 0.114f * b + 0.587f * g + 0.299f * r; }

// max over channels of |grad ln F| (1/px) on a lightly smoothed copy (sensor noise alone must
// not look like an edge), then its local maximum over 3 x 3: a registration error of a few
// tenths of a px reaches the neighbourhood's steepest slope.
cv::Mat GradLogMax(const cv::Mat& bgr) {
  std::vector<cv::Mat> ch;
  cv::split(bgr, ch);
  cv::Mat risk = cv::Mat::zeros(bgr.size(), CV_32F);
  for (auto& c : ch) {
    cv::Mat l, gx, gy, mag;
    cv::max(c, 1.0, l);
    cv::log(l, l);
    cv::GaussianBlur(l, l, {0, 0}, 0.8);
    cv::Sobel(l, gx, CV_32F, 1, 0, 3, 1.0 / 8);
    cv::Sobel(l, gy, CV_32F, 0, 1, 3, 1.0 / 8);
    cv::magnitude(gx, gy, mag);
    cv::max(risk, mag, risk);
  }
  cv::dilate(risk, risk, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  return risk;
}

// Local mean of the squared high-pass (ln units^2) around every pixel.
cv::Mat LocalEnergy(const cv::Mat& hp8u, double sigma) {
  cv::Mat h, e;
  hp8u.convertTo(h, CV_32F, 0.5 / 255.0, -128 * 0.5 / 255.0);
  e = h.mul(h);
  cv::GaussianBlur(e, e, {0, 0}, sigma);
  return e;
}

std::vector<cv::Point2d> Values(const MarkerSet& m) {
  std::vector<cv::Point2d> v;
  for (const auto& [k, p] : m) v.push_back(p);
  return v;
}

// cv::resize INTER_AREA's general case (a scale that is not an integer, as halving an odd size
// is), with OpenCV's own weight tables and order of sums, so the values are the same; faster
// where the columns are an exact halving (the usual case: only the roi's height is odd).
struct AreaTap {
  int d, s;
  float a;
};
std::vector<AreaTap> AreaTabs(int ssize, int dsize) {
  std::vector<AreaTap> tab;
  const double scale = 1.0 / (static_cast<double>(dsize) / ssize);
  for (int dx = 0; dx < dsize; ++dx) {
    const double fsx1 = dx * scale, fsx2 = fsx1 + scale;
    const double cell = std::min(scale, ssize - fsx1);
    int sx1 = cvCeil(fsx1), sx2 = cvFloor(fsx2);
    sx2 = std::min(sx2, ssize - 1);
    sx1 = std::min(sx1, sx2);
    if (sx1 - fsx1 > 1e-3) tab.push_back({dx, sx1 - 1, static_cast<float>((sx1 - fsx1) / cell)});
    for (int sx = sx1; sx < sx2; ++sx) tab.push_back({dx, sx, static_cast<float>(1.0 / cell)});
    if (fsx2 - sx2 > 1e-3) tab.push_back({dx, sx2, static_cast<float>(std::min(std::min(fsx2 - sx2, 1.), cell) / cell)});
  }
  return tab;
}

template <typename T, int cn>
void AreaResizeT(const cv::Mat& src, cv::Mat& dst) {
  const int dw = dst.cols * cn;
  const bool pairs = src.cols == 2 * dst.cols;  // each output column the mean of two (0.5 each)
  const std::vector<AreaTap> xt = pairs ? std::vector<AreaTap>{} : AreaTabs(src.cols, dst.cols);
  const std::vector<AreaTap> yt = AreaTabs(src.rows, dst.rows);
  std::vector<float> buf(dw), sum(dw);
  int prev = yt.empty() ? 0 : yt[0].d;
  for (const AreaTap& ty : yt) {
    const T* S = src.ptr<T>(ty.s);
    if (pairs) {
      float* bp = buf.data();
      for (int x = 0; x < dst.cols; ++x)
        for (int c = 0; c < cn; ++c)
          bp[x * cn + c] = static_cast<float>(S[2 * x * cn + c]) * 0.5f + static_cast<float>(S[(2 * x + 1) * cn + c]) * 0.5f;
    } else {
      std::fill(buf.begin(), buf.end(), 0.0f);
      for (const AreaTap& tx : xt)
        for (int c = 0; c < cn; ++c) buf[tx.d * cn + c] += S[tx.s * cn + c] * tx.a;
    }
    const float beta = ty.a;
    if (ty.d != prev) {
      T* D = dst.ptr<T>(prev);
      for (int k = 0; k < dw; ++k) {
        D[k] = cv::saturate_cast<T>(sum[k]);
        sum[k] = beta * buf[k];
      }
      prev = ty.d;
    } else {
      for (int k = 0; k < dw; ++k) sum[k] += beta * buf[k];
    }
  }
  T* D = dst.ptr<T>(prev);
  for (int k = 0; k < dw; ++k) D[k] = cv::saturate_cast<T>(sum[k]);
}

cv::Mat Shrink(const cv::Mat& img, int scale) {
  if (scale == 1) return img;
  if (scale == 2 && img.cols % 2 == 0 && img.rows % 2 == 1 && img.rows > 1 && img.channels() <= 4 &&
      (img.depth() == CV_32F || img.depth() == CV_8U)) {
    cv::Mat out(cv::Size(img.cols / 2, (img.rows + 1) / 2), img.type());
    const bool f = img.depth() == CV_32F;
    switch (img.channels()) {
      case 1: f ? AreaResizeT<float, 1>(img, out) : AreaResizeT<uchar, 1>(img, out); break;
      case 2: f ? AreaResizeT<float, 2>(img, out) : AreaResizeT<uchar, 2>(img, out); break;
      case 3: f ? AreaResizeT<float, 3>(img, out) : AreaResizeT<uchar, 3>(img, out); break;
      default: f ? AreaResizeT<float, 4>(img, out) : AreaResizeT<uchar, 4>(img, out); break;
    }
    return out;
  }
  if (scale == 2 && img.cols % 2 == 0 && img.rows % 2 == 0 && (img.depth() == CV_32F || img.depth() == CV_8U)) {
    // An exact halving as cv::resize INTER_AREA does it (the mean of 2 x 2 pixels; 8-bit
    // rounded as (a + b + c + d + 2) >> 2), in a plain loop: the same values (float sums up
    // to their order) in a third of the time.
    const int cn = img.channels(), w = img.cols / 2, h = img.rows / 2;
    cv::Mat out(h, w, img.type());
    for (int y = 0; y < h; ++y) {
      if (img.depth() == CV_32F) {
        const float *a = img.ptr<float>(2 * y), *b = img.ptr<float>(2 * y + 1);
        float* o = out.ptr<float>(y);
        for (int x = 0; x < w; ++x)
          for (int c = 0; c < cn; ++c) {
            const int i = 2 * x * cn + c;
            // (OpenCV's order: pairs of pairs where it vectorises, 1 and 4 channels, else in turn)
            o[x * cn + c] = (cn == 3 ? ((a[i] + a[i + cn]) + b[i]) + b[i + cn] : (a[i] + a[i + cn]) + (b[i] + b[i + cn])) * 0.25f;
          }
      } else {
        const uchar *a = img.ptr<uchar>(2 * y), *b = img.ptr<uchar>(2 * y + 1);
        uchar* o = out.ptr<uchar>(y);
        for (int x = 0; x < w; ++x)
          for (int c = 0; c < cn; ++c) {
            const int i = 2 * x * cn + c;
            o[x * cn + c] = static_cast<uchar>((a[i] + a[i + cn] + b[i] + b[i + cn] + 2) >> 2);
          }
      }
    }
    return out;
  }
  cv::Mat out;
  cv::resize(img, out, cv::Size((img.cols + scale - 1) / scale, (img.rows + scale - 1) / scale), 0, 0,
             cv::INTER_AREA);
  return out;
}

// The flow's input: the log-intensity high-pass ln L - G * ln L of a CV_32F luminance (levels),
// clipped to +-0.25 ln units (about +-28 % contrast) as CV_8U (128 = 0), area-averaged to
// 1 / scale. The Gaussian low-pass (sigma_px, full-resolution px) is taken at 1 / scale and
// upsampled (it is smooth there; a quarter of the cost); the difference, its clipping and
// rounding stay at full resolution (taking them after the average instead cost 0.01 of wrinkle
// correlation on the fixture).
cv::Mat FlowHighPass(const cv::Mat& luma, double sigma_px, int scale) {
  cv::Mat l, low, out;
  cv::max(luma, 1.0, l);
  cv::log(l, l);
  if (scale > 1) {
    cv::Mat small;
    cv::GaussianBlur(Shrink(l, scale), small, {0, 0}, sigma_px / scale);
    cv::resize(small, low, l.size(), 0, 0, cv::INTER_LINEAR);
  } else {
    cv::GaussianBlur(l, low, {0, 0}, sigma_px);
  }
  const cv::Mat hp = l - low;
  hp.convertTo(out, CV_8U, 255.0 / 0.5, 128.0);
  return Shrink(out, scale);
}

// Normalised convolution at `scale`: sum(G * w v) / sum(G * w) for each channel of v
// (CV_32FC4), returned at full roi size; 0 where no weight is near.
cv::Mat WeightedSmooth(const cv::Mat& v, const cv::Mat& w, double sigma_px, int scale) {
  cv::Mat vs = Shrink(v, scale), ws = Shrink(w, scale);
  std::vector<cv::Mat> ch;
  cv::split(vs, ch);
  for (auto& c : ch) c = c.mul(ws);
  cv::Mat num, den;
  cv::merge(ch, num);
  const double sg = sigma_px / scale;
  cv::GaussianBlur(num, num, {0, 0}, sg);
  cv::GaussianBlur(ws, den, {0, 0}, sg);
  cv::Mat den4, inv;
  cv::max(den, 1e-4f, inv);
  cv::divide(1.0, inv, inv);
  inv.setTo(0, den < 1e-4f);
  cv::Mat in4[] = {inv, inv, inv, inv};
  cv::merge(in4, 4, den4);
  num = num.mul(den4);
  if (scale == 1) return num;
  cv::Mat up;
  cv::resize(num, up, v.size(), 0, 0, cv::INTER_LINEAR);
  return up;
}

}  // namespace

RatioExtractor::RatioExtractor(const cv::Mat& neutral_bgr, const MarkerSet& neutral_markers,
                               const cv::Mat& view_mask,
                               const std::vector<cv::Point2d>& face_polygon,
                               const DetailOptions& options, const std::string& context)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  std::string why;
  Require(options.Check(&why), context, why);
  Require(!neutral_bgr.empty(), context, "the neutral frame is empty");
  m.options = options;
  m.rbf = options.rbf;
  if (options.refine.mode == RefineMode::kFlow && options.refine.smooth_kernel) {
    // (Its dense map is cubic between the nodes: at the exp kernel's grid step it is the more
    // accurate of the two, rbf_warp.h.)
    m.rbf.kernel = RbfKernel::kMatern32;
  }
  m.context = context;
  m.size = neutral_bgr.size();
  m.neutral_markers = neutral_markers;
  m.view_mask = view_mask.empty() ? cv::Mat(m.size, CV_8U, cv::Scalar(255)) : view_mask.clone();
  Require(m.view_mask.size() == m.size, context, "view mask size differs from the frame size");
  m.view_full = cv::countNonZero(m.view_mask) == static_cast<int>(m.view_mask.total());
  const std::vector<cv::Point2d> pts = Values(neutral_markers);
  Require(pts.size() >= 3, context,
          "the neutral frame has " + std::to_string(pts.size()) + " front-view markers; need >= 3");
  {
    std::vector<std::string> labels;
    for (const auto& [k, p] : neutral_markers) labels.push_back(k);
    const RbfFitStatus st = m.basis.Factorize(pts, m.rbf, &labels);
    Require(st.ok, context, "neutral frame: " + st.message);
    m.basis_labels = labels;
  }
  m.radius_px = options.ratio.marker_radius_px > 0
                    ? options.ratio.marker_radius_px
                    : EstimateMarkerRadius(neutral_bgr, pts) + options.ratio.marker_margin_px;
  m.neutral = ToFloatLevels(neutral_bgr);
  double margin = options.ratio.mask_margin_px;
  if (margin < 0) {  // automatic: half the median nearest-neighbour spacing of the markers
    std::vector<double> nn;
    for (size_t i = 0; i < pts.size(); ++i) {
      double best = 1e9;
      for (size_t j = 0; j < pts.size(); ++j)
        if (j != i) best = std::min(best, cv::norm(pts[i] - pts[j]));
      nn.push_back(best);
    }
    std::nth_element(nn.begin(), nn.begin() + nn.size() / 2, nn.end());
    margin = 0.5 * nn[nn.size() / 2];
  }
  m.mask = FaceMask(m.size, pts, margin, face_polygon, m.view_mask);
  // Marker discs are filled over the roi before anything looks at the neutral's pixels.
  m.roi = cv::boundingRect(m.mask);
  if (m.roi.empty()) m.roi = cv::Rect(0, 0, std::min(m.size.width, 1), std::min(m.size.height, 1));
  m.holes_roi = DiscMask(m.roi.size(), pts, m.radius_px, m.roi.tl());
  {
    // Noise of the neutral's luminance (the footprints' threshold, the residual's floor).
    const cv::Mat luma = Luminance(m.neutral(m.roi));
    m.noise_sigma = options.ratio.noise_sigma >= 0 ? options.ratio.noise_sigma
                                                   : EstimateNoiseSigma(luma, m.mask(m.roi));
  }
  if (options.ratio.dot_footprint && options.ratio.marker_radius_px <= 0) {
    AddDotFootprints(m.neutral, pts, m.noise_sigma, options.ratio.footprint_margin * m.radius_px, m.roi,
                     m.holes_roi);
  }
  m.holes = BuildFillStencil(m.holes_roi);
  m.holes_full = cv::Mat::zeros(m.size, CV_8U);
  m.holes_roi.copyTo(m.holes_full(m.roi));
  {
    cv::Mat n = m.neutral(m.roi).clone();
    ApplyFill(m.holes, n);
    n.copyTo(m.neutral(m.roi));
  }
  m.neutral_luma = Luminance(m.neutral);
  cv::Mat bright = m.neutral_luma >= options.ratio.dark_level;
  cv::bitwise_and(m.mask, bright, m.mask);
  m.mask_roi = m.mask(m.roi).clone();
  m.mask_count = cv::countNonZero(m.mask_roi);
  {
    // Guarded denominators (see Process).
    // The luminance exactly as Process computes the frame's, so equal pixels divide to 1.
    const cv::Mat n = m.neutral(m.roi);
    m.den_roi.create(m.roi.size(), CV_32FC4);
    for (int y = 0; y < n.rows; ++y) {
      const float* p = n.ptr<float>(y);
      float* d = m.den_roi.ptr<float>(y);
      for (int x = 0; x < n.cols; ++x) {
        d[4 * x] = p[3 * x] + 1.0f;
        d[4 * x + 1] = p[3 * x + 1] + 1.0f;
        d[4 * x + 2] = p[3 * x + 2] + 1.0f;
        d[4 * x + 3] = LumaOf(p[3 * x], p[3 * x + 1], p[3 * x + 2]) + 1.0f;
      }
    }
  }
  m.holes_luma_w = LumaFillWeights(m.holes, m.den_roi);
  {
    // The ratio's colour past the discs' tight rim: the dot's anti-aliased, JPEG-smeared
    // (4:2:0 chroma) edge in either frame lies a pixel or two outside the neutral's footprint.
    cv::Mat grown;
    const int g = kChromaGuardPx;
    cv::dilate(m.holes_roi, grown, cv::getStructuringElement(cv::MORPH_RECT, {2 * g + 1, 2 * g + 1}));
    m.chroma_holes = BuildFillStencil(grown);
  }
  if (options.ratio.denoise_sigma_px > 0) {
    // Noise variance of the ratio deviation: both frames add sigma^2 / (F_0 + 1)^2, and the
    // Liu smoothing keeps the sum of its kernel's squared weights of it (per axis).
    double keep = 1.0;
    if (options.ratio.smooth_sigma_px > 0) {
      const double s = options.ratio.smooth_sigma_px;
      const cv::Mat k = cv::getGaussianKernel(2 * static_cast<int>(std::ceil(4 * s)) + 1, s, CV_64F);
      keep = std::pow(k.dot(k), 2);
    }
    cv::Mat den = m.neutral_luma(m.roi) + 1.0f;
    cv::divide(2.0 * keep * m.noise_sigma * m.noise_sigma, den.mul(den), m.dev_noise_var);
  }
  const RefineOptions& ro = options.refine;
  if (ro.confidence && ro.measured_uncertainty) {
    m.risk = GradLogMax(m.neutral(m.roi));
    cv::GaussianBlur(m.risk.mul(m.risk), m.risk_energy, {0, 0}, ro.residual_sigma_px);
    m.risk_energy += ro.edge_floor * ro.edge_floor;
    // What the noise alone puts into the residual's local energy: each image adds
    // sigma^2 / F_0^2 to the variance of the log ratio (the high-pass barely changes it).
    cv::Mat l0;
    cv::max(m.neutral_luma(m.roi), 1.0, l0);
    cv::divide(2.0 * ro.residual_noise_margin * m.noise_sigma * m.noise_sigma, l0.mul(l0), m.noise_energy);
    cv::GaussianBlur(m.noise_energy, m.noise_energy, {0, 0}, ro.residual_sigma_px);
    cv::max(m.neutral_luma(m.roi), 1.0, m.log_luma0);
    cv::log(m.log_luma0, m.log_luma0);
    if (ro.shift_projection) {
      // Lucas-Kanade normal matrix of the neutral's log-luminance gradients over the
      // residual's window, with edge_floor^2 on the diagonal (bare skin explains nothing).
      cv::Mat l;
      cv::GaussianBlur(m.log_luma0, l, {0, 0}, 0.8);
      cv::Sobel(l, m.lk_gx, CV_32F, 1, 0, 3, 1.0 / 8);
      cv::Sobel(l, m.lk_gy, CV_32F, 0, 1, 3, 1.0 / 8);
      cv::Mat xx, xy, yy;
      const cv::Size z(0, 0);
      cv::GaussianBlur(m.lk_gx.mul(m.lk_gx), xx, z, ro.residual_sigma_px);
      cv::GaussianBlur(m.lk_gx.mul(m.lk_gy), xy, z, ro.residual_sigma_px);
      cv::GaussianBlur(m.lk_gy.mul(m.lk_gy), yy, z, ro.residual_sigma_px);
      const double f2 = ro.edge_floor * ro.edge_floor;
      xx += f2;
      yy += f2;
      cv::Mat det = xx.mul(yy) - xy.mul(xy);
      cv::divide(yy, det, m.lk_ixx);
      cv::divide(-xy, det, m.lk_ixy);
      cv::divide(xx, det, m.lk_iyy);
    }
    m.mask_roi.convertTo(m.conf_base, CV_32F, 1.0 / 255);
  } else if (ro.confidence) {
    const cv::Mat risk = GradLogMax(m.neutral(m.roi));
    cv::Mat conf = 2.0 - risk * (ro.base_uncertainty_px / ro.max_false_ratio);
    cv::min(conf, 1.0, conf);
    cv::max(conf, 0.0, conf);
    conf.setTo(0, m.mask_roi == 0);
    m.conf_base = conf;
  } else {
    m.mask_roi.convertTo(m.conf_base, CV_32F, 1.0 / 255);
  }
  if (ro.mode == RefineMode::kFlow) {
    m.flow_scale = ro.flow_scale;
    m.highpass0 = FlowHighPass(m.neutral_luma(m.roi), ro.highpass_sigma_px, m.flow_scale);
    // Flow weights: texture strength (where a flow is measurable), only inside the mask.
    cv::Mat hp, gx, gy, e;
    m.highpass0.convertTo(hp, CV_32F, 0.5 / 255.0);
    cv::Sobel(hp, gx, CV_32F, 1, 0, 3, 1.0 / 8);
    cv::Sobel(hp, gy, CV_32F, 0, 1, 3, 1.0 / 8);
    e = gx.mul(gx) + gy.mul(gy);
    cv::GaussianBlur(e, e, {0, 0}, 2.0 / m.flow_scale);
    cv::Mat inside;
    Shrink(m.mask_roi, m.flow_scale).convertTo(inside, CV_32F, 1.0 / 255);
    m.texture_w = e.mul(inside);
    m.texture_prior = ro.prior_weight * cv::mean(m.texture_w, inside > 0.5)[0] + 1e-9;
    m.energy0 = LocalEnergy(m.highpass0, 3.0 / m.flow_scale);
    m.highpass0.convertTo(m.h0, CV_32F, 0.5 / 255.0);
    m.flow = cv::DISOpticalFlow::create(ro.flow_preset == 0   ? cv::DISOpticalFlow::PRESET_ULTRAFAST
                                        : ro.flow_preset == 1 ? cv::DISOpticalFlow::PRESET_FAST
                                                              : cv::DISOpticalFlow::PRESET_MEDIUM);
    m.flow->setUseSpatialPropagation(true);
    m.flow->setFinestScale(0);
  }
}

RatioExtractor::~RatioExtractor() = default;
const cv::Mat& RatioExtractor::mask() const { return impl_->mask; }
double RatioExtractor::marker_radius_px() const { return impl_->radius_px; }
double RatioExtractor::noise_sigma() const { return impl_->noise_sigma; }
const cv::Mat& RatioExtractor::marker_holes() const { return impl_->holes_full; }
const cv::Mat& RatioExtractor::neutral() const { return impl_->neutral; }
cv::Rect RatioExtractor::roi() const { return impl_->roi; }

namespace {

// The share of the local squared difference between the high-passes h0 and h1 (CV_32F, flow
// scale) that the flow `flow` (h0(p) ~ h1(p + flow)) explains: (e0 - e1) / (e0 + noise^2) >= 0,
// e0 and e1 the Gaussian (sigma) means of (h1 - h0)^2 without and with the flow applied.
// e0 is the same for every flow: computed by the first call (empty `e0`) and reused.
cv::Mat ExplainedShare(const cv::Mat& h0, const cv::Mat& h1, const cv::Mat& flow, double sigma, double noise,
                       cv::Mat& e0) {
  cv::Mat h1w, grid(flow.size(), CV_32FC2);
  for (int y = 0; y < flow.rows; ++y) {
    const cv::Vec2f* fl = flow.ptr<cv::Vec2f>(y);
    cv::Vec2f* g = grid.ptr<cv::Vec2f>(y);
    for (int x = 0; x < flow.cols; ++x) g[x] = cv::Vec2f(static_cast<float>(x), static_cast<float>(y)) + fl[x];
  }
  cv::remap(h1, h1w, grid, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  if (e0.empty()) {
    cv::Mat d0 = h1 - h0;
    cv::GaussianBlur(d0.mul(d0), e0, {0, 0}, sigma);
  }
  cv::Mat d1 = h1w - h0, e1;
  cv::GaussianBlur(d1.mul(d1), e1, {0, 0}, sigma);
  cv::Mat gain(flow.size(), CV_32F);
  const float n2 = static_cast<float>(noise * noise);
  for (int y = 0; y < flow.rows; ++y) {
    const float *a = e0.ptr<float>(y), *b = e1.ptr<float>(y);
    float* o = gain.ptr<float>(y);
    for (int x = 0; x < flow.cols; ++x) o[x] = std::max((a[x] - b[x]) / (a[x] + n2), 0.0f);
  }
  return gain;
}

// The smoothed residual flow (neutral px, roi layout) between the high-passes of the neutral and
// of `warped_luma` (the RBF-warped frame's luminance over the roi), regularised so it cannot
// bend to absorb a crease (see RefineOptions).
// Returns the flow in m.flow_small (CV_32FC2 at flow scale, full-resolution px) and its RMS
// inside the mask (px).
double SmoothResidualFlow(RatioExtractor::Impl& m, const cv::Mat& warped_luma) {
  const RefineOptions& ro = m.options.refine;
  const int sc = m.flow_scale;
  cv::Mat hp1 = FlowHighPass(warped_luma, ro.highpass_sigma_px, sc);
  cv::Mat raw;
  m.flow->calc(m.highpass0, hp1, raw);
  // A texture-weighted Gaussian mean with a prior pulling toward zero where there is no
  // texture, made robust by reweighting (IRLS, Gaussian weights on the distance to the current
  // smooth field): a wrinkle has no counterpart in the neutral frame, so the raw flow around
  // it disagrees with its neighbourhood and loses its say.
  const int rows = raw.rows, cols = raw.cols;
  cv::Mat w0 = m.texture_w.clone();  // (a copy: the extractor's weights must not change)
  if (ro.reject_new_structure) {
    // A wrinkle (or any detail the neutral lacks) adds high-pass energy in the frame only;
    // there the raw flow matches structure that has no counterpart: weight (E0 / E1)^2.
    const cv::Mat e1 = LocalEnergy(hp1, 3.0 / sc);
    for (int y = 0; y < rows; ++y) {
      const float *a = m.energy0.ptr<float>(y), *b = e1.ptr<float>(y);
      float* w = w0.ptr<float>(y);
      for (int x = 0; x < cols; ++x) {
        const float q = std::min((a[x] + 1e-6f) / (b[x] + 1e-6f), 1.0f);
        w[x] *= q * q;
      }
    }
  }
  cv::Mat h1, e0;
  if (ro.evidence_sigma_px > 0) {
    // Evidence: a raw vector counts only as far as it explains a photometric residual (see
    // ExplainedShare). On bare skin and on a wrinkle the neutral has no counterpart for, no
    // flow explains much, so the RBF warp stays as it is.
    hp1.convertTo(h1, CV_32F, 0.5 / 255.0);
    w0 = w0.mul(ExplainedShare(m.h0, h1, raw, ro.evidence_sigma_px / sc, ro.evidence_noise, e0));
  }
  // Each pass: one Gaussian of (w, w r_x, w r_y) together, then f = G * (w r) / (G * w + prior).
  const double tau = ro.robust_px / sc;  // px: raw vectors this far off keep ~60 % weight
  const double sg = ro.smooth_sigma_px / sc;
  const float kexp = static_cast<float>(-0.5 / (tau * tau)), prior = static_cast<float>(m.texture_prior);
  cv::Mat packed(raw.size(), CV_32FC3), blurred, sf(raw.size(), CV_32FC2, cv::Scalar::all(0));
  cv::Mat rw(1, cols, CV_32F);
  for (int it = 0; it < 3; ++it) {
    for (int y = 0; y < rows; ++y) {
      const float* rr = raw.ptr<float>(y);
      const float* ww = w0.ptr<float>(y);
      const float* ff = sf.ptr<float>(y);
      float* pk = packed.ptr<float>(y);
      float* e = rw.ptr<float>();
      if (it > 0) {
        for (int x = 0; x < cols; ++x) {
          const float d0 = rr[2 * x] - ff[2 * x], d1 = rr[2 * x + 1] - ff[2 * x + 1];
          e[x] = (d0 * d0 + d1 * d1) * kexp;
        }
        cv::exp(rw, rw);
      }
      for (int x = 0; x < cols; ++x) {
        const float w = it > 0 ? ww[x] * e[x] : ww[x];
        pk[3 * x] = w;
        pk[3 * x + 1] = rr[2 * x] * w;
        pk[3 * x + 2] = rr[2 * x + 1] * w;
      }
    }
    if (sg >= 2) {
      // The Gaussian (sigma_px / scale >= 2 px) at half the flow's resolution: the 2 x 2 mean
      // first (1/3 px^2 per axis taken off the Gaussian's variance for it and the upsampling),
      // the sums upsampled bilinearly, the quotient at flow scale. About an eighth of the
      // filter's work; face sweep and fixtures unchanged to +-0.003 (docs/details.md "Speed").
      cv::Mat& small = m.irls_small;
      small = Shrink(packed, 2);  // (= cv::resize INTER_AREA to ((cols + 1) / 2, (rows + 1) / 2))
      cv::GaussianBlur(small, m.irls_small_blurred, {0, 0}, std::sqrt(sg * sg - 1.0 / 3.0) / 2);
      cv::resize(m.irls_small_blurred, blurred, packed.size(), 0, 0, cv::INTER_LINEAR);
    } else {
      cv::GaussianBlur(packed, blurred, {0, 0}, sg);
    }
    for (int y = 0; y < rows; ++y) {
      const float* b = blurred.ptr<float>(y);
      float* ff = sf.ptr<float>(y);
      for (int x = 0; x < cols; ++x) {
        const float den = b[3 * x] + prior;
        ff[2 * x] = b[3 * x + 1] / den;
        ff[2 * x + 1] = b[3 * x + 2] / den;
      }
    }
  }
  cv::Mat g;
  if (ro.validate_flow && ro.evidence_sigma_px > 0) {
    // The smoothed field is kept only as far as it explains the residual where it is applied:
    // the smoothing must not carry a feature's correction onto skin that does not want it.
    g = ExplainedShare(m.h0, h1, sf, ro.evidence_sigma_px / sc, ro.evidence_noise, e0);
    cv::min(g * 2.0, 1.0, g);
    cv::GaussianBlur(g, g, {0, 0}, ro.evidence_sigma_px / sc);
  }
  // Clamped to max_residual_px, in full-resolution px, interleaved; RMS inside the mask (at
  // flow scale).
  const float lim = static_cast<float>(ro.max_residual_px / sc), fsc = static_cast<float>(sc);
  m.flow_small.create(sf.size(), CV_32FC2);
  double sum_sq = 0;
  long n_in = 0;
  for (int y = 0; y < rows; ++y) {
    const float *ff = sf.ptr<float>(y), *tw = m.texture_w.ptr<float>(y);
    const float* gg = g.empty() ? nullptr : g.ptr<float>(y);
    float* o = m.flow_small.ptr<float>(y);
    for (int x = 0; x < cols; ++x) {
      float fx = ff[2 * x], fy = ff[2 * x + 1];
      if (gg) fx *= gg[x], fy *= gg[x];
      const float len = std::sqrt(fx * fx + fy * fy);
      const float k = std::min(1.0f, lim / std::max(len, 1e-6f)) * fsc;
      const float a = fx * k, b = fy * k;
      o[2 * x] = a;
      o[2 * x + 1] = b;
      if (tw[x] > 0) {
        sum_sq += a * a + b * b;
        ++n_in;
      }
    }
  }
  return n_in > 0 ? std::sqrt(sum_sq / n_in) : 0.0;
}


// Resampling of the frame, hand-written for the refined path: cv::remap converts a float map to
// fixed point on every call, which costs as much as the interpolation itself, and the refined
// path resamples twice (the luminance through the RBF map, the colours through the composed
// map) and composes the maps by a third remap. Here the composition and the colour resampling
// are one pass, the frame is read as 4-channel pixels (8-bit BGRx, or float levels), and AVX2
// gathers take eight output pixels at a time where the CPU has them.
//
// The frame is interpolated as cv::remap's INTER_LINEAR does it: the position rounded to
// 1/32 px (INTER_TAB_SIZE; a map that is the identity up to rounding gives the pixels exactly),
// taps outside replicated from the border. The maps are composed in float (cv::remap rounded
// those positions to 1/32 px too).

// Tap positions and weights of one sample (the position clamped first: NaN and far outside
// land beyond the border, where replication gives the same as any other outside position).
struct Taps {
  int x0, x1, y0, y1;
  float ax, ay;
};
inline Taps TabTaps(float x, float y, int w, int h) {
  x = x > -2.0f ? (x < w + 1.0f ? x : w + 1.0f) : -2.0f;
  y = y > -2.0f ? (y < h + 1.0f ? y : h + 1.0f) : -2.0f;
  const int ix = cvRound(x * 32.0f), iy = cvRound(y * 32.0f);
  Taps t;
  t.x0 = std::clamp(ix >> 5, 0, w - 1);
  t.x1 = std::clamp((ix >> 5) + 1, 0, w - 1);
  t.y0 = std::clamp(iy >> 5, 0, h - 1);
  t.y1 = std::clamp((iy >> 5) + 1, 0, h - 1);
  t.ax = (ix & 31) * (1.0f / 32);
  t.ay = (iy & 31) * (1.0f / 32);
  return t;
}

inline float Lerp2(float a, float b, float d, float e, float ax, float ay) {
  const float top = a + ax * (b - a), bot = d + ax * (e - d);
  return top + ay * (bot - top);
}

// B, G, R of a 4-channel frame (CV_8UC4 or CV_32FC4 levels) at (x, y).
template <typename T>
inline void SampleBgr(const cv::Mat& f, float x, float y, float* out) {
  const Taps t = TabTaps(x, y, f.cols, f.rows);
  const T* r0 = f.ptr<T>(t.y0);
  const T* r1 = f.ptr<T>(t.y1);
  for (int c = 0; c < 3; ++c)
    out[c] = Lerp2(r0[4 * t.x0 + c], r0[4 * t.x1 + c], r1[4 * t.x0 + c], r1[4 * t.x1 + c], t.ax, t.ay);
}

template <typename T>
inline float SampleLuma(const cv::Mat& f, float x, float y) {
  const Taps t = TabTaps(x, y, f.cols, f.rows);
  const T *r0 = f.ptr<T>(t.y0), *r1 = f.ptr<T>(t.y1);
  auto l = [](const T* p) { return LumaOf(p[0], p[1], p[2]); };
  return Lerp2(l(r0 + 4 * t.x0), l(r0 + 4 * t.x1), l(r1 + 4 * t.x0), l(r1 + 4 * t.x1), t.ax, t.ay);
}

// map(q) for q in map's own pixels (roi layout), bilinear in float, border replicated.
inline void SampleMap(const cv::Mat& map, float qx, float qy, float* out) {
  const int W = map.cols, H = map.rows;
  qx = std::clamp(qx, 0.0f, static_cast<float>(W - 1));
  qy = std::clamp(qy, 0.0f, static_cast<float>(H - 1));
  const int x0 = static_cast<int>(qx), y0 = static_cast<int>(qy);
  const int x1 = std::min(x0 + 1, W - 1), y1 = std::min(y0 + 1, H - 1);
  const float ax = qx - x0, ay = qy - y0;
  const float *m0 = map.ptr<float>(y0), *m1 = map.ptr<float>(y1);
  for (int c = 0; c < 2; ++c) out[c] = Lerp2(m0[2 * x0 + c], m0[2 * x1 + c], m1[2 * x0 + c], m1[2 * x1 + c], ax, ay);
}

#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#define MIRRORCAP_RATIO_AVX2 __attribute__((target("avx2,fma")))

// Eight (x, y) pairs, interleaved, into an x and a y vector.
MIRRORCAP_RATIO_AVX2 inline void Deinterleave8(const float* p, __m256& x, __m256& y) {
  const __m256 a = _mm256_loadu_ps(p), b = _mm256_loadu_ps(p + 8);
  x = _mm256_castpd_ps(_mm256_permute4x64_pd(_mm256_castps_pd(_mm256_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0))), 0xD8));
  y = _mm256_castpd_ps(_mm256_permute4x64_pd(_mm256_castps_pd(_mm256_shuffle_ps(a, b, _MM_SHUFFLE(3, 1, 3, 1))), 0xD8));
}

MIRRORCAP_RATIO_AVX2 inline __m256 Lerp8(__m256 a, __m256 b, __m256 t) {
  return _mm256_add_ps(a, _mm256_mul_ps(t, _mm256_sub_ps(b, a)));
}

// TabTaps for eight positions: pixel indices (row * pitch + column, pitch in pixels) of the four
// taps and the two weights.
struct Taps8 {
  __m256i i00, i01, i10, i11;
  __m256 ax, ay;
};
MIRRORCAP_RATIO_AVX2 inline Taps8 TabTaps8(__m256 x, __m256 y, int w, int h, int pitch) {
  const __m256 lo = _mm256_set1_ps(-2.0f);
  x = _mm256_min_ps(_mm256_max_ps(x, lo), _mm256_set1_ps(w + 1.0f));  // (max_ps(NaN, lo) = lo)
  y = _mm256_min_ps(_mm256_max_ps(y, lo), _mm256_set1_ps(h + 1.0f));
  const __m256 k32 = _mm256_set1_ps(32.0f), inv32 = _mm256_set1_ps(1.0f / 32);
  const __m256i ix = _mm256_cvtps_epi32(_mm256_mul_ps(x, k32)), iy = _mm256_cvtps_epi32(_mm256_mul_ps(y, k32));
  const __m256i m31 = _mm256_set1_epi32(31), one = _mm256_set1_epi32(1), zero = _mm256_setzero_si256();
  const __m256i wm = _mm256_set1_epi32(w - 1), hm = _mm256_set1_epi32(h - 1);
  const __m256i x0 = _mm256_srai_epi32(ix, 5), y0 = _mm256_srai_epi32(iy, 5);
  const __m256i xa = _mm256_min_epi32(_mm256_max_epi32(x0, zero), wm);
  const __m256i xb = _mm256_min_epi32(_mm256_max_epi32(_mm256_add_epi32(x0, one), zero), wm);
  const __m256i ya = _mm256_min_epi32(_mm256_max_epi32(y0, zero), hm);
  const __m256i yb = _mm256_min_epi32(_mm256_max_epi32(_mm256_add_epi32(y0, one), zero), hm);
  const __m256i p = _mm256_set1_epi32(pitch);
  const __m256i ra = _mm256_mullo_epi32(ya, p), rb = _mm256_mullo_epi32(yb, p);
  Taps8 t;
  t.i00 = _mm256_add_epi32(ra, xa);
  t.i01 = _mm256_add_epi32(ra, xb);
  t.i10 = _mm256_add_epi32(rb, xa);
  t.i11 = _mm256_add_epi32(rb, xb);
  t.ax = _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_and_si256(ix, m31)), inv32);
  t.ay = _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_and_si256(iy, m31)), inv32);
  return t;
}

// B, G, R of the taps of an 8-bit BGRx frame (one 32-bit gather per tap) or a float one.
MIRRORCAP_RATIO_AVX2 inline void Gather3(const uchar* base, __m256i idx, __m256* c) {
  const __m256i v = _mm256_i32gather_epi32(reinterpret_cast<const int*>(base), idx, 4);
  const __m256i ff = _mm256_set1_epi32(0xFF);
  c[0] = _mm256_cvtepi32_ps(_mm256_and_si256(v, ff));
  c[1] = _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(v, 8), ff));
  c[2] = _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(v, 16), ff));
}
MIRRORCAP_RATIO_AVX2 inline void Gather3(const float* base, __m256i idx, __m256* c) {
  const __m256i i4 = _mm256_slli_epi32(idx, 2);
  c[0] = _mm256_i32gather_ps(base, i4, 4);
  c[1] = _mm256_i32gather_ps(base + 1, i4, 4);
  c[2] = _mm256_i32gather_ps(base + 2, i4, 4);
}

MIRRORCAP_RATIO_AVX2 inline __m256 Luma8(const __m256* c) {
  return _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(c[0], _mm256_set1_ps(0.114f)), _mm256_mul_ps(c[1], _mm256_set1_ps(0.587f))),
                       _mm256_mul_ps(c[2], _mm256_set1_ps(0.299f)));
}

template <typename T>
MIRRORCAP_RATIO_AVX2 void WarpLumaAvx2(const cv::Mat& f, const cv::Mat& map, cv::Mat& out) {
  const T* base = f.ptr<T>();
  const int pitch = static_cast<int>(f.step1() / 4);
  for (int y = 0; y < map.rows; ++y) {
    const float* mp = map.ptr<float>(y);
    float* o = out.ptr<float>(y);
    int x = 0;
    for (; x + 8 <= map.cols; x += 8) {
      __m256 X, Y;
      Deinterleave8(mp + 2 * x, X, Y);
      const Taps8 t = TabTaps8(X, Y, f.cols, f.rows, pitch);
      __m256 c[3];
      Gather3(base, t.i00, c);
      const __m256 l00 = Luma8(c);
      Gather3(base, t.i01, c);
      const __m256 l01 = Luma8(c);
      Gather3(base, t.i10, c);
      const __m256 l10 = Luma8(c);
      Gather3(base, t.i11, c);
      const __m256 l11 = Luma8(c);
      _mm256_storeu_ps(o + x, Lerp8(Lerp8(l00, l01, t.ax), Lerp8(l10, l11, t.ax), t.ay));
    }
    for (; x < map.cols; ++x) o[x] = SampleLuma<T>(f, mp[2 * x], mp[2 * x + 1]);
  }
}

// One row of ComposeAndWarp from the upsampled flow `fl` (interleaved, map px).
template <typename T>
MIRRORCAP_RATIO_AVX2 void ComposeRowAvx2(const cv::Mat& f, const cv::Mat& map, int y, const float* fl, float* cm,
                                          float* o) {
  const int W = map.cols, H = map.rows;
  const float* mbase = map.ptr<float>();
  const int mpitch = static_cast<int>(map.step1() / 2);
  const T* base = f.ptr<T>();
  const int pitch = static_cast<int>(f.step1() / 4);
  const __m256 wmax = _mm256_set1_ps(static_cast<float>(W - 1)), hmax = _mm256_set1_ps(static_cast<float>(H - 1));
  const __m256 zero = _mm256_setzero_ps(), yv = _mm256_set1_ps(static_cast<float>(y));
  const __m256i one = _mm256_set1_epi32(1), wm = _mm256_set1_epi32(W - 1), hm = _mm256_set1_epi32(H - 1);
  const __m256i mp = _mm256_set1_epi32(mpitch);
  const __m256 step8 = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256 quarter = _mm256_set1_ps(0.25f), half = _mm256_set1_ps(0.5f);
  const bool taylor = y > 0 && y + 1 < H;
  const float* mrow = map.ptr<float>(y);
  const float* mup = map.ptr<float>(std::max(y - 1, 0));
  const float* mdn = map.ptr<float>(std::min(y + 1, H - 1));
  int x = 0;
  for (; x + 8 <= W; x += 8) {
    __m256 FX, FY;
    Deinterleave8(fl + 2 * x, FX, FY);
    const __m256 qx = _mm256_min_ps(_mm256_max_ps(_mm256_add_ps(_mm256_add_ps(_mm256_set1_ps(static_cast<float>(x)), step8), FX), zero), wmax);
    const __m256 qy = _mm256_min_ps(_mm256_max_ps(_mm256_add_ps(yv, FY), zero), hmax);
    const __m256i x0 = _mm256_cvttps_epi32(qx), y0 = _mm256_cvttps_epi32(qy);
    const __m256i x1 = _mm256_min_epi32(_mm256_add_epi32(x0, one), wm), y1 = _mm256_min_epi32(_mm256_add_epi32(y0, one), hm);
    const __m256 ax = _mm256_sub_ps(qx, _mm256_cvtepi32_ps(x0)), ay = _mm256_sub_ps(qy, _mm256_cvtepi32_ps(y0));
    const __m256i r0 = _mm256_mullo_epi32(y0, mp), r1 = _mm256_mullo_epi32(y1, mp);
    const __m256i i00 = _mm256_slli_epi32(_mm256_add_epi32(r0, x0), 1), i01 = _mm256_slli_epi32(_mm256_add_epi32(r0, x1), 1);
    const __m256i i10 = _mm256_slli_epi32(_mm256_add_epi32(r1, x0), 1), i11 = _mm256_slli_epi32(_mm256_add_epi32(r1, x1), 1);
    __m256 P[2];
    const __m256 f2 = _mm256_add_ps(_mm256_mul_ps(FX, FX), _mm256_mul_ps(FY, FY));
    if (taylor && x > 0 && x + 9 <= W && _mm256_movemask_ps(_mm256_cmp_ps(f2, quarter, _CMP_LT_OQ)) == 0xFF) {
      // Every shift below 0.5 px: map(p) + J(p) f with central differences (within 0.003 px
      // of the bilinear value on the fixtures; cv::remap's 1/32 px positions were 0.02 px).
      __m256 c0, c1, l0, l1, r0v, r1v, u0, u1, d0, d1;
      Deinterleave8(mrow + 2 * x, c0, c1);
      Deinterleave8(mrow + 2 * x - 2, l0, l1);
      Deinterleave8(mrow + 2 * x + 2, r0v, r1v);
      Deinterleave8(mup + 2 * x, u0, u1);
      Deinterleave8(mdn + 2 * x, d0, d1);
      const __m256 hfx = _mm256_mul_ps(half, FX), hfy = _mm256_mul_ps(half, FY);
      P[0] = _mm256_add_ps(c0, _mm256_add_ps(_mm256_mul_ps(_mm256_sub_ps(r0v, l0), hfx), _mm256_mul_ps(_mm256_sub_ps(d0, u0), hfy)));
      P[1] = _mm256_add_ps(c1, _mm256_add_ps(_mm256_mul_ps(_mm256_sub_ps(r1v, l1), hfx), _mm256_mul_ps(_mm256_sub_ps(d1, u1), hfy)));
    } else {
    for (int c = 0; c < 2; ++c) {
      const float* b = mbase + c;
      P[c] = Lerp8(Lerp8(_mm256_i32gather_ps(b, i00, 4), _mm256_i32gather_ps(b, i01, 4), ax),
                   Lerp8(_mm256_i32gather_ps(b, i10, 4), _mm256_i32gather_ps(b, i11, 4), ax), ay);
    }
    }
    const __m256 lo = _mm256_unpacklo_ps(P[0], P[1]), hi = _mm256_unpackhi_ps(P[0], P[1]);
    _mm256_storeu_ps(cm + 2 * x, _mm256_permute2f128_ps(lo, hi, 0x20));
    _mm256_storeu_ps(cm + 2 * x + 8, _mm256_permute2f128_ps(lo, hi, 0x31));
    const Taps8 t = TabTaps8(P[0], P[1], f.cols, f.rows, pitch);
    __m256 c00[3], c01[3], c10[3], c11[3];
    Gather3(base, t.i00, c00);
    Gather3(base, t.i01, c01);
    Gather3(base, t.i10, c10);
    Gather3(base, t.i11, c11);
    alignas(32) float v[3][8];
    for (int c = 0; c < 3; ++c)
      _mm256_store_ps(v[c], Lerp8(Lerp8(c00[c], c01[c], t.ax), Lerp8(c10[c], c11[c], t.ax), t.ay));
    for (int k = 0; k < 8; ++k) {
      o[3 * (x + k)] = v[0][k];
      o[3 * (x + k) + 1] = v[1][k];
      o[3 * (x + k) + 2] = v[2][k];
    }
  }
  for (; x < W; ++x) {
    SampleMap(map, x + fl[2 * x], y + fl[2 * x + 1], cm + 2 * x);
    SampleBgr<T>(f, cm[2 * x], cm[2 * x + 1], o + 3 * x);
  }
}
#endif

template <typename T>
void WarpLumaT(const cv::Mat& f, const cv::Mat& map, cv::Mat& out) {
#ifdef MIRRORCAP_RATIO_AVX2
  if (HasAvx2()) return WarpLumaAvx2<T>(f, map, out);
#endif
  for (int y = 0; y < map.rows; ++y) {
    const float* mp = map.ptr<float>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < map.cols; ++x) o[x] = SampleLuma<T>(f, mp[2 * x], mp[2 * x + 1]);
  }
}

// The luminance of the 4-channel frame `f` resampled through `map` (CV_32FC2, full-image px)
// into `out` (CV_32F, map's size).
void WarpLuma(const cv::Mat& f, const cv::Mat& map, cv::Mat& out) {
  out.create(map.size(), CV_32F);
  if (f.depth() == CV_8U) WarpLumaT<uchar>(f, map, out); else WarpLumaT<float>(f, map, out);
}

// cv::resize INTER_LINEAR's source positions for upsampling n_src samples to n_dst: taps
// i0, i1 and the weight of i1.
void LinearTaps(int n_src, int n_dst, std::vector<int>& i0, std::vector<int>& i1, std::vector<float>& a) {
  i0.resize(n_dst);
  i1.resize(n_dst);
  a.resize(n_dst);
  const double scale = static_cast<double>(n_src) / n_dst;
  for (int d = 0; d < n_dst; ++d) {
    float t = static_cast<float>((d + 0.5) * scale - 0.5);
    int s = cvFloor(t);
    t -= s;
    if (s < 0) t = 0, s = 0;
    if (s >= n_src - 1) t = 0, s = n_src - 1;
    i0[d] = s;
    i1[d] = std::min(s + 1, n_src - 1);
    a[d] = t;
  }
}

template <typename T>
void ComposeAndWarpT(const cv::Mat& flow, const cv::Mat& map, const cv::Mat& f, cv::Mat& composed, cv::Mat& warped) {
  const int W = map.cols, H = map.rows;
  // cv::resize is separable, horizontal first: the flow's rows at the roi's width, then each
  // roi row between two of them.
  cv::Mat wide;
  cv::resize(flow, wide, cv::Size(W, flow.rows), 0, 0, cv::INTER_LINEAR);
  std::vector<int> ry0, ry1;
  std::vector<float> ray;
  LinearTaps(flow.rows, H, ry0, ry1, ray);
  std::vector<float> row(2 * W);
#ifdef MIRRORCAP_RATIO_AVX2
  const bool avx2 = HasAvx2();
#endif
  for (int y = 0; y < H; ++y) {
    // The flow upsampled to this row, as cv::resize would.
    const float *f0 = wide.ptr<float>(ry0[y]), *f1 = wide.ptr<float>(ry1[y]);
    const float ay = ray[y];
    for (int x = 0; x < 2 * W; ++x) row[x] = f0[x] + ay * (f1[x] - f0[x]);
    float* cm = composed.ptr<float>(y);
    float* o = warped.ptr<float>(y);
#ifdef MIRRORCAP_RATIO_AVX2
    if (avx2) {
      ComposeRowAvx2<T>(f, map, y, row.data(), cm, o);
      continue;
    }
#endif
    for (int x = 0; x < W; ++x) {
      SampleMap(map, x + row[2 * x], y + row[2 * x + 1], cm + 2 * x);
      SampleBgr<T>(f, cm[2 * x], cm[2 * x + 1], o + 3 * x);
    }
  }
}

// The residual flow (CV_32FC2 at flow scale, full-resolution px) upsampled as cv::resize
// INTER_LINEAR does, composed with `map` (roi layout, full-image px): composed(p) =
// map(p + flow(p)); and the 4-channel frame `f` resampled there into `warped` (CV_32FC3).
void ComposeAndWarp(const cv::Mat& flow, const cv::Mat& map, const cv::Mat& f, cv::Mat& composed, cv::Mat& warped) {
  composed.create(map.size(), CV_32FC2);
  warped.create(map.size(), CV_32FC3);
  if (f.depth() == CV_8U) ComposeAndWarpT<uchar>(flow, map, f, composed, warped);
  else ComposeAndWarpT<float>(flow, map, f, composed, warped);
}

// RatioExtractor::Process's stages, in order, over the extractor's per-frame buffers.

// The markers both frames have, neutral positions in `from` and this frame's in `to`; the RBF
// system is factorised again only when that set changes. False (out.message says why) if the
// set cannot be fitted.
bool MatchMarkers(RatioExtractor::Impl& m, const MarkerSet& markers, std::vector<cv::Point2d>& to,
                  FrameDetails& out) {
  std::vector<std::string> labels;
  std::vector<cv::Point2d> from;
  for (const auto& [label, p] : markers) {
    auto it = m.neutral_markers.find(label);
    if (it == m.neutral_markers.end() || !std::isfinite(p.x) || !std::isfinite(p.y)) continue;
    labels.push_back(label);
    from.push_back(it->second);
    to.push_back(p);
  }
  out.markers_used = static_cast<int>(labels.size());
  if (labels != m.basis_labels) {
    RbfBasis basis;
    const RbfFitStatus st = basis.Factorize(from, m.rbf, &labels);
    if (!st.ok) {
      out.message = st.message;
      return false;
    }
    m.basis = std::move(basis);
    m.basis_labels = labels;
  }
  return true;
}

// The frame warped onto the neutral over the roi by the RBF through the markers: m.map (roi
// layout, full-image px), m.warped (float levels) and, when `direct8`, m.warped8.
void Warp(RatioExtractor::Impl& m, const cv::Mat& frame_bgr, const std::vector<cv::Point2d>& to,
          unsigned keep, bool direct8) {
  const cv::Rect roi = m.roi;
  const RbfWarp2D warp = RbfWarp2D::Fit(m.basis, to);
  cv::Mat& map = m.map;
  warp.EvalMap(roi, map);  // roi layout, full-image px

  // The frame's dots land exactly on the neutral's (the RBF interpolates the markers), so the
  // warped frame is filled with the neutral's disc stencil: no per-frame disc work.
  const RefineOptions& ro = m.options.refine;
  cv::Mat& frame = m.frame_f;
  cv::Mat& warped = m.warped;
  if (direct8) {
    cv::remap(frame_bgr, m.warped8, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    if ((keep & kKeepWarp) || (ro.confidence && ro.measured_uncertainty)) m.warped8.convertTo(warped, CV_32F);
  } else {
    if (ro.mode == RefineMode::kFlow) {
      // The flow needs only the luminance of the RBF-warped frame (resampling and fill are
      // linear: the luminance of the warped colours, up to rounding); the colours are
      // resampled once, through the refined map (Refine). An 8-bit frame is sampled as it is.
      if (frame_bgr.type() == CV_8UC3) {
        cv::cvtColor(frame_bgr, m.frame_src, cv::COLOR_BGR2BGRA);
      } else {
        ToFloatLevels(frame_bgr, frame);
        cv::cvtColor(frame, m.frame_src, cv::COLOR_BGR2BGRA);
      }
      WarpLuma(m.frame_src, map, m.warped_luma);
      ApplyFill(m.holes, m.warped_luma);
      return;
    }
    ToFloatLevels(frame_bgr, frame);
    cv::remap(frame, warped, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  }
  // (Without the flow the discs are only filled in the ratio: its taps lie outside them.)
  // (Whenever anything reads the warped frame, so the keep bits change no result.)
  if (ro.mode == RefineMode::kFlow || (keep & kKeepWarp) || (ro.confidence && ro.measured_uncertainty)) {
    ApplyFill(m.holes, warped);
  }
}

// The flow refinement: the residual flow left after the RBF warp, composed into m.map, and the
// frame warped (once) through the composed map.
void Refine(RatioExtractor::Impl& m, FrameDetails& out) {
  cv::Mat& warped = m.warped;
  out.refine_rms_px = SmoothResidualFlow(m, m.warped_luma);
  // Compose: neutral p -> warped image at p + flow -> frame at map(p + flow), and the frame
  // resampled there, in one pass.
  ComposeAndWarp(m.flow_small, m.map, m.frame_src, m.composed, warped);
  std::swap(m.map, m.composed);
  ApplyFill(m.holes, warped);
}

// Division, guarded against dark pixels: (F_i + g) / (F_0 + g) - 1 with g = 1 level keeps
// dark channels finite and biases a mid-grey ratio by < 0.2 %. The deviation from 1 is what
// is filled and smoothed, so equal pixels give exactly 1 whatever the filters' rounding.
// Into m.dev (CV_32FC4: B, G, R, luminance), from m.warped8 when `direct8`, else m.warped.
void Ratio(RatioExtractor::Impl& m, bool direct8) {
  const cv::Rect roi = m.roi;
  const cv::Mat& warped = m.warped;
  const float g = 1.0f, hi = static_cast<float>(m.options.ratio.max_ratio) - 1.0f;
  cv::Mat& dev = m.dev;
  dev.create(roi.size(), CV_32FC4);
  for (int y = 0; y < roi.height && direct8; ++y) {
    const uchar* w = m.warped8.ptr<uchar>(y);
    const float* d = m.den_roi.ptr<float>(y);
    float* o = dev.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x) {
      const float b = w[3 * x], gr = w[3 * x + 1], r = w[3 * x + 2];
#if defined(__SSE2__)
      const __m128 num = _mm_add_ps(_mm_set_ps(LumaOf(b, gr, r), r, gr, b), _mm_set1_ps(g));
      _mm_storeu_ps(o + 4 * x, _mm_min_ps(_mm_sub_ps(_mm_div_ps(num, _mm_loadu_ps(d + 4 * x)), _mm_set1_ps(1.0f)),
                                          _mm_set1_ps(hi)));
#else
      const float l = LumaOf(b, gr, r);
      o[4 * x] = std::min((b + g) / d[4 * x] - 1.0f, hi);
      o[4 * x + 1] = std::min((gr + g) / d[4 * x + 1] - 1.0f, hi);
      o[4 * x + 2] = std::min((r + g) / d[4 * x + 2] - 1.0f, hi);
      o[4 * x + 3] = std::min((l + g) / d[4 * x + 3] - 1.0f, hi);
#endif
    }
  }
  // The measured confidence's log ratio starts from the same luminance: kept on the way
  // (m.log_ratio, max(L, 1)), so Confidence does not read the warped frame again.
  const RefineOptions& ro = m.options.refine;
  m.luma_kept = !direct8 && ro.confidence && ro.measured_uncertainty;
  if (m.luma_kept) m.log_ratio.create(roi.size(), CV_32F);
  for (int y = 0; y < roi.height && !direct8; ++y) {
    const float* w = warped.ptr<float>(y);
    const float* d = m.den_roi.ptr<float>(y);
    float* o = dev.ptr<float>(y);
    float* lk = m.luma_kept ? m.log_ratio.ptr<float>(y) : nullptr;
    int x = 0;
#if defined(__SSE2__)
    // One pixel's four quotients (B, G, R, luminance) in one vector division.
    const __m128 vg = _mm_set1_ps(g), vone = _mm_set1_ps(1.0f), vhi = _mm_set1_ps(hi);
    for (; x < roi.width; ++x) {
      const float b = w[3 * x], gr = w[3 * x + 1], r = w[3 * x + 2];
      const float l = LumaOf(b, gr, r);
      if (lk) lk[x] = std::max(l, 1.0f);
      const __m128 num = _mm_add_ps(_mm_set_ps(l, r, gr, b), vg);
      _mm_storeu_ps(o + 4 * x, _mm_min_ps(_mm_sub_ps(_mm_div_ps(num, _mm_loadu_ps(d + 4 * x)), vone), vhi));
    }
#endif
    for (; x < roi.width; ++x) {
      const float b = w[3 * x], gr = w[3 * x + 1], r = w[3 * x + 2];
      const float l = LumaOf(b, gr, r);
      if (lk) lk[x] = std::max(l, 1.0f);
      o[4 * x] = std::min((b + g) / d[4 * x] - 1.0f, hi);
      o[4 * x + 1] = std::min((gr + g) / d[4 * x + 1] - 1.0f, hi);
      o[4 * x + 2] = std::min((r + g) / d[4 * x + 2] - 1.0f, hi);
      o[4 * x + 3] = std::min((l + g) / d[4 * x + 3] - 1.0f, hi);
    }
  }
}

// Confidence: the neutral-only gradient risk (precomputed), times pixels that land inside
// the front view and where the warp neither folds nor compresses/stretches by > 4x.
// *any_dropped: whether a pixel inside the mask (and outside the discs) lost trust.
cv::Mat Confidence(RatioExtractor::Impl& m, bool* any_dropped) {
  const RefineOptions& ro = m.options.refine;
  const cv::Rect roi = m.roi;
  const cv::Mat& map = m.map;
  const cv::Mat& warped = m.warped;
  cv::Mat conf;
  if (ro.confidence) {
    if (ro.measured_uncertainty) {
      // The misregistration left after the warp, estimated per pixel: the local residual of
      // the log ratio's detail r (the log ratio minus its low-pass, so shading changes do not
      // count) against what the neutral's edges would make of a shift d, r ~ grad ln F_0 . d:
      // |d| ~ sqrt(G * r^2 / (G * |grad ln F_0|^2 + floor^2)). The false ratio a pixel risks is
      // then |grad ln F_0| |d|: high only on an edge whose neighbourhood shows a residual, so
      // well registered features are kept (a wrinkle on bare skin has no edge to blame).
      cv::Mat& lr = m.log_ratio;
      if (!m.luma_kept) {
        lr.create(roi.size(), CV_32F);
        for (int y = 0; y < roi.height; ++y) {
          const float* w = warped.ptr<float>(y);
          float* o = lr.ptr<float>(y);
          for (int x = 0; x < roi.width; ++x) o[x] = std::max(LumaOf(w[3 * x], w[3 * x + 1], w[3 * x + 2]), 1.0f);
        }
      }
      cv::log(lr, lr);
      lr -= m.log_luma0;
      cv::Mat low, e;
      cv::GaussianBlur(lr, low, {0, 0}, ro.residual_highpass_px);
      lr -= low;
      m.conf.create(roi.size(), CV_32F);
      if (ro.shift_projection) {
        // d = (G * g g^T + floor^2)^-1 G * (g r): the shift that explains the residual through
        // the neutral's gradients; the false ratio risked is |grad ln F_0| |d|.
        // (g_x r, g_y r) as one 2-channel image, one Gaussian.
        cv::Mat& gr = m.lk_gr;
        gr.create(roi.size(), CV_32FC2);
        for (int y = 0; y < roi.height; ++y) {
          const float *gx = m.lk_gx.ptr<float>(y), *gy = m.lk_gy.ptr<float>(y), *r = lr.ptr<float>(y);
          float* o = gr.ptr<float>(y);
          for (int x = 0; x < roi.width; ++x) {
            o[2 * x] = gx[x] * r[x];
            o[2 * x + 1] = gy[x] * r[x];
          }
        }
        cv::GaussianBlur(gr, m.lk_grb, {0, 0}, ro.residual_sigma_px);
        const float inv = static_cast<float>(1.0 / ro.max_false_ratio);
        for (int y = 0; y < roi.height; ++y) {
          const float* pb = m.lk_grb.ptr<float>(y);
          const float *ixx = m.lk_ixx.ptr<float>(y), *ixy = m.lk_ixy.ptr<float>(y), *iyy = m.lk_iyy.ptr<float>(y);
          const float* rk = m.risk.ptr<float>(y);
          const float* cb = m.conf_base.ptr<float>(y);
          float* c = m.conf.ptr<float>(y);
          for (int x = 0; x < roi.width; ++x) {
            const float bx = pb[2 * x], by = pb[2 * x + 1];
            const float dx = ixx[x] * bx + ixy[x] * by, dy = ixy[x] * bx + iyy[x] * by;
            const float fr = rk[x] * std::sqrt(dx * dx + dy * dy);
            c[x] = cb[x] * std::clamp(2.0f - fr * inv, 0.0f, 1.0f);
          }
        }
      } else {
      cv::GaussianBlur(lr.mul(lr), e, {0, 0}, ro.residual_sigma_px);
      const float inv = static_cast<float>(1.0 / ro.max_false_ratio);
      for (int y = 0; y < roi.height; ++y) {
        const float* ee = e.ptr<float>(y);
        const float* rk = m.risk.ptr<float>(y);
        const float* re = m.risk_energy.ptr<float>(y);
        const float* cb = m.conf_base.ptr<float>(y);
        const float* ne = m.noise_energy.ptr<float>(y);
        float* c = m.conf.ptr<float>(y);
        for (int x = 0; x < roi.width; ++x) {
          const float fr = rk[x] * std::sqrt(std::max(ee[x] - ne[x], 0.0f) / re[x]);
          c[x] = cb[x] * std::clamp(2.0f - fr * inv, 0.0f, 1.0f);
        }
      }
      }
    } else {
      m.conf_base.copyTo(m.conf);
    }
    conf = m.conf;
    // (And whether a pixel inside the mask and outside the discs lost trust, in the same pass.)
    const int W = roi.width, H = roi.height;
    bool dropped = false;
    int trusted = 0;  // (mask pixels with confidence >= 0.5, for Summarise)
    std::vector<float> det_row(W);
    for (int y = 0; y < H; ++y) {
      const float* mp = map.ptr<float>(y);
      const float* mu = map.ptr<float>(std::max(y - 1, 0));
      const float* md = map.ptr<float>(std::min(y + 1, H - 1));
      const float sy = (y > 0 && y < H - 1) ? 0.5f : 1.0f;
      float* dr = det_row.data();
      auto det_at = [&](int x) {
        const int xl = x > 0 ? x - 1 : 0, xr = x + 1 < W ? x + 1 : W - 1;
        const float sx = (xr - xl == 2) ? 0.5f : 1.0f;
        const float jxx = (mp[2 * xr] - mp[2 * xl]) * sx, jyx = (mp[2 * xr + 1] - mp[2 * xl + 1]) * sx;
        const float jxy = (md[2 * x] - mu[2 * x]) * sy, jyy = (md[2 * x + 1] - mu[2 * x + 1]) * sy;
        return jxx * jyy - jxy * jyx;
      };
      dr[0] = det_at(0);
      for (int x = 1; x + 1 < W; ++x) {  // (the interior without tests: vectorised)
        const float jxx = (mp[2 * x + 2] - mp[2 * x - 2]) * 0.5f, jyx = (mp[2 * x + 3] - mp[2 * x - 1]) * 0.5f;
        const float jxy = (md[2 * x] - mu[2 * x]) * sy, jyy = (md[2 * x + 1] - mu[2 * x + 1]) * sy;
        dr[x] = jxx * jyy - jxy * jyx;
      }
      dr[W - 1] = det_at(W - 1);
      float* c = conf.ptr<float>(y);
      const uchar* mk = m.mask_roi.ptr<uchar>(y);
      const uchar* ho = m.holes_roi.ptr<uchar>(y);
      for (int x = 0; x < W; ++x) {
        if (c[x] > 0) {
          const int u = cvRound(mp[2 * x]), v = cvRound(mp[2 * x + 1]);
          const bool inview = u >= 0 && v >= 0 && u < m.size.width && v < m.size.height &&
                              (m.view_full || m.view_mask.at<uchar>(v, u) != 0);
          if (!inview || dr[x] < 0.25f || dr[x] > 4.0f) c[x] = 0;
        }
        dropped |= c[x] < 1.0f && mk[x] && !ho[x];
        trusted += c[x] >= 0.5f && mk[x];
      }
    }
    *any_dropped = dropped;
    m.trusted_count = trusted;
  } else {
    conf = m.conf_base;
  }
  return conf;
}

// Untrusted pixels are refilled from trusted neighbours (normalised convolution); then the
// neutral marker discs, which carry no measurement, from their rims; then the optional
// smoothing. Returns the deviation to write: m.dev, or m.dev_s when smoothed.
const cv::Mat* Fill(RatioExtractor::Impl& m, const cv::Mat& conf, bool any_dropped) {
  const RefineOptions& ro = m.options.refine;
  const cv::Rect roi = m.roi;
  cv::Mat& dev = m.dev;
  if (any_dropped) {
    cv::Mat fw = conf.clone();
    fw.setTo(0, m.holes_roi);
    const cv::Mat filled = WeightedSmooth(dev, fw, ro.fill_sigma_px, 2);
    for (int y = 0; y < roi.height; ++y) {
      float* o = dev.ptr<float>(y);
      const float* f = filled.ptr<float>(y);
      const float* w = fw.ptr<float>(y);
      for (int x = 0; x < roi.width; ++x) {
        if (w[x] >= 1.0f) continue;
        for (int c = 0; c < 4; ++c) o[4 * x + c] = f[4 * x + c] + w[x] * (o[4 * x + c] - f[4 * x + c]);
      }
    }
  }
  // The discs: the luminance from the tight rim (its detail is the wrinkles'), the colour's
  // chroma from past the guard band (its detail near a dot is the dot's edge).
  ApplyFillChannel(m.holes, m.holes_luma_w, dev, 3);
  ApplyChromaFill(m.chroma_holes, dev);
  const cv::Mat* final_dev = &dev;
  if (m.options.ratio.smooth_sigma_px > 0) {
    cv::GaussianBlur(dev, m.dev_s, {0, 0}, m.options.ratio.smooth_sigma_px);
    final_dev = &m.dev_s;
  }
  if (m.options.ratio.denoise_sigma_px > 0) {
    // Lee's filter: out = mean + k (d - mean), k = max(0, 1 - noise var / local var), the
    // statistics of the luminance deviation over the window, applied to all four channels.
    const cv::Mat& d = *final_dev;
    const double s = m.options.ratio.denoise_sigma_px;
    cv::Mat mean4, l, l2;
    cv::GaussianBlur(d, mean4, {0, 0}, s);
    cv::extractChannel(d, l, 3);
    cv::GaussianBlur(l.mul(l), l2, {0, 0}, s);
    cv::Mat& out = final_dev == &m.dev_s ? m.dev : m.dev_s;
    out.create(d.size(), CV_32FC4);
    for (int y = 0; y < roi.height; ++y) {
      const float* dp = d.ptr<float>(y);
      const float* mp = mean4.ptr<float>(y);
      const float* e2 = l2.ptr<float>(y);
      const float* nv = m.dev_noise_var.ptr<float>(y);
      float* o = out.ptr<float>(y);
      for (int x = 0; x < roi.width; ++x) {
        const float mu = mp[4 * x + 3], var = std::max(e2[x] - mu * mu, 1e-12f);
        const float k = std::max(0.0f, 1.0f - nv[x] / var);
        for (int c = 0; c < 4; ++c) o[4 * x + c] = mp[4 * x + c] + k * (dp[4 * x + c] - mp[4 * x + c]);
      }
    }
    final_dev = &out;
  }
  return final_dev;
}

// Full-image outputs: 1 outside the mask.
// Every pixel is written once (no separate fill pass over the whole image).
void WriteRatio(const RatioExtractor::Impl& m, const cv::Mat* final_dev, FrameDetails& out) {
  const cv::Rect roi = m.roi;
  out.ratio.create(m.size, CV_32FC3);
  out.ratio_luma.create(m.size, CV_32F);
  for (int y = 0; y < m.size.height; ++y) {
    float* r3 = out.ratio.ptr<float>(y);
    float* rl = out.ratio_luma.ptr<float>(y);
    if (y < roi.y || y >= roi.y + roi.height) {
      std::fill(r3, r3 + 3 * m.size.width, 1.0f);
      std::fill(rl, rl + m.size.width, 1.0f);
      continue;
    }
    std::fill(r3, r3 + 3 * roi.x, 1.0f);
    std::fill(rl, rl + roi.x, 1.0f);
    std::fill(r3 + 3 * (roi.x + roi.width), r3 + 3 * m.size.width, 1.0f);
    std::fill(rl + roi.x + roi.width, rl + m.size.width, 1.0f);
    const float* d = final_dev->ptr<float>(y - roi.y);
    const uchar* mk = m.mask_roi.ptr<uchar>(y - roi.y);
    r3 += 3 * roi.x;
    rl += roi.x;
    int x = 0;
#if defined(__SSE2__)
    // Four pixels at a time: 1 + (mask ? deviation : 0), the (B, G, R, L) vectors split into
    // 12 interleaved B, G, R floats and 4 luminances.
    const __m128 one = _mm_set1_ps(1.0f);
    for (; x + 4 <= roi.width; x += 4) {
      auto px = [&](int k) {
        const __m128 keep = _mm_castsi128_ps(_mm_set1_epi32(mk[x + k] ? -1 : 0));
        return _mm_add_ps(one, _mm_and_ps(_mm_loadu_ps(d + 4 * (x + k)), keep));
      };
      const __m128 p0 = px(0), p1 = px(1), p2 = px(2), p3 = px(3);
      const __m128 a = _mm_shuffle_ps(p0, p1, _MM_SHUFFLE(0, 0, 2, 2));    // r0 r0 b1 b1
      const __m128 v0 = _mm_shuffle_ps(p0, a, _MM_SHUFFLE(2, 0, 1, 0));    // b0 g0 r0 b1
      const __m128 v1 = _mm_shuffle_ps(p1, p2, _MM_SHUFFLE(1, 0, 2, 1));   // g1 r1 b2 g2
      const __m128 c = _mm_shuffle_ps(p2, p3, _MM_SHUFFLE(0, 0, 2, 2));    // r2 r2 b3 b3
      const __m128 v2 = _mm_shuffle_ps(c, p3, _MM_SHUFFLE(2, 1, 2, 0));    // r2 b3 g3 r3
      const __m128 lum = _mm_movehl_ps(_mm_unpackhi_ps(p2, p3), _mm_unpackhi_ps(p0, p1));  // l0..l3
      _mm_storeu_ps(r3 + 3 * x, v0);
      _mm_storeu_ps(r3 + 3 * x + 4, v1);
      _mm_storeu_ps(r3 + 3 * x + 8, v2);
      _mm_storeu_ps(rl + x, lum);
    }
#endif
    for (; x < roi.width; ++x) {
      const float in = mk[x] ? 1.0f : 0.0f;
      r3[3 * x] = 1.0f + in * d[4 * x];
      r3[3 * x + 1] = 1.0f + in * d[4 * x + 1];
      r3[3 * x + 2] = 1.0f + in * d[4 * x + 2];
      rl[x] = 1.0f + in * d[4 * x + 3];
    }
  }
}

// What the caller asked to keep (confidence, warp), and the share of the mask left untrusted.
void Summarise(const RatioExtractor::Impl& m, const cv::Mat& conf, unsigned keep, FrameDetails& out) {
  const cv::Rect roi = m.roi;
  if (keep & kKeepConfidence) {
    out.confidence = cv::Mat::zeros(m.size, CV_32F);
    conf.copyTo(out.confidence(roi));
  }
  const int in_mask = m.mask_count;
  const int trusted = m.trusted_count >= 0 ? m.trusted_count : cv::countNonZero((conf >= 0.5f) & m.mask_roi);
  out.dropped_fraction = in_mask > 0 ? 1.0 - trusted / static_cast<double>(in_mask) : 0.0;
  out.roi = roi;
  if (keep & kKeepWarp) {
    out.warp_map = m.map.clone();
    out.warped = m.warped.clone();
  }
}

}  // namespace

FrameDetails RatioExtractor::Process(const cv::Mat& frame_bgr, const MarkerSet& markers, unsigned keep) {
  Impl& m = *impl_;
  FrameDetails out;
  if (frame_bgr.size() != m.size) {
    out.message = "frame size differs from the neutral frame";
    return out;
  }
  // Stage timings (FrameDetails::stage_ms): this thread's CPU time, so a loaded machine does
  // not inflate them (OpenCV's own threads are not counted: bench with setNumThreads(1)).
  auto cpu_ms = [] {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
  };
  double t = cpu_ms();
  auto lap = [&t, &cpu_ms](double& ms) {
    const double now = cpu_ms();
    ms = now - t;
    t = now;
  };
  std::vector<cv::Point2d> to;
  const bool matched = MatchMarkers(m, markers, to, out);
  lap(out.stage_ms.match);
  if (!matched) return out;
  const RefineOptions& ro = m.options.refine;
  // The plain warp of an 8-bit frame is resampled in 8 bits (OpenCV interpolates in fixed
  // point with 1/32 px weights either way; the result is rounded to the frame's own levels)
  // and divided from there: no float copy of the frame. Everything else works in float.
  // (The same resampling whatever `keep` asks for, so the keep bits change no result.)
  const bool direct8 = frame_bgr.type() == CV_8UC3 && ro.mode == RefineMode::kNone;
  Warp(m, frame_bgr, to, keep, direct8);
  lap(out.stage_ms.warp);
  if (ro.mode == RefineMode::kFlow) Refine(m, out);
  lap(out.stage_ms.refine);
  Ratio(m, direct8);
  lap(out.stage_ms.ratio);
  bool any_dropped = false;
  m.trusted_count = -1;
  const cv::Mat conf = Confidence(m, &any_dropped);
  lap(out.stage_ms.confidence);
  const cv::Mat* final_dev = Fill(m, conf, any_dropped);
  lap(out.stage_ms.fill);
  WriteRatio(m, final_dev, out);
  lap(out.stage_ms.write);
  Summarise(m, conf, keep, out);
  lap(out.stage_ms.summarise);
  out.ok = true;
  out.message = "ok";
  return out;
}

}  // namespace mirrorcap
