#include "mirrorcap/details/ratio.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "mirrorcap/common/errors.h"

namespace mirrorcap {

namespace {

bool Fail(std::string* why, const std::string& m) {
  if (why) *why = m;
  return false;
}

cv::Mat ToFloatLevels(const cv::Mat& image) {
  // 8-bit levels whatever the stored depth, so thresholds mean the same on 16-bit takes.
  cv::Mat out;
  const double scale = image.depth() == CV_16U ? 1.0 / 257.0 : image.depth() == CV_8U ? 1.0 : 255.0;
  image.convertTo(out, CV_32F, scale);
  if (out.channels() == 1) cv::cvtColor(out, out, cv::COLOR_GRAY2BGR);
  return out;
}

cv::Mat BilinearSample(const cv::Mat& img, double x, double y) {
  cv::Mat patch;
  cv::getRectSubPix(img, {1, 1}, cv::Point2f(static_cast<float>(x), static_cast<float>(y)), patch,
                    CV_32F);
  return patch;
}

}  // namespace

bool RatioOptions::Check(std::string* why) const {
  if (!(dark_level >= 0)) return Fail(why, "dark_level must be >= 0");
  if (!(marker_radius_px >= 0 && marker_radius_px <= 100)) return Fail(why, "marker_radius_px must be in [0, 100]");
  if (!(marker_margin_px >= 0)) return Fail(why, "marker_margin_px must be >= 0");
  if (!std::isfinite(mask_margin_px) || mask_margin_px < -1) return Fail(why, "mask_margin_px must be >= 0 (or -1 for automatic)");
  if (!(smooth_sigma_px >= 0 && smooth_sigma_px <= 50)) return Fail(why, "smooth_sigma_px must be in [0, 50]");
  if (!(max_ratio > 1)) return Fail(why, "max_ratio must be > 1");
  return true;
}

bool RefineOptions::Check(std::string* why) const {
  if (!(highpass_sigma_px > 0)) return Fail(why, "refine.highpass_sigma_px must be > 0");
  if (!(smooth_sigma_px > 0)) return Fail(why, "refine.smooth_sigma_px must be > 0");
  if (!(max_residual_px > 0)) return Fail(why, "refine.max_residual_px must be > 0");
  if (!(base_uncertainty_px >= 0)) return Fail(why, "refine.base_uncertainty_px must be >= 0");
  if (!(max_false_ratio > 0)) return Fail(why, "refine.max_false_ratio must be > 0");
  if (!(fill_sigma_px > 0)) return Fail(why, "refine.fill_sigma_px must be > 0");
  return true;
}

bool DetailOptions::Check(std::string* why) const {
  return rbf.Check(why) && ratio.Check(why) && refine.Check(why);
}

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

void FillDiscs(cv::Mat& image, const std::vector<cv::Point2d>& centres, double radius_px) {
  if (centres.empty() || radius_px <= 0 || image.empty()) return;
  cv::Mat holes = cv::Mat::zeros(image.size(), CV_8U);
  const int r = static_cast<int>(std::ceil(radius_px));
  for (const auto& c : centres)
    cv::circle(holes, cv::Point(cvRound(c.x), cvRound(c.y)), r, 255, -1);
  // Normalised convolution: the Gaussian-weighted mean of the known pixels around the hole.
  // sigma ~ radius makes the ring just outside dominate; the window covers 3 sigma beyond it.
  const double sigma = std::max(1.5, 0.8 * radius_px);
  const int half = r + static_cast<int>(std::ceil(3 * sigma));
  const cv::Rect bounds(0, 0, image.cols, image.rows);
  for (const auto& c : centres) {
    const cv::Rect roi = cv::Rect(cvRound(c.x) - half, cvRound(c.y) - half, 2 * half + 1, 2 * half + 1) & bounds;
    if (roi.empty()) continue;
    cv::Mat patch, known;
    image(roi).convertTo(patch, CV_32F);
    cv::Mat hole = holes(roi);
    cv::bitwise_not(hole, known);
    known.convertTo(known, CV_32F, 1.0 / 255);
    if (cv::countNonZero(known) == 0) continue;
    cv::Mat weighted;
    std::vector<cv::Mat> ch;
    cv::split(patch, ch);
    cv::Mat den;
    cv::GaussianBlur(known, den, {0, 0}, sigma, sigma, cv::BORDER_CONSTANT);
    for (auto& k : ch) {
      cv::Mat num;
      cv::GaussianBlur(k.mul(known), num, {0, 0}, sigma, sigma, cv::BORDER_CONSTANT);
      k = num / cv::max(den, 1e-6f);
    }
    cv::merge(ch, weighted);
    // Write only this disc's pixels (others are filled by their own windows).
    cv::Mat own = cv::Mat::zeros(roi.size(), CV_8U);
    cv::circle(own, cv::Point(cvRound(c.x) - roi.x, cvRound(c.y) - roi.y), r, 255, -1);
    cv::bitwise_and(own, hole, own);
    cv::Mat back;
    weighted.convertTo(back, image.type());
    back.copyTo(image(roi), own);
  }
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

struct RatioExtractor::Impl {
  DetailOptions options;
  std::string context;
  cv::Size size;
  MarkerSet neutral_markers;
  cv::Mat view_mask;    // CV_8U, 255 inside the front view (full image if none given)
  cv::Mat neutral;      // CV_32FC3 levels, markers filled
  cv::Mat neutral_luma; // CV_32F
  cv::Mat mask;         // CV_8U face & not dark
  cv::Mat grad_risk;    // CV_32F max over channels of |grad ln F_0|, 1/px
  cv::Mat highpass0;    // CV_8U log-intensity high-pass of the neutral frame (flow input)
  cv::Mat texture_w;    // CV_32F flow weights: local texture strength inside the mask
  cv::Mat marker_holes; // CV_8U neutral marker discs
  double radius_px = 4;
  // Cache of the factorised system for the last set of labels.
  std::vector<std::string> basis_labels;
  RbfBasis basis;
  cv::Ptr<cv::DISOpticalFlow> flow;
};

namespace {

cv::Mat HighPass8U(const cv::Mat& luma, double sigma) {
  cv::Mat l, low, hp, out;
  cv::max(luma, 1.0, l);
  cv::log(l, l);
  cv::GaussianBlur(l, low, {0, 0}, sigma);
  hp = l - low;
  // +-0.25 in ln units (about +-28 % contrast) spans the 8-bit range.
  hp.convertTo(out, CV_8U, 255.0 / 0.5, 128.0);
  return out;
}

cv::Mat GradLogMax(const cv::Mat& bgr) {
  std::vector<cv::Mat> ch;
  cv::split(bgr, ch);
  cv::Mat risk = cv::Mat::zeros(bgr.size(), CV_32F);
  for (auto& c : ch) {
    cv::Mat l, gx, gy, mag;
    cv::max(c, 1.0, l);
    cv::log(l, l);
    cv::Sobel(l, gx, CV_32F, 1, 0, 3, 1.0 / 8);
    cv::Sobel(l, gy, CV_32F, 0, 1, 3, 1.0 / 8);
    cv::magnitude(gx, gy, mag);
    cv::max(risk, mag, risk);
  }
  // A registration error of delta px reaches the neighbourhood's steepest slope: take the
  // local maximum over a 5 px window.
  cv::dilate(risk, risk, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  return risk;
}

std::vector<cv::Point2d> Values(const MarkerSet& m) {
  std::vector<cv::Point2d> v;
  for (const auto& [k, p] : m) v.push_back(p);
  return v;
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
  m.context = context;
  m.size = neutral_bgr.size();
  m.neutral_markers = neutral_markers;
  m.view_mask = view_mask.empty() ? cv::Mat(m.size, CV_8U, cv::Scalar(255)) : view_mask.clone();
  Require(m.view_mask.size() == m.size, context, "view mask size differs from the frame size");
  const std::vector<cv::Point2d> pts = Values(neutral_markers);
  Require(pts.size() >= 3, context,
          "the neutral frame has " + std::to_string(pts.size()) + " front-view markers; need >= 3");
  {
    std::vector<std::string> labels;
    for (const auto& [k, p] : neutral_markers) labels.push_back(k);
    const RbfFitStatus st = m.basis.Factorize(pts, options.rbf, &labels);
    Require(st.ok, context, "neutral frame: " + st.message);
    m.basis_labels = labels;
  }
  m.radius_px = options.ratio.marker_radius_px > 0
                    ? options.ratio.marker_radius_px
                    : EstimateMarkerRadius(neutral_bgr, pts) + options.ratio.marker_margin_px;
  m.neutral = ToFloatLevels(neutral_bgr);
  FillDiscs(m.neutral, pts, m.radius_px);
  m.neutral_luma = Luminance(m.neutral);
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
  cv::Mat bright = m.neutral_luma >= options.ratio.dark_level;
  cv::bitwise_and(m.mask, bright, m.mask);
  m.marker_holes = cv::Mat::zeros(m.size, CV_8U);
  for (const auto& p : pts)
    cv::circle(m.marker_holes, cv::Point(cvRound(p.x), cvRound(p.y)),
               static_cast<int>(std::ceil(m.radius_px)), 255, -1);
  if (options.refine.mode == RefineMode::kFlow || options.refine.confidence) {
    m.grad_risk = GradLogMax(m.neutral);
  }
  if (options.refine.mode == RefineMode::kFlow) {
    m.highpass0 = HighPass8U(m.neutral_luma, options.refine.highpass_sigma_px);
    // Flow weights: texture strength (where a flow is measurable), only inside the mask.
    cv::Mat hp, gx, gy, e;
    m.highpass0.convertTo(hp, CV_32F, 0.5 / 255.0);
    cv::Sobel(hp, gx, CV_32F, 1, 0, 3, 1.0 / 8);
    cv::Sobel(hp, gy, CV_32F, 0, 1, 3, 1.0 / 8);
    e = gx.mul(gx) + gy.mul(gy);
    cv::GaussianBlur(e, e, {0, 0}, 2.0);
    cv::Mat inside;
    m.mask.convertTo(inside, CV_32F, 1.0 / 255);
    m.texture_w = e.mul(inside);
    m.flow = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
    m.flow->setUseSpatialPropagation(true);
    m.flow->setFinestScale(0);
  }
}

RatioExtractor::~RatioExtractor() = default;
const cv::Mat& RatioExtractor::mask() const { return impl_->mask; }
double RatioExtractor::marker_radius_px() const { return impl_->radius_px; }
const cv::Mat& RatioExtractor::neutral() const { return impl_->neutral; }

FrameDetails RatioExtractor::Process(const cv::Mat& frame_bgr, const MarkerSet& markers) {
  Impl& m = *impl_;
  FrameDetails out;
  if (frame_bgr.size() != m.size) {
    out.message = "frame size differs from the neutral frame";
    return out;
  }
  std::vector<std::string> labels;
  std::vector<cv::Point2d> from, to;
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
    const RbfFitStatus st = basis.Factorize(from, m.options.rbf, &labels);
    if (!st.ok) {
      out.message = st.message;
      return out;
    }
    m.basis = std::move(basis);
    m.basis_labels = labels;
  }
  const RbfWarp2D warp = RbfWarp2D::Fit(m.basis, to);
  cv::Mat map = warp.EvalMap(m.size);

  cv::Mat frame = ToFloatLevels(frame_bgr);
  FillDiscs(frame, to, m.radius_px);
  const RefineOptions& ro = m.options.refine;
  cv::Mat warped;
  cv::remap(frame, warped, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);

  cv::Mat flow_s;  // smoothed residual flow, neutral px
  if (ro.mode == RefineMode::kFlow) {
    cv::Mat hp1 = HighPass8U(Luminance(warped), ro.highpass_sigma_px);
    cv::Mat raw;
    m.flow->calc(m.highpass0, hp1, raw);
    // Regularise: a texture-weighted Gaussian mean with a prior pulling toward zero where
    // there is no texture, made robust by reweighting (IRLS, Gaussian weights on the distance
    // to the current smooth field): a wrinkle has no counterpart in the neutral frame, so the
    // raw flow around it disagrees with its neighbourhood and loses its say. The field stays
    // smooth at smooth_sigma_px and cannot bend to absorb a crease.
    std::vector<cv::Mat> r;
    cv::split(raw, r);
    const double prior = 0.02 * cv::mean(m.texture_w, m.mask)[0] + 1e-9;
    std::vector<cv::Mat> f = {cv::Mat::zeros(m.size, CV_32F), cv::Mat::zeros(m.size, CV_32F)};
    cv::Mat w = m.texture_w.clone();
    const double tau = 0.75;  // px: raw vectors this far from the smooth field keep ~60 % weight
    for (int it = 0; it < 3; ++it) {
      if (it > 0) {
        cv::Mat d0 = r[0] - f[0], d1 = r[1] - f[1], d2 = d0.mul(d0) + d1.mul(d1);
        cv::Mat rw;
        cv::exp(d2 * (-0.5 / (tau * tau)), rw);
        w = m.texture_w.mul(rw);
      }
      cv::Mat den;
      cv::GaussianBlur(w, den, {0, 0}, ro.smooth_sigma_px);
      for (int c = 0; c < 2; ++c) {
        cv::Mat num;
        cv::GaussianBlur(r[c].mul(w), num, {0, 0}, ro.smooth_sigma_px);
        f[c] = num / (den + prior);
      }
    }
    cv::Mat len;
    cv::magnitude(f[0], f[1], len);
    cv::Mat scale = cv::min(1.0, ro.max_residual_px / cv::max(len, 1e-6));
    f[0] = f[0].mul(scale);
    f[1] = f[1].mul(scale);
    cv::merge(f, flow_s);
    // Compose: neutral p -> warped image at p + flow -> frame at map(p + flow).
    cv::Mat grid(m.size, CV_32FC2);
    for (int y = 0; y < m.size.height; ++y) {
      cv::Vec2f* g = grid.ptr<cv::Vec2f>(y);
      const cv::Vec2f* fl = flow_s.ptr<cv::Vec2f>(y);
      for (int x = 0; x < m.size.width; ++x) g[x] = cv::Vec2f(static_cast<float>(x), static_cast<float>(y)) + fl[x];
    }
    cv::Mat composed;
    cv::remap(map, composed, grid, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    map = composed;
    cv::remap(frame, warped, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::magnitude(f[0], f[1], len);
    out.refine_rms_px = std::sqrt(cv::mean(len.mul(len), m.mask)[0]);
  }

  // Division, guarded against dark pixels: (F_i + g) / (F_0 + g) with g = 1 level keeps dark
  // channels finite and biases a mid-grey ratio by < 0.2 %; equal pixels give exactly 1.
  const float g = 1.0f;
  cv::Mat ratio, ratio_l;
  cv::divide(warped + cv::Scalar::all(g), m.neutral + cv::Scalar::all(g), ratio);
  cv::min(ratio, m.options.ratio.max_ratio, ratio);
  cv::divide(Luminance(warped) + g, m.neutral_luma + g, ratio_l);
  cv::min(ratio_l, m.options.ratio.max_ratio, ratio_l);

  // Confidence: expected false ratio = |grad ln F_0| * alignment uncertainty.
  cv::Mat conf(m.size, CV_32F, cv::Scalar(1));
  if (ro.confidence) {
    cv::Mat err = m.grad_risk * ro.base_uncertainty_px;
    // 1 below max_false_ratio, 0 above twice that, linear between.
    conf = 2.0 - err / ro.max_false_ratio;
    cv::min(conf, 1.0, conf);
    cv::max(conf, 0.0, conf);
    // Pixels that land outside the front view (or the image) in this frame.
    cv::Mat inview;
    cv::remap(m.view_mask, inview, map, cv::noArray(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    conf.setTo(0, inview == 0);
    // Folds and strong compressions of the warp (occlusion, e.g. closing lids).
    std::vector<cv::Mat> mc;
    cv::split(map, mc);
    cv::Mat xx, xy, yx, yy;
    cv::Sobel(mc[0], xx, CV_32F, 1, 0, 3, 1.0 / 8);
    cv::Sobel(mc[0], xy, CV_32F, 0, 1, 3, 1.0 / 8);
    cv::Sobel(mc[1], yx, CV_32F, 1, 0, 3, 1.0 / 8);
    cv::Sobel(mc[1], yy, CV_32F, 0, 1, 3, 1.0 / 8);
    cv::Mat det = xx.mul(yy) - xy.mul(yx);
    conf.setTo(0, det < 0.25);
    conf.setTo(0, det > 4.0);
  }
  cv::Mat inside;
  m.mask.convertTo(inside, CV_32F, 1.0 / 255);
  conf = conf.mul(inside);
  // Neutral marker discs carry no measurement: refill them like untrusted pixels.
  cv::Mat fill_w = conf.clone();
  fill_w.setTo(0, m.marker_holes);
  {
    cv::Mat den;
    cv::GaussianBlur(fill_w, den, {0, 0}, ro.fill_sigma_px);
    auto refill = [&](cv::Mat& r) {
      std::vector<cv::Mat> ch;
      cv::split(r, ch);
      for (auto& c : ch) {
        cv::Mat num;
        cv::GaussianBlur(c.mul(fill_w), num, {0, 0}, ro.fill_sigma_px);
        cv::Mat filled = num / cv::max(den, 1e-4f);
        filled.setTo(1.0f, den < 1e-4f);
        // filled + w (r - filled): exact where r == filled (a frame against itself stays 1).
        c = filled + fill_w.mul(c - filled);
      }
      cv::merge(ch, r);
    };
    refill(ratio);
    refill(ratio_l);
  }
  if (m.options.ratio.smooth_sigma_px > 0) {
    const double s = m.options.ratio.smooth_sigma_px;
    cv::GaussianBlur(ratio, ratio, {0, 0}, s);
    cv::GaussianBlur(ratio_l, ratio_l, {0, 0}, s);
  }
  cv::Mat outside = m.mask == 0;
  ratio.setTo(cv::Scalar::all(1.0), outside);
  ratio_l.setTo(1.0, outside);

  out.dropped_fraction = 1.0 - cv::countNonZero((conf >= 0.5) & m.mask) /
                                   std::max(1.0, static_cast<double>(cv::countNonZero(m.mask)));
  out.ratio = ratio;
  out.ratio_luma = ratio_l;
  out.confidence = conf;
  out.warp_map = map;
  out.warped = warped;
  out.ok = true;
  out.message = "ok";
  return out;
}

}  // namespace mirrorcap
