#include "mirrorcap/tracking/detector.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <cstdio>
#include <cstdlib>

#include <opencv2/imgproc.hpp>

#include "mirrorcap/common/errors.h"

namespace mirrorcap {

namespace {
// BT.601 luma weights in B G R order: a 4:2:0 copy keeps luma at full resolution while its
// chroma is halved (and smeared by the codec), so on such frames centres come from luma.
const cv::Vec3d kLumaBgr(0.114, 0.587, 0.299);
// Reduced-chroma path: a blob's core-minus-ring colour must hold this share of the take's
// axis and lie within this (squared cosine) of its direction.
constexpr double kMinBlobContrast = 0.35;
constexpr double kMinBlobCos2 = 0.8;
// ChromaFineShare below this: the frame's chroma went through 4:2:0 subsampling.
constexpr double kSubsampledFineShare = 0.5;

cv::Vec3d MedianVec(std::vector<cv::Vec3d> v) {
  cv::Vec3d m;
  for (int c = 0; c < 3; ++c) {
    std::vector<double> x;
    for (const cv::Vec3d& a : v) x.push_back(a[c]);
    std::nth_element(x.begin(), x.begin() + x.size() / 2, x.end());
    m[c] = x[x.size() / 2];
  }
  return m;
}

// 8-bit BGR of a hue (deg), saturation and value (percent).
cv::Vec3d HsvToBgr(double h, double s, double v) {
  const double c = v / 100 * s / 100 * 255, hp = std::fmod(h, 360.0) / 60;
  const double x = c * (1 - std::abs(std::fmod(hp, 2.0) - 1)), m = v / 100 * 255 - c;
  double r = 0, g = 0, b = 0;
  if (hp < 1) r = c, g = x;
  else if (hp < 2) r = x, g = c;
  else if (hp < 3) g = c, b = x;
  else if (hp < 4) g = x, b = c;
  else if (hp < 5) r = x, b = c;
  else r = c, b = x;
  return {b + m, g + m, r + m};
}

// Share of the chroma's fine detail around the dots that a 4:2:0 round trip (2x2 area mean,
// bilinear back) removes: Sum |C - S(C)|^2 / Sum |C - G(C)|^2 over Cr and Cb, G a Gaussian of
// 1.5 px. A lossless frame keeps sharp chroma edges (and white chroma noise) at the dots, which
// the round trip removes (about 0.3 and more); a decoded 4:2:0 file has none left to remove.
// Windows are aligned to the 2x2 grid the codecs subsample on.
double ChromaFineShare(const cv::Mat& frame, const std::vector<cv::Point2d>& centres, int half_px) {
  double removed = 0, detail = 0;
  const cv::Rect image(0, 0, frame.cols & ~1, frame.rows & ~1);
  const int h = (half_px + 3) & ~1;
  for (const cv::Point2d& c : centres) {
    const int x0 = (cvFloor(c.x) - h) & ~1, y0 = (cvFloor(c.y) - h) & ~1;
    const cv::Rect win = cv::Rect(x0, y0, 2 * h + 2, 2 * h + 2) & image;
    if (win.width < 8 || win.height < 8 || (win.width & 1) || (win.height & 1) ||
        (win.x & 1) || (win.y & 1))
      continue;
    cv::Mat ycc, f;
    cv::cvtColor(frame(win), ycc, cv::COLOR_BGR2YCrCb);
    ycc.convertTo(f, CV_32F);
    cv::Mat half, back, blur;
    cv::resize(f, half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    cv::resize(half, back, f.size(), 0, 0, cv::INTER_LINEAR);
    cv::GaussianBlur(f, blur, cv::Size(), 1.5);
    for (int y = 2; y < f.rows - 2; ++y) {
      const cv::Vec3f* fr = f.ptr<cv::Vec3f>(y);
      const cv::Vec3f* br = back.ptr<cv::Vec3f>(y);
      const cv::Vec3f* gr = blur.ptr<cv::Vec3f>(y);
      for (int x = 2; x < f.cols - 2; ++x)
        for (int k = 1; k < 3; ++k) {
          removed += double(fr[x][k] - br[x][k]) * (fr[x][k] - br[x][k]);
          detail += double(fr[x][k] - gr[x][k]) * (fr[x][k] - gr[x][k]);
        }
    }
  }
  return detail > 0 ? removed / detail : 1.0;
}
}  // namespace


MarkerDetector::MarkerDetector(const ViewLayout& layout, const DetectorOptions& options)
    : layout_(layout), options_(options) {
  std::string why;
  Require(options_.Check(&why), "detector options", why);
  Require(ValidateLayout(layout_, &why), "layout", why);
  step_ = options_.scan_step_px == 0 ? 1 : options_.scan_step_px;
  auto_step_ = options_.scan_step_px == 0;
  lut_.assign(64 * 64 * 64, 0);
  for (int b = 0; b < 64; ++b)
    for (int g = 0; g < 64; ++g)
      for (int r = 0; r < 64; ++r) {
        const cv::Vec3b p(static_cast<uchar>(b * 4 + 2), static_cast<uchar>(g * 4 + 2),
                          static_cast<uchar>(r * 4 + 2));
        lut_[(b << 12) | (g << 6) | r] = options_.color.ContainsBgr(p) ? 1 : 0;
      }
  const cv::Rect image(0, 0, layout_.image_size.width, layout_.image_size.height);
  for (int v = 0; v < static_cast<int>(layout_.views.size()); ++v) {
    ViewData d;
    cv::Mat full = ViewMask(layout_, v);
    std::vector<cv::Point> pts;
    cv::findNonZero(full, pts);
    d.roi = cv::boundingRect(pts) & image;
    d.mask = full(d.roi).clone();
    // Pixels near the polygon edge (or the image edge) do not count as "inner".
    cv::Mat padded;
    cv::copyMakeBorder(full, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    const int k = 2 * (options_.border_margin_px + 1) + 1;
    cv::erode(padded, padded, cv::getStructuringElement(cv::MORPH_RECT, {k, k}));
    d.inner = padded(cv::Rect(d.roi.x + 1, d.roi.y + 1, d.roi.width, d.roi.height)).clone();
    views_.push_back(std::move(d));
  }
  view_contrast_.assign(views_.size(), 0.3);
}

std::vector<std::vector<Detection>> MarkerDetector::Detect(const cv::Mat& frame) {
  Require(frame.type() == CV_8UC3, "frame", "marker detection needs 8-bit BGR frames");
  Require(frame.size() == layout_.image_size, "frame",
          "size does not match the layout's image_size");
  const size_t nv = views_.size();
  std::vector<std::vector<Detection>> out(nv);
  if (settled_ && !reduced_) {
    for (size_t v = 0; v < nv; ++v) out[v] = DetectViewHsv(frame, static_cast<int>(v), nullptr);
  } else if (settled_) {
    for (size_t v = 0; v < nv; ++v)
      out[v] = DetectViewReduced(frame, static_cast<int>(v), nullptr, &view_contrast_[v]);
  } else {
    // First frame: the HSV gate's dots give the take's marker-minus-skin axis and dot size;
    // the contrast score then looks again. If the chroma around the dots has no fine detail
    // left (a decoded 4:2:0 file: small dots washed out), the score stays in use.
    std::vector<cv::Vec3d> axes;
    std::vector<double> majors;
    for (size_t v = 0; v < nv; ++v) {
      out[v] = DetectViewHsv(frame, static_cast<int>(v), &axes);
      for (const Detection& d : out[v]) majors.push_back(d.major_px);
    }
    if (axes.size() >= 3) {
      axis_ = MedianVec(axes);
      // The take's contrast is known now: the first frame is looked at again with the gate.
      if (options_.min_marker_contrast > 0) {
        axis2_ = std::max(1.0, axis_.dot(axis_));
        hsv_gate_ = true;
        for (size_t v = 0; v < nv; ++v) out[v] = DetectViewHsv(frame, static_cast<int>(v), nullptr);
      }
    } else {
      // Too few dots pass the gate: the range's own colour against the views' median colour.
      std::vector<cv::Vec3d> px;
      for (size_t v = 0; v < nv; ++v) {
        const ViewData& vd = views_[v];
        for (int y = 0; y < vd.roi.height; y += 7)
          for (int x = 0; x < vd.roi.width; x += 7)
            if (vd.mask.at<uchar>(y, x)) {
              const cv::Vec3b p = frame.at<cv::Vec3b>(vd.roi.y + y, vd.roi.x + x);
              px.emplace_back(p[0], p[1], p[2]);
            }
      }
      const HsvRange& c = options_.color;
      const cv::Vec3d marker = HsvToBgr(c.HueCenterDeg(), (c.s_lo_pct + c.s_hi_pct) / 2,
                                        std::max(50.0, c.v_lo_pct));
      axis_ = marker - (px.empty() ? cv::Vec3d(0, 0, 0) : MedianVec(px));
    }
    axis2_ = std::max(1.0, axis_.dot(axis_));
    if (!majors.empty()) {
      std::nth_element(majors.begin(), majors.begin() + majors.size() / 2, majors.end());
      // Three dot diameters at full resolution: the dot moves the mean by under a tenth.
      const int k = static_cast<int>(std::lround(3 * majors[majors.size() / 2]));
      box_half_px_ = std::clamp(k | 1, 5, 31);
    }
    // The decision counts every blob the score finds (the blob gate below needs the axis).
    blob_gate_ = false;
    size_t n_hsv = 0, n_score = 0;
    std::vector<std::vector<Detection>> scored(nv);
    std::vector<cv::Vec3d> score_axes;
    for (size_t v = 0; v < nv; ++v) {
      scored[v] = DetectViewReduced(frame, static_cast<int>(v), &score_axes, &view_contrast_[v]);
      n_hsv += out[v].size();
      n_score += scored[v].size();
    }
    {
      std::vector<cv::Point2d> centres;
      for (size_t v = 0; v < nv; ++v) {
        for (const Detection& d : out[v]) centres.emplace_back(d.u_px, d.v_px);
        for (const Detection& d : scored[v]) centres.emplace_back(d.u_px, d.v_px);
      }
      chroma_fine_share_ = ChromaFineShare(frame, centres, box_half_px_);
    }
    if (n_hsv + n_score >= 3) {
      settled_ = true;
      // The chroma alone decides (a decoded 4:2:0 file: the sweep's H.264 and MJPEG copies
      // 0.40-0.45, its lossless takes 0.58-0.72); whether the gate misses dots does not (on
      // lossless red takes the score also finds lips and ruddy skin).
      reduced_ = chroma_fine_share_ < kSubsampledFineShare && n_score >= 3;
      if (reduced_) {
        // The washed-out dots' own colour is the axis the score should look along.
        if (score_axes.size() >= 3) {
          axis_ = MedianVec(score_axes);
          axis2_ = std::max(1.0, axis_.dot(axis_));
        }
        blob_gate_ = true;
        for (size_t v = 0; v < nv; ++v)
          scored[v] = DetectViewReduced(frame, static_cast<int>(v), nullptr, &view_contrast_[v]);
        out = std::move(scored);
      }
    }
    blob_gate_ = true;
    if (std::getenv("MIRRORCAP_DETECT_DIAG"))
      std::fprintf(stderr,
                   "[ detect  ] first frame: HSV gate %zu dots, contrast score %zu, "
                   "reduced chroma %d, axis %.0f %.0f %.0f, box %d px, chroma fine share %.3f\n",
                   n_hsv, n_score, reduced_ ? 1 : 0, axis_[0], axis_[1], axis_[2],
                   box_half_px_, chroma_fine_share_);
  }
  if (auto_step_) {
    // Settle the stride once: every other pixel finds a dot whose core has >= 20 px.
    double smallest = 1e9;
    size_t n = 0;
    for (const auto& view : out)
      for (const Detection& d : view) {
        smallest = std::min(smallest, d.core_area_px);
        ++n;
      }
    step_ = (n > 0 && smallest >= 20) ? 2 : 1;
    auto_step_ = false;
  }
  return out;
}

std::vector<Detection> MarkerDetector::DetectView(const cv::Mat& frame, int view) {
  Require(frame.type() == CV_8UC3, "frame", "marker detection needs 8-bit BGR frames");
  Require(frame.size() == layout_.image_size, "frame",
          "size does not match the layout's image_size");
  return reduced_ ? DetectViewReduced(frame, view, nullptr, &view_contrast_.at(view))
                  : DetectViewHsv(frame, view, nullptr);
}

namespace {
// One detection per blob: windows of neighbouring blobs can overlap.
std::vector<Detection> Unique(std::vector<Detection> out) {
  std::sort(out.begin(), out.end(), [](const Detection& a, const Detection& b) {
    return a.v_px != b.v_px ? a.v_px < b.v_px : a.u_px < b.u_px;
  });
  std::vector<Detection> unique;
  for (const Detection& d : out) {
    bool dup = false;
    for (auto it = unique.rbegin(); it != unique.rend() && d.v_px - it->v_px < 0.5; ++it)
      if (std::abs(it->u_px - d.u_px) < 0.5) dup = true;
    if (!dup) unique.push_back(d);
  }
  return unique;
}

// Bounding boxes (x0 y0 x1 y1) of the labels 1..n-1 of a connected-components image made
// from `binary` (CV_8U): only the pixels set there are read, eight at a time skipped while
// zero (most of a view is skin: reading every label was 5 % of a tracked frame).
std::vector<cv::Vec4i> LabelBoxes(const cv::Mat& binary, const cv::Mat& labels, int n) {
  std::vector<cv::Vec4i> box(n, cv::Vec4i(INT32_MAX, INT32_MAX, -1, -1));
  for (int cy = 0; cy < labels.rows; ++cy) {
    const uchar* brow = binary.ptr<uchar>(cy);
    const int* lrow = labels.ptr<int>(cy);
    int cx = 0;
    while (cx < labels.cols) {
      if (cx + 8 <= labels.cols) {
        uint64_t word;
        std::memcpy(&word, brow + cx, sizeof(word));
        if (word == 0) {
          cx += 8;
          continue;
        }
      }
      const int end = std::min(cx + 8, labels.cols);
      for (; cx < end; ++cx) {
        if (!brow[cx]) continue;
        cv::Vec4i& b = box[lrow[cx]];
        b[0] = std::min(b[0], cx);
        b[1] = std::min(b[1], cy);
        b[2] = std::max(b[2], cx);
        b[3] = std::max(b[3], cy);
      }
    }
  }
  return box;
}
}  // namespace

std::vector<Detection> MarkerDetector::DetectViewHsv(const cv::Mat& frame, int view,
                                                     std::vector<cv::Vec3d>* axes) {
  const ViewData& vd = views_.at(view);
  const int s = step_;
  const int cw = (vd.roi.width + s - 1) / s, ch = (vd.roi.height + s - 1) / s;
  cv::Mat coarse(ch, cw, CV_8U);
  for (int cy = 0; cy < ch; ++cy) {
    const int y = cy * s;
    const cv::Vec3b* row = frame.ptr<cv::Vec3b>(vd.roi.y + y) + vd.roi.x;
    const uchar* mrow = vd.mask.ptr<uchar>(y);
    uchar* crow = coarse.ptr<uchar>(cy);
    for (int cx = 0; cx < cw; ++cx) {
      const int x = cx * s;
      crow[cx] = (mrow[x] && InColor(row[x])) ? 255 : 0;
    }
  }
  cv::Mat labels;
  const int n = cv::connectedComponents(coarse, labels, 8, CV_32S);
  std::vector<Detection> out;
  if (n <= 1) return out;
  const std::vector<cv::Vec4i> box = LabelBoxes(coarse, labels, n);
  const int pad = 5 + s;
  for (int l = 1; l < n; ++l) {
    const cv::Vec4i& b = box[l];
    const cv::Rect coarse_full(vd.roi.x + b[0] * s, vd.roi.y + b[1] * s, (b[2] - b[0] + 1) * s,
                               (b[3] - b[1] + 1) * s);
    const cv::Rect win(coarse_full.x - pad, coarse_full.y - pad, coarse_full.width + 2 * pad,
                       coarse_full.height + 2 * pad);
    const cv::Rect accept(coarse_full.x - s, coarse_full.y - s, coarse_full.width + 2 * s,
                          coarse_full.height + 2 * s);
    DetectInWindow(frame, view, win, accept, nullptr, &out, axes);
  }
  return Unique(std::move(out));
}

MarkerDetector::Background MarkerDetector::LocalBackground(const cv::Mat& frame, int view,
                                                           const cv::Rect& rect_in) const {
  const ViewData& vd = views_.at(view);
  Background bg;
  // Even origin in roi coordinates: the half-resolution grid is the roi's (the 4:2:0 grid
  // when the view starts on an even pixel).
  cv::Rect rect = rect_in & vd.roi;
  const int ex = (rect.x - vd.roi.x) & ~1, ey = (rect.y - vd.roi.y) & ~1;
  rect = cv::Rect(vd.roi.x + ex, vd.roi.y + ey, rect.br().x - vd.roi.x - ex,
                  rect.br().y - vd.roi.y - ey) & vd.roi;
  bg.origin = rect.tl();
  const cv::Size half((rect.width + 1) / 2, (rect.height + 1) / 2);
  if (rect.width < 2 || rect.height < 2) return bg;
  cv::Mat img, mask;
  cv::resize(frame(rect), img, half, 0, 0, cv::INTER_AREA);
  cv::resize(vd.mask(rect - vd.roi.tl()), mask, half, 0, 0, cv::INTER_AREA);
  // Masked box mean: the dark beyond a view's polygon does not pull the skin's colour.
  cv::Mat imgf, maskf;
  img.convertTo(imgf, CV_32FC3);
  mask.convertTo(maskf, CV_32F, 1.0 / 255);
  cv::Mat m3;
  cv::merge(std::vector<cv::Mat>{maskf, maskf, maskf}, m3);
  cv::Mat num, den;
  const cv::Size k(box_half_px_, box_half_px_);
  cv::blur(imgf.mul(m3), num, k, cv::Point(-1, -1), cv::BORDER_REPLICATE);
  cv::blur(maskf, den, k, cv::Point(-1, -1), cv::BORDER_REPLICATE);
  bg.half.create(half, CV_32FC3);
  for (int y = 0; y < half.height; ++y) {
    const cv::Vec3f* nr = num.ptr<cv::Vec3f>(y);
    const float* dr = den.ptr<float>(y);
    const cv::Vec3f* ir = imgf.ptr<cv::Vec3f>(y);
    cv::Vec3f* br = bg.half.ptr<cv::Vec3f>(y);
    for (int x = 0; x < half.width; ++x) br[x] = dr[x] > 0.05f ? nr[x] * (1.0f / dr[x]) : ir[x];
  }
  bg.min_contrast = view_contrast_.at(view);
  return bg;
}

std::vector<Detection> MarkerDetector::DetectViewReduced(const cv::Mat& frame, int view,
                                                         std::vector<cv::Vec3d>* axes,
                                                         double* min_contrast) const {
  const ViewData& vd = views_.at(view);
  Background bg = LocalBackground(frame, view, vd.roi);
  std::vector<Detection> out;
  if (bg.half.empty()) return out;
  const cv::Size hs = bg.half.size();
  cv::Mat img;
  cv::resize(frame(cv::Rect(bg.origin, cv::Size(std::min(2 * hs.width, vd.roi.br().x - bg.origin.x),
                                                std::min(2 * hs.height, vd.roi.br().y - bg.origin.y)))),
             img, hs, 0, 0, cv::INTER_AREA);
  cv::Mat mask;
  cv::resize(vd.mask, mask, hs, 0, 0, cv::INTER_NEAREST);
  // Contrast along the axis at half resolution; the threshold from the view's own scatter
  // (skin texture, noise, blocking): 4 robust sd, at least 0.3 of a marker.
  cv::Mat al(hs, CV_32F), ok(hs, CV_8U);
  std::vector<float> sample;
  for (int y = 0; y < hs.height; ++y) {
    const cv::Vec3b* ir = img.ptr<cv::Vec3b>(y);
    const cv::Vec3f* br = bg.half.ptr<cv::Vec3f>(y);
    const uchar* mr = mask.ptr<uchar>(y);
    float* ar = al.ptr<float>(y);
    uchar* okr = ok.ptr<uchar>(y);
    for (int x = 0; x < hs.width; ++x) {
      const cv::Vec3d d(ir[x][0] - br[x][0], ir[x][1] - br[x][1], ir[x][2] - br[x][2]);
      bool on = false;
      ar[x] = static_cast<float>(Along(d, &on));
      okr[x] = mr[x] && on;
      if (mr[x] && ((x | y) & 1) == 0) sample.push_back(std::abs(ar[x]));
    }
  }
  double thr = 0.3;
  if (!sample.empty()) {
    std::nth_element(sample.begin(), sample.begin() + sample.size() / 2, sample.end());
    thr = std::max(thr, 4 * 1.4826 * sample[sample.size() / 2]);
  }
  cv::Mat cand(hs, CV_8U);
  for (int y = 0; y < hs.height; ++y) {
    const float* ar = al.ptr<float>(y);
    const uchar* okr = ok.ptr<uchar>(y);
    uchar* cr = cand.ptr<uchar>(y);
    for (int x = 0; x < hs.width; ++x) cr[x] = okr[x] && ar[x] >= thr ? 255 : 0;
  }
  bg.min_contrast = thr;
  if (min_contrast) *min_contrast = thr;
  cv::Mat labels;
  const int n = cv::connectedComponents(cand, labels, 8, CV_32S);
  if (n <= 1) return out;
  const std::vector<cv::Vec4i> box = LabelBoxes(cand, labels, n);
  const int pad = 6;
  for (int l = 1; l < n; ++l) {
    const cv::Vec4i& b = box[l];
    const cv::Rect full(bg.origin.x + 2 * b[0], bg.origin.y + 2 * b[1], 2 * (b[2] - b[0] + 1),
                        2 * (b[3] - b[1] + 1));
    const cv::Rect win(full.x - pad, full.y - pad, full.width + 2 * pad, full.height + 2 * pad);
    const cv::Rect accept(full.x - 2, full.y - 2, full.width + 4, full.height + 4);
    DetectInWindow(frame, view, win, accept, &bg, &out, axes);
  }
  return Unique(std::move(out));
}

std::optional<Detection> MarkerDetector::DetectNear(const cv::Mat& frame, int view,
                                                    cv::Point2d px, double radius_px) const {
  Require(frame.type() == CV_8UC3 && frame.size() == layout_.image_size, "frame",
          "marker detection needs 8-bit BGR frames of the layout's size");
  const int r = static_cast<int>(std::ceil(radius_px));
  const cv::Rect accept(cvFloor(px.x) - r, cvFloor(px.y) - r, 2 * r + 2, 2 * r + 2);
  // The window is wider than the accept region so a blob centred inside is seen whole.
  const int grow = std::max(8, r);
  const cv::Rect win(accept.x - grow, accept.y - grow, accept.width + 2 * grow,
                     accept.height + 2 * grow);
  std::vector<Detection> found;
  if (reduced_) {
    const int m = box_half_px_ + 2;
    const Background bg = LocalBackground(
        frame, view, cv::Rect(win.x - m, win.y - m, win.width + 2 * m, win.height + 2 * m));
    if (!bg.half.empty()) DetectInWindow(frame, view, win, accept, &bg, &found, nullptr);
  } else {
    DetectInWindow(frame, view, win, accept, nullptr, &found, nullptr);
  }
  std::optional<Detection> best;
  double best_d = radius_px;
  for (const Detection& d : found) {
    const double dist = std::hypot(d.u_px - px.x, d.v_px - px.y);
    if (dist <= best_d) {
      best_d = dist;
      best = d;
    }
  }
  return best;
}

void MarkerDetector::DetectInWindow(const cv::Mat& frame, int view, const cv::Rect& win_in,
                                    const cv::Rect& accept, const Background* back,
                                    std::vector<Detection>* out,
                                    std::vector<cv::Vec3d>* axes) const {
  const ViewData& vd = views_.at(view);
  cv::Rect win = win_in & vd.roi;
  if (back) win &= cv::Rect(back->origin, cv::Size(2 * back->half.cols, 2 * back->half.rows));
  if (win.width < 2 || win.height < 2) return;
  const int ox = win.x - vd.roi.x, oy = win.y - vd.roi.y;  // window origin in roi coords
  cv::Mat core(win.size(), CV_8U);
  if (!back) {
    for (int y = 0; y < win.height; ++y) {
      const cv::Vec3b* row = frame.ptr<cv::Vec3b>(win.y + y) + win.x;
      const uchar* mrow = vd.mask.ptr<uchar>(oy + y) + ox;
      uchar* crow = core.ptr<uchar>(y);
      for (int x = 0; x < win.width; ++x) crow[x] = (mrow[x] && InColor(row[x])) ? 255 : 0;
    }
  } else {
    // Contrast score against the local background; the core is what holds at least 0.45 of
    // the strongest dot here (a dot in shade has less contrast than the take's axis).
    cv::Mat al(win.size(), CV_32F);
    float peak = 0;
    for (int y = 0; y < win.height; ++y) {
      const cv::Vec3b* row = frame.ptr<cv::Vec3b>(win.y + y) + win.x;
      const uchar* mrow = vd.mask.ptr<uchar>(oy + y) + ox;
      const cv::Vec3f* brow = back->half.ptr<cv::Vec3f>((win.y + y - back->origin.y) / 2);
      float* arow = al.ptr<float>(y);
      for (int x = 0; x < win.width; ++x) {
        const cv::Vec3f& b = brow[(win.x + x - back->origin.x) / 2];
        const cv::Vec3d d(row[x][0] - b[0], row[x][1] - b[1], row[x][2] - b[2]);
        bool on = false;
        const double a = Along(d, &on);
        arow[x] = (mrow[x] && on) ? static_cast<float>(a) : 0.0f;
        if (arow[x] > peak && accept.contains(cv::Point(win.x + x, win.y + y))) peak = arow[x];
      }
    }
    const float thr = static_cast<float>(std::max(back->min_contrast, 0.45 * peak));
    for (int y = 0; y < win.height; ++y) {
      const float* arow = al.ptr<float>(y);
      uchar* crow = core.ptr<uchar>(y);
      for (int x = 0; x < win.width; ++x) crow[x] = arow[x] >= thr ? 255 : 0;
    }
  }
  cv::Mat lab, stats, cents;
  const int n = cv::connectedComponentsWithStats(core, lab, stats, cents, 8, CV_32S);
  for (int i = 1; i < n; ++i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    if (area < options_.min_area_px || area > options_.max_area_px) continue;
    const cv::Point2d c0(cents.at<double>(i, 0) + win.x, cents.at<double>(i, 1) + win.y);
    if (!accept.contains(cv::Point(cvFloor(c0.x), cvFloor(c0.y)))) continue;
    const cv::Rect cb(stats.at<int>(i, cv::CC_STAT_LEFT), stats.at<int>(i, cv::CC_STAT_TOP),
                      stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT));
    // Shape of the core: second moments give the ellipse; partial if near the view border.
    double sxx = 0, syy = 0, sxy = 0;
    bool partial = false;
    double core_v = 0, core_vx = 0, core_vy = 0;
    cv::Vec3d core_sum(0, 0, 0);
    for (int y = cb.y; y < cb.br().y; ++y) {
      const int* lrow = lab.ptr<int>(y);
      const cv::Vec3b* row = frame.ptr<cv::Vec3b>(win.y + y) + win.x;
      const uchar* irow = vd.inner.ptr<uchar>(oy + y) + ox;
      for (int x = cb.x; x < cb.br().x; ++x) {
        if (lrow[x] != i) continue;
        const double dx = x + win.x - c0.x, dy = y + win.y - c0.y;
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
        if (!irow[x]) partial = true;
        const cv::Vec3b p = row[x];
        const double vmax = std::max({p[0], p[1], p[2]});
        core_v += vmax;
        core_vx += vmax * (x + win.x);
        core_vy += vmax * (y + win.y);
        core_sum += cv::Vec3d(p[0], p[1], p[2]);
      }
    }
    sxx /= area;
    syy /= area;
    sxy /= area;
    const double tr = sxx + syy, det = sxx * syy - sxy * sxy;
    const double disc = std::sqrt(std::max(0.0, tr * tr / 4 - det));
    const double l1 = tr / 2 + disc, l2 = std::max(1e-9, tr / 2 - disc);
    // A solid ellipse with semi-axes a, b has second moments a^2/4, b^2/4; add the pixel's own
    // 1/12 so single-pixel-wide blobs are not judged degenerate.
    const double a = 2 * std::sqrt(l1 + 1.0 / 12), b = 2 * std::sqrt(l2 + 1.0 / 12);
    const double roundness = b / a;
    const double fill = area / (CV_PI * a * b);
    if (roundness < options_.min_roundness || fill < options_.min_fill) continue;

    Detection d;
    d.core_area_px = area;
    d.major_px = a;
    d.minor_px = b;
    d.roundness = roundness;
    d.partial = partial || roundness < options_.trusted_roundness;
    if (options_.centroid == CentroidMethod::kIntensity || core_v <= 0) {
      d.u_px = core_vx / core_v;
      d.v_px = core_vy / core_v;
      d.area_px = area;
      out->push_back(d);
      continue;
    }
    // Coverage weights. Inner region: core box + 2 px; background ring: box + 4 px minus that.
    // Pixels of other blobs (and their 1-px rims) are left out of both.
    const cv::Rect r2 = cv::Rect(cb.x - 2, cb.y - 2, cb.width + 4, cb.height + 4) &
                        cv::Rect(0, 0, win.width, win.height);
    const cv::Rect r4 = cv::Rect(cb.x - 4, cb.y - 4, cb.width + 8, cb.height + 8) &
                        cv::Rect(0, 0, win.width, win.height);
    auto other_blob = [&](int x, int y) {
      for (int yy = std::max(0, y - 1); yy <= std::min(win.height - 1, y + 1); ++yy) {
        const int* lrow = lab.ptr<int>(yy);
        for (int xx = std::max(0, x - 1); xx <= std::min(win.width - 1, x + 1); ++xx)
          if (lrow[xx] != 0 && lrow[xx] != i) return true;
      }
      return false;
    };
    const bool crowded = n > 2;
    const cv::Vec3d mc = core_sum * (1.0 / area);
    cv::Vec3d ring_sum(0, 0, 0);
    int ring_n = 0;
    // Plane fit of the background along the colour axis needs the axis first: use the ring
    // mean for it, then fit.
    std::vector<cv::Point3d> ring;  // x, y (full px), raw colour index later
    std::vector<cv::Vec3b> ring_px;
    for (int y = r4.y; y < r4.br().y; ++y) {
      const int* lrow = lab.ptr<int>(y);
      const cv::Vec3b* row = frame.ptr<cv::Vec3b>(win.y + y) + win.x;
      const uchar* mrow = vd.mask.ptr<uchar>(oy + y) + ox;
      for (int x = r4.x; x < r4.br().x; ++x) {
        if (r2.contains(cv::Point(x, y)) || !mrow[x] || lrow[x] != 0) continue;
        if (crowded && other_blob(x, y)) continue;
        ring_sum += cv::Vec3d(row[x][0], row[x][1], row[x][2]);
        ring.emplace_back(x + win.x, y + win.y, 0);
        ring_px.push_back(row[x]);
        ++ring_n;
      }
    }
    cv::Vec3d axis = mc;
    cv::Vec3d mr(0, 0, 0);
    if (ring_n >= 6) {
      mr = ring_sum * (1.0 / ring_n);
      axis = mc - mr;
    }
    const double axis2 = axis.dot(axis);
    if (!back && hsv_gate_ && ring_n >= 6) {
      // The HSV gate passes pieces of skin, lips and shading whose hue falls in the range; a
      // dot stands out from its own ring by a good part of the take's marker contrast.
      const double blob_along = axis.dot(axis_) / axis2_;
      if (blob_along < options_.min_marker_contrast) continue;
    }
    if (back && blob_gate_) {
      // A blob of the contrast score is a dot only if its own colour offset points along the
      // take's axis and holds a good part of it: skin texture, shading edges and compression
      // blocks can score along the axis pixel by pixel, but not as a whole.
      if (ring_n < 6) continue;
      const double blob_along = axis.dot(axis_) / axis2_;
      if (blob_along < kMinBlobContrast || blob_along * blob_along * axis2_ < kMinBlobCos2 * axis2)
        continue;
    }
    if (ring_n < 6 || axis2 < 25.0) {  // no usable background: fall back to the intensity centroid
      d.u_px = core_vx / core_v;
      d.v_px = core_vy / core_v;
      d.area_px = area;
      out->push_back(d);
      continue;
    }
    // The coverage is read along the colour axis; on a lossy copy along luma (full resolution
    // there, while the chroma is halved and smeared) where the dot differs from the skin in
    // luma by enough to measure.
    const double luma_contrast = axis.dot(kLumaBgr);
    const bool by_luma = back != nullptr && std::abs(luma_contrast) >= std::max(4.0, 0.12 * std::sqrt(axis2));
    const cv::Vec3d pv = by_luma ? kLumaBgr * (1.0 / luma_contrast) : axis * (1.0 / axis2);
    auto project = [&](const cv::Vec3b& p) { return (cv::Vec3d(p[0], p[1], p[2]) - mr).dot(pv); };
    // Least-squares plane s = p0 + p1 (x - cx) + p2 (y - cy) over the ring.
    double A[3][3] = {{0}}, B[3] = {0};
    for (size_t k = 0; k < ring.size(); ++k) {
      const double f[3] = {1, ring[k].x - c0.x, ring[k].y - c0.y};
      const double sv = project(ring_px[k]);
      for (int r = 0; r < 3; ++r) {
        B[r] += f[r] * sv;
        for (int c = 0; c < 3; ++c) A[r][c] += f[r] * f[c];
      }
    }
    cv::Matx33d Am(&A[0][0]);
    cv::Vec3d Bv(B[0], B[1], B[2]), plane;
    if (!cv::solve(Am, Bv, plane, cv::DECOMP_CHOLESKY)) plane = cv::Vec3d(0, 0, 0);
    // The background's scatter along the colour axis, in units of the marker's contrast: a
    // marker barely different from the skin (red on a ruddy face) leaves the coverage at the
    // mercy of the noise and the shading; its plain intensity centroid is steadier.
    double scatter2 = 0;
    for (size_t k = 0; k < ring.size(); ++k) {
      const double r = project(ring_px[k]) -
                       (plane[0] + plane[1] * (ring[k].x - c0.x) + plane[2] * (ring[k].y - c0.y));
      scatter2 += r * r;
    }
    const double max_scatter = back ? 0.25 : options_.max_background_scatter;
    if (std::sqrt(scatter2 / ring.size()) > max_scatter) {
      d.u_px = core_vx / core_v;
      d.v_px = core_vy / core_v;
      d.area_px = area;
      out->push_back(d);
      continue;
    }
    // Full-coverage level: the upper quartile of the core (its rim pixels are partly covered).
    std::vector<double> levels;
    levels.reserve(area);
    for (int y = cb.y; y < cb.br().y; ++y) {
      const int* lrow = lab.ptr<int>(y);
      const cv::Vec3b* row = frame.ptr<cv::Vec3b>(win.y + y) + win.x;
      for (int x = cb.x; x < cb.br().x; ++x) {
        if (lrow[x] != i) continue;
        const double bg = plane[0] + plane[1] * (x + win.x - c0.x) + plane[2] * (y + win.y - c0.y);
        levels.push_back(project(row[x]) - bg);
      }
    }
    const size_t q = std::min(levels.size() - 1, levels.size() * 3 / 4);
    std::nth_element(levels.begin(), levels.begin() + q, levels.end());
    const double full = std::max(0.2, levels[q]);
    double sw = 0, swx = 0, swy = 0;
    for (int y = r2.y; y < r2.br().y; ++y) {
      const int* lrow = lab.ptr<int>(y);
      const cv::Vec3b* row = frame.ptr<cv::Vec3b>(win.y + y) + win.x;
      const uchar* mrow = vd.mask.ptr<uchar>(oy + y) + ox;
      for (int x = r2.x; x < r2.br().x; ++x) {
        if (!mrow[x] || (lrow[x] != 0 && lrow[x] != i)) continue;
        if (crowded && lrow[x] == 0 && other_blob(x, y)) continue;
        const double fx = x + win.x, fy = y + win.y;
        const double bg = plane[0] + plane[1] * (fx - c0.x) + plane[2] * (fy - c0.y);
        // A rim pixel mixes the marker's colour and the skin's; one far off that line (the
        // dark beyond the face's silhouette, a mirror's frame) is no part of the dot.
        const cv::Vec3d c = cv::Vec3d(row[x][0], row[x][1], row[x][2]) - mr;
        const double along = c.dot(axis) / axis2;
        const double off2 = c.dot(c) - along * along * axis2;
        if (lrow[x] != i && off2 > (back ? 1.0 : 0.25) * axis2) continue;
        const double w = std::clamp((project(row[x]) - bg) / full, 0.0, 1.0);
        sw += w;
        swx += w * fx;
        swy += w * fy;
      }
    }
    if (sw <= 0) continue;
    d.u_px = swx / sw;
    d.v_px = swy / sw;
    d.area_px = sw;
    if (axes) axes->push_back(axis);
    out->push_back(d);
  }
}

}  // namespace mirrorcap
