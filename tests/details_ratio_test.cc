// Ratio images, normal maps, transfer and the jobs, on a synthetic face-like scene with exact
// ground truth: an analytic textured "face" (skin texture, brows, eyes, lips), a known smooth
// non-rigid motion (with detail the markers cannot follow), multiplicative shading wrinkles,
// coloured marker dots and sensor noise.

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/details/details_job.h"
#include "mirrorcap/details/normal_map.h"
#include "mirrorcap/details/ratio.h"
#include "mirrorcap/details/transfer.h"

using namespace mirrorcap;
namespace fs = std::filesystem;

namespace {

const cv::Size kSize(480, 360);

double Ellipse(double x, double y, double cx, double cy, double ax, double ay, double soft) {
  const double d = std::sqrt((x - cx) * (x - cx) / (ax * ax) + (y - cy) * (y - cy) / (ay * ay));
  return 1.0 / (1.0 + std::exp((d - 1.0) * ax / soft));  // ~1 inside, edge ~soft px wide
}

// Neutral albedo * shading (BGR, 8-bit levels) at continuous neutral coordinates.
cv::Vec3d Texture(double x, double y) {
  const double base = 150 + 25 * std::sin(x / 41 + 0.3) * std::cos(y / 37);
  const double skin = 6 * std::sin(x / 3.1 + y / 5.3) + 5 * std::cos(x / 4.7 - y / 2.9);
  double b = 0.80 * base + skin, g = 0.90 * base + skin, r = base + skin;
  for (double cx : {160.0, 320.0}) {
    const double brow = Ellipse(x, y, cx, 120, 45, 7, 1.2);
    const double eye = Ellipse(x, y, cx, 148, 22, 8, 1.0);
    b -= 60 * brow + 70 * eye;
    g -= 65 * brow + 75 * eye;
    r -= 70 * brow + 80 * eye;
  }
  const double lip = Ellipse(x, y, 240, 280, 55, 12, 1.5);
  b -= 45 * lip;
  g -= 55 * lip;
  r += 25 * lip;
  return {b, g, r};
}

// Shading-only wrinkles of frame weight w: forehead lines and two cheek creases.
double Wrinkle(double x, double y, double w) {
  double s = 1.0 + 0.04 * w * (x - 240) / 240;  // slow lighting change of the expression
  for (double y0 : {62.0, 78.0, 94.0}) {
    const double win = std::exp(-std::pow((x - 240) / 70.0, 4));
    const double d = y - y0 - 3 * std::sin(x / 30);
    s *= 1 - 0.15 * w * win * std::exp(-d * d / (2 * 1.6 * 1.6));
  }
  for (double side : {-1.0, 1.0}) {
    const double cx = 240 + side * 85, d = (x - cx) - side * 0.35 * (y - 230);
    const double win = std::exp(-std::pow((y - 230) / 35.0, 4));
    s *= 1 - 0.12 * w * win * std::exp(-d * d / (2 * 2.0 * 2.0));
  }
  return s;
}

// Frame px -> neutral px (the inverse motion), amplitude a.
cv::Point2d InverseMotion(cv::Point2d q, double a) {
  return {q.x + a * (5 * std::sin(q.y / 60 + 0.5) + 2.5 * std::sin(q.x / 18) * std::cos(q.y / 22)),
          q.y + a * (4 * std::sin(q.x / 70) - 3 * std::cos(q.y / 50 + 1) + 2 * std::cos(q.x / 20 + q.y / 26))};
}

// Neutral px -> frame px (fixed-point inversion of InverseMotion).
cv::Point2d Motion(cv::Point2d p, double a) {
  cv::Point2d q = p;
  for (int i = 0; i < 60; ++i) q = q + (p - InverseMotion(q, a));
  return q;
}

struct Scene {
  std::vector<cv::Mat> frames;            // CV_8UC3
  std::vector<MarkerSet> markers;         // front view, per frame
  std::vector<double> weight;             // expression weight per frame
  std::vector<cv::Point2d> neutral_pts;
  cv::Mat TruthRatio(int i) const {
    cv::Mat r(kSize, CV_32F);
    for (int y = 0; y < kSize.height; ++y)
      for (int x = 0; x < kSize.width; ++x) r.at<float>(y, x) = static_cast<float>(Wrinkle(x, y, weight[i]));
    return r;
  }
  cv::Point2d TruthCorr(int i, cv::Point2d p) const { return Motion(p, weight[i]); }
};

Scene MakeScene(int n_frames, double noise_sigma, unsigned seed = 7) {
  Scene s;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(80, 400), uy(50, 320);
  while (s.neutral_pts.size() < 54) {
    cv::Point2d p(ux(rng), uy(rng));
    const double e = std::pow((p.x - 240) / 170, 2) + std::pow((p.y - 185) / 150, 2);
    if (e > 1) continue;
    bool ok = true;
    for (const auto& q : s.neutral_pts) ok = ok && cv::norm(p - q) >= 32;
    if (std::abs(p.y - 134) < 24 && (std::abs(p.x - 160) < 50 || std::abs(p.x - 320) < 50)) ok = false;
    if (ok) s.neutral_pts.push_back(p);
  }
  cv::RNG noise(seed);
  for (int i = 0; i < n_frames; ++i) {
    const double w = n_frames > 1 ? static_cast<double>(i) / (n_frames - 1) : 0.0;
    s.weight.push_back(w);
    cv::Mat img(kSize, CV_8UC3);
    for (int y = 0; y < kSize.height; ++y)
      for (int x = 0; x < kSize.width; ++x) {
        const cv::Point2d p = InverseMotion({double(x), double(y)}, w);
        const cv::Vec3d c = Texture(p.x, p.y) * Wrinkle(p.x, p.y, w);
        img.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(c[0]), cv::saturate_cast<uchar>(c[1]),
                                            cv::saturate_cast<uchar>(c[2]));
      }
    MarkerSet m;
    for (size_t k = 0; k < s.neutral_pts.size(); ++k) {
      const cv::Point2d q = Motion(s.neutral_pts[k], w);
      char label[24];
      std::snprintf(label, sizeof(label), "M%02zu", k);
      m[label] = q;
      cv::circle(img, cv::Point(cvRound(q.x * 16), cvRound(q.y * 16)), 56, {40, 190, 35}, -1, cv::LINE_AA, 4);
    }
    if (noise_sigma > 0) {
      cv::Mat nz(kSize, CV_16SC3);
      noise.fill(nz, cv::RNG::NORMAL, 0, noise_sigma);
      cv::Mat tmp;
      img.convertTo(tmp, CV_16SC3);
      tmp += nz;
      tmp.convertTo(img, CV_8UC3);
    }
    s.frames.push_back(img);
    s.markers.push_back(m);
  }
  return s;
}

struct Errors {
  double median = 0, p90 = 0, corr = 0;
};

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(q * (v.size() - 1)), v.end());
  return v[static_cast<size_t>(q * (v.size() - 1))];
}

Errors RatioErrors(const cv::Mat& ratio_l, const cv::Mat& truth, const cv::Mat& mask) {
  std::vector<double> e;
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  long n = 0;
  cv::Mat wr = truth < 0.99f;  // wrinkle regions: where the truth departs from 1 by > 1 %
  cv::dilate(wr, wr, cv::getStructuringElement(cv::MORPH_ELLIPSE, {7, 7}));
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x) {
      if (!mask.at<uchar>(y, x)) continue;
      const double a = ratio_l.at<float>(y, x), b = truth.at<float>(y, x);
      e.push_back(std::abs(a - b));
      if (wr.at<uchar>(y, x)) {
        sa += a; sb += b; saa += a * a; sbb += b * b; sab += a * b; ++n;
      }
    }
  Errors r;
  r.median = Quantile(e, 0.5);
  r.p90 = Quantile(e, 0.9);
  if (n > 1) {
    const double cov = sab / n - sa / n * sb / n;
    r.corr = cov / std::sqrt((saa / n - sa / n * sa / n) * (sbb / n - sb / n * sb / n));
  }
  return r;
}

Errors CorrErrors(const Scene& s, int i, const cv::Mat& map, cv::Rect roi, const cv::Mat& mask) {
  std::vector<double> e;
  for (int y = 0; y < mask.rows; y += 2)
    for (int x = 0; x < mask.cols; x += 2) {
      if (!mask.at<uchar>(y, x)) continue;
      const cv::Point2d t = s.TruthCorr(i, {double(x), double(y)});
      const cv::Vec2f m = map.at<cv::Vec2f>(y - roi.y, x - roi.x);
      e.push_back(std::hypot(m[0] - t.x, m[1] - t.y));
    }
  return {Quantile(e, 0.5), Quantile(e, 0.9), *std::max_element(e.begin(), e.end())};
}

// An in-memory FrameSource over the scene.
class VectorSource : public FrameSource {
 public:
  explicit VectorSource(std::vector<cv::Mat> f) : f_(std::move(f)) {}
  int FrameCount() const override { return static_cast<int>(f_.size()); }
  double Fps() const override { return 30; }
  cv::Size FrameSize() const override { return f_[0].size(); }
  double TimestampS(int i) const override { return i / 30.0; }
  std::string Describe() const override { return "memory"; }
  Frame Read(int i) override { return {f_.at(i), i, i / 30.0}; }

 private:
  std::vector<cv::Mat> f_;
};

const Scene& SharedScene() {
  static const Scene s = MakeScene(3, 1.5);
  return s;
}

}  // namespace

TEST(Ratio, RefinedWarpBeatsPlainRbfAgainstGroundTruth) {
  const Scene& s = SharedScene();
  const int i = 2;
  const cv::Mat truth = s.TruthRatio(i);
  DetailOptions plain;
  plain.refine.mode = RefineMode::kNone;
  plain.refine.confidence = false;
  DetailOptions flow_only;
  flow_only.refine.confidence = false;
  DetailOptions full;  // defaults: flow + confidence
  Errors e_plain, e_flow, e_full, c_plain, c_flow;
  cv::Mat mask;
  {
    RatioExtractor ex(s.frames[0], s.markers[0], {}, {}, plain, "t");
    const FrameDetails d = ex.Process(s.frames[i], s.markers[i], kKeepAll);
    ASSERT_TRUE(d.ok) << d.message;
    // Evaluate where the truth is observable: the mask minus the marker dots (as the
    // simulated fixtures' face_mask does).
    mask = ex.mask().clone();
    for (const auto& p : s.neutral_pts) cv::circle(mask, cv::Point(cvRound(p.x), cvRound(p.y)), 5, 0, -1);
    e_plain = RatioErrors(d.ratio_luma, truth, mask);
    if (const char* dump = std::getenv("MIRRORCAP_DETAILS_DUMP")) {
      cv::Mat o;
      d.ratio_luma.convertTo(o, CV_8U, 500, -500 + 128);
      cv::imwrite(std::string(dump) + "/plain.png", o);
    }
    c_plain = CorrErrors(s, i, d.warp_map, d.roi, mask);
  }
  {
    RatioExtractor ex(s.frames[0], s.markers[0], {}, {}, flow_only, "t");
    const FrameDetails d = ex.Process(s.frames[i], s.markers[i], kKeepAll);
    ASSERT_TRUE(d.ok) << d.message;
    e_flow = RatioErrors(d.ratio_luma, truth, mask);
    c_flow = CorrErrors(s, i, d.warp_map, d.roi, mask);
  }
  {
    RatioExtractor ex(s.frames[0], s.markers[0], {}, {}, full, "t");
    const FrameDetails d = ex.Process(s.frames[i], s.markers[i], kKeepAll);
    ASSERT_TRUE(d.ok) << d.message;
    e_full = RatioErrors(d.ratio_luma, truth, mask);
    if (const char* dump = std::getenv("MIRRORCAP_DETAILS_DUMP")) {  // for looking at the images
      auto vis = [](const cv::Mat& r) { cv::Mat o; r.convertTo(o, CV_8U, 500, -500 + 128); return o; };
      cv::imwrite(std::string(dump) + "/truth.png", vis(truth));
      cv::imwrite(std::string(dump) + "/full.png", vis(d.ratio_luma));
      cv::Mat c;
      d.confidence.convertTo(c, CV_8U, 255);
      cv::imwrite(std::string(dump) + "/confidence.png", c);
      cv::imwrite(std::string(dump) + "/frame.png", s.frames[i]);
      cv::imwrite(std::string(dump) + "/neutral.png", s.frames[0]);
    }
    std::printf("dropped fraction %.3f, refine rms %.2f px, marker radius %.2f px\n", d.dropped_fraction,
                d.refine_rms_px, ex.marker_radius_px());
  }
  std::printf("correspondence error (px): plain RBF median %.2f p90 %.2f max %.2f | refined median %.2f p90 %.2f max %.2f\n",
              c_plain.median, c_plain.p90, c_plain.corr, c_flow.median, c_flow.p90, c_flow.corr);
  std::printf("ratio |error|: plain median %.4f p90 %.4f corr %.3f | flow median %.4f p90 %.4f corr %.3f | "
              "flow+confidence median %.4f p90 %.4f corr %.3f\n",
              e_plain.median, e_plain.p90, e_plain.corr, e_flow.median, e_flow.p90, e_flow.corr,
              e_full.median, e_full.p90, e_full.corr);
  EXPECT_GT(c_plain.p90, 1.0);  // the scene does defeat the sparse markers
  // With the default prior_weight (0.3, chosen so the refinement never worsens the
  // correspondence on the rendered fixtures) the flow follows this scene's marker-free detail
  // motion only partly: measured p90 2.17 -> 1.47 px, median 1.11 -> 0.69 px, wrinkle
  // correlation 0.31 -> 0.85 (prior_weight 0.02: 0.83 / 0.38 px, 0.93). Asserted with margin.
  EXPECT_LT(c_flow.p90, 0.75 * c_plain.p90);
  EXPECT_LT(c_flow.median, 0.8);
  EXPECT_LT(e_full.median, 0.02);
  EXPECT_LT(e_full.p90, e_plain.p90);
  EXPECT_GT(e_full.corr, 0.8);
  EXPECT_GT(e_full.corr, e_plain.corr);
}

TEST(Ratio, NeutralAgainstItselfIsExactlyOne) {
  const Scene& s = SharedScene();
  for (RefineMode mode : {RefineMode::kNone, RefineMode::kFlow}) {
    DetailOptions o;
    o.refine.mode = mode;
    RatioExtractor ex(s.frames[0], s.markers[0], {}, {}, o, "t");
    const FrameDetails d = ex.Process(s.frames[0], s.markers[0], kKeepAll);
    ASSERT_TRUE(d.ok);
    cv::Mat diff = d.ratio != 1.0f;
    EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0) << "mode " << static_cast<int>(mode);
    EXPECT_EQ(cv::countNonZero(d.ratio_luma != 1.0f), 0);
  }
}

TEST(Ratio, MarkersLeaveNoTraceAndDarkPixelsStayFinite) {
  const Scene& s = SharedScene();
  RatioExtractor ex(s.frames[0], s.markers[0], {}, {}, {}, "t");
  EXPECT_GT(ex.marker_radius_px(), 3.0);  // drawn radius 3.5 px + margin
  EXPECT_LT(ex.marker_radius_px(), 8.0);
  const FrameDetails d = ex.Process(s.frames[2], s.markers[2], kKeepAll);
  const cv::Mat truth = s.TruthRatio(2);
  double worst = 0;
  for (const auto& p : s.neutral_pts) {
    if (!ex.mask().at<uchar>(cvRound(p.y), cvRound(p.x))) continue;
    // Under a dot on a wrinkle the truth is unobservable; judge dots on smooth truth only.
    double lo, hi;
    cv::minMaxLoc(truth(cv::Rect(cvRound(p.x) - 8, cvRound(p.y) - 8, 17, 17) & cv::Rect({}, kSize)), &lo, &hi);
    if (hi - lo > 0.01) continue;
    worst = std::max(worst, static_cast<double>(std::abs(d.ratio_luma.at<float>(cvRound(p.y), cvRound(p.x)) -
                                                         truth.at<float>(cvRound(p.y), cvRound(p.x)))));
  }
  EXPECT_LT(worst, 0.03) << "a marker shows in the ratio";
  // A black neutral region: no infinities, masked out, 1.0 there.
  cv::Mat neutral = s.frames[0].clone(), frame = s.frames[2].clone();
  cv::rectangle(neutral, {200, 180, 40, 30}, cv::Scalar::all(0), -1);
  RatioExtractor dark(neutral, s.markers[0], {}, {}, {}, "t");
  const FrameDetails dd = dark.Process(frame, s.markers[2], kKeepAll);
  EXPECT_TRUE(cv::checkRange(dd.ratio, true, nullptr, 0.0, 8.0 + 1e-3));
  EXPECT_EQ(dark.mask().at<uchar>(195, 220), 0);
  EXPECT_EQ(dd.ratio.at<cv::Vec3f>(195, 220), cv::Vec3f(1, 1, 1));
}

TEST(Ratio, FaceMaskFromHullOrPolygon) {
  std::vector<cv::Point2d> pts = {{100, 100}, {300, 100}, {200, 250}, {200, 150}};
  cv::Mat hull = FaceMask({400, 300}, pts, 0, {}, {});
  EXPECT_EQ(hull.at<uchar>(150, 200), 255);
  EXPECT_EQ(hull.at<uchar>(50, 200), 0);
  cv::Mat grown = FaceMask({400, 300}, pts, 10, {}, {});
  EXPECT_EQ(grown.at<uchar>(94, 200), 255);
  cv::Mat poly = FaceMask({400, 300}, pts, 0, {{0, 0}, {50, 0}, {50, 50}, {0, 50}}, {});
  EXPECT_EQ(poly.at<uchar>(25, 25), 255);
  EXPECT_EQ(poly.at<uchar>(150, 200), 0);
  cv::Mat view = cv::Mat::zeros(300, 400, CV_8U);
  cv::rectangle(view, {0, 0, 200, 300}, 255, -1);
  cv::Mat clipped = FaceMask({400, 300}, pts, 0, {}, view);
  EXPECT_EQ(clipped.at<uchar>(150, 250), 0);
  EXPECT_EQ(clipped.at<uchar>(150, 190), 255);
}

TEST(Ratio, CosineBlendAndOptionChecks) {
  cv::Mat a(2, 2, CV_32F, cv::Scalar(1)), b(2, 2, CV_32F, cv::Scalar(3));
  EXPECT_FLOAT_EQ(CosineBlend(a, b, 0).at<float>(0), 1);
  EXPECT_FLOAT_EQ(CosineBlend(a, b, 1).at<float>(0), 3);
  EXPECT_FLOAT_EQ(CosineBlend(a, b, 0.5).at<float>(0), 2);
  EXPECT_NEAR(CosineBlend(a, b, 0.25).at<float>(0), 1 + 2 * (1 - std::cos(CV_PI / 4)) / 2, 1e-6);
  std::string why;
  DetailOptions o;
  EXPECT_TRUE(o.Check(&why));
  o.ratio.max_ratio = 0.5;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("max_ratio"), std::string::npos);
  o = {};
  o.refine.smooth_sigma_px = 0;
  EXPECT_FALSE(o.Check(&why));
  const Scene& s = SharedScene();
  EXPECT_THROW(RatioExtractor(s.frames[0], s.markers[0], {}, {}, o, "t"), InputError);
  MarkerSet two = {{"a", {10, 10}}, {"b", {50, 40}}};
  EXPECT_THROW(RatioExtractor(s.frames[0], two, {}, {}, {}, "t"), InputError);
  // A frame whose markers coincide: not ok, with the reason, no exception.
  RatioExtractor ex(s.frames[0], s.markers[0], {}, {}, {}, "t");
  MarkerSet bad = {{"M00", s.markers[1].at("M00")}, {"M01", s.markers[1].at("M01")}};
  const FrameDetails d = ex.Process(s.frames[1], bad, kKeepAll);
  EXPECT_FALSE(d.ok);
  EXPECT_NE(d.message.find("at least 3"), std::string::npos) << d.message;
}

TEST(NormalMap, FlatRampAndConventions) {
  cv::Mat flat(20, 20, CV_32F, cv::Scalar(1));
  NormalMapOptions o;
  cv::Mat enc = EncodeNormalMap(NormalsFromRatio(flat, {}, o));
  EXPECT_EQ(enc.at<cv::Vec3b>(10, 10), cv::Vec3b(255, 128, 128));  // B=z, G=y, R=x
  // ln R rising to the right by 0.01 per px and upward (toward row 0) by 0.02 per px: the
  // height field tilts its normal left and down (OpenGL +y up).
  cv::Mat ramp(40, 40, CV_32F);
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 40; ++x) ramp.at<float>(y, x) = std::exp(0.01f * x - 0.02f * y);
  o.presmooth_sigma_px = 0;
  const cv::Mat n = NormalsFromRatio(ramp, {}, o);
  const cv::Vec3f c = n.at<cv::Vec3f>(20, 20);
  const double sx = o.strength * 0.01, sy = o.strength * 0.02, len = std::sqrt(1 + sx * sx + sy * sy);
  EXPECT_NEAR(c[0], -sx / len, 1e-4);
  EXPECT_NEAR(c[1], -sy / len, 1e-4);
  EXPECT_NEAR(c[2], 1 / len, 1e-4);
  o.directx = true;
  const cv::Vec3f dx = NormalsFromRatio(ramp, {}, o).at<cv::Vec3f>(20, 20);
  EXPECT_NEAR(dx[1], -c[1], 1e-6);
  EXPECT_NEAR(dx[0], c[0], 1e-6);
  EXPECT_NEAR(MeanAngularErrorDeg(n, n, {}), 0, 0.01);
  cv::Mat up(40, 40, CV_32FC3, cv::Scalar(0, 0, 1)), inner = cv::Mat::zeros(40, 40, CV_8U);
  inner(cv::Rect(2, 2, 36, 36)).setTo(255);
  EXPECT_NEAR(MeanAngularErrorDeg(n, up, inner), std::acos(1 / len) * 180 / CV_PI, 0.05);
  std::string why;
  o.strength = -1;
  EXPECT_FALSE(o.Check(&why));
}

TEST(NormalMap, BandedImageEqualsWholeImageNormals) {
  // The fused, banded NormalMapImage must match EncodeNormalMap(NormalsFromRatio) exactly,
  // with presmoothing, a mask, and a face-like ratio with creases.
  cv::Mat r(150, 170, CV_32F);
  for (int y = 0; y < r.rows; ++y)
    for (int x = 0; x < r.cols; ++x)
      r.at<float>(y, x) = static_cast<float>(1.0 - 0.1 * std::exp(-std::pow(std::fmod(y + 0.3 * x, 11.0) - 5.5, 2) / 2.0) +
                                             0.02 * std::sin(x / 9.0));
  cv::Mat mask = cv::Mat::zeros(r.size(), CV_8U);
  cv::ellipse(mask, {85, 75}, {70, 60}, 0, 0, 360, 255, -1);
  for (double sigma : {0.0, 1.0, 2.5}) {
    NormalMapOptions o;
    o.presmooth_sigma_px = sigma;
    for (bool dx : {false, true}) {
      o.directx = dx;
      const cv::Mat a = NormalMapImage(r, mask, o), b = EncodeNormalMap(NormalsFromRatio(r, mask, o));
      EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0) << "sigma " << sigma << " directx " << dx;
    }
  }
}

TEST(Transfer, AffineTargetAndRatioProduct) {
  const Scene& s = SharedScene();
  MarkerSet target;
  for (const auto& [k, p] : s.markers[0]) target[k] = {0.8 * p.x + 20, 0.8 * p.y + 10};
  const TransferTable t = BuildTransferTable({400, 300}, target, s.markers[0], {}, "points.json");
  EXPECT_EQ(t.points_used, 54);
  // T is the inverse affine map exactly (the RBF reproduces affine maps).
  const cv::Vec2f m = t.map.at<cv::Vec2f>(150, 200);
  EXPECT_NEAR(m[0], (200 - 20) / 0.8, 1e-3);
  EXPECT_NEAR(m[1], (150 - 10) / 0.8, 1e-3);
  cv::Mat b(300, 400, CV_8UC3, cv::Scalar(100, 150, 200));
  cv::Mat ratio(kSize, CV_32FC3, cv::Scalar::all(1.0));
  cv::rectangle(ratio, {200, 150, 40, 40}, cv::Scalar::all(0.5), -1);
  const cv::Mat out = ApplyTransfer(b, ratio, t);
  EXPECT_EQ(out.at<cv::Vec3b>(10 + 0.8 * 170, 20 + 0.8 * 220), cv::Vec3b(50, 75, 100));
  EXPECT_EQ(out.at<cv::Vec3b>(20, 20), cv::Vec3b(100, 150, 200));
  MarkerSet other = {{"X1", {1, 1}}, {"X2", {5, 9}}, {"X3", {30, 2}}};
  EXPECT_THROW(BuildTransferTable({400, 300}, other, s.markers[0], {}, "points.json"), InputError);
}

TEST(Transfer, TargetPointsFileErrors) {
  const fs::path dir = fs::path(MIRRORCAP_BINARY_DIR) / "tests" / "details_points";
  fs::create_directories(dir);
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return dir / name;
  };
  EXPECT_EQ(LoadTargetPoints(write("ok.json", R"({"points":{"A":[1,2],"B":[30,4],"C":[5,60]}})")).size(), 3u);
  for (const auto& [name, text, needle] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"notjson.json", "{", "notjson.json"},
           {"nopoints.json", R"({"pts":{}})", "points"},
           {"badpair.json", R"({"points":{"A":[1],"B":[30,4],"C":[5,60]}})", "points.A"},
           {"few.json", R"({"points":{"A":[1,2]}})", "at least 3"}}) {
    try {
      LoadTargetPoints(write(name, text));
      ADD_FAILURE() << name;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(LoadTargetPoints(dir / "missing.json"), InputError);
}

TEST(RatioJob, WritesContractFilesWithKeyframes) {
  const Scene s = MakeScene(6, 1.0, 11);
  VectorSource src(s.frames);
  DetailsInput in{&src, {}, s.markers};
  RatioJobOptions o;
  o.every = 5;
  o.normals = true;
  o.previews = true;
  const fs::path out = fs::path(MIRRORCAP_BINARY_DIR) / "tests" / "details_job";
  fs::remove_all(out);
  int calls = 0;
  const RatioJobSummary sum = RunRatioJob(in, o, out, [&](int, int total) { EXPECT_EQ(total, 6); ++calls; return true; });
  ASSERT_TRUE(sum.IsUsable()) << sum.termination;
  EXPECT_EQ(sum.frames_written, 6);
  EXPECT_EQ(sum.keyframes, 2);  // frames 0 and 5
  EXPECT_EQ(calls, 6);
  for (int f = 0; f < 6; ++f) {
    char name[32];
    std::snprintf(name, sizeof(name), "ratio_%05d.exr", f);
    const cv::Mat r = cv::imread((out / "ratio" / name).string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(r.type(), CV_32FC3) << name;
    EXPECT_EQ(r.size(), kSize);
    std::snprintf(name, sizeof(name), "normal_%05d.png", f);
    const cv::Mat n = cv::imread((out / "normal" / name).string(), cv::IMREAD_UNCHANGED);
    EXPECT_EQ(n.type(), CV_8UC3);
    std::snprintf(name, sizeof(name), "preview_%05d.png", f);
    EXPECT_EQ(cv::imread((out / "ratio" / name).string(), cv::IMREAD_UNCHANGED).type(), CV_16UC3);
  }
  const cv::Mat mask = cv::imread((out / "ratio" / "mask.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(mask.type(), CV_8UC1);
  const cv::Mat r0 = cv::imread((out / "ratio" / "ratio_00000.exr").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat r2 = cv::imread((out / "ratio" / "ratio_00002.exr").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat r5 = cv::imread((out / "ratio" / "ratio_00005.exr").string(), cv::IMREAD_UNCHANGED);
  cv::Mat r0_ne = r0 != 1.0f;
  EXPECT_EQ(cv::countNonZero(r0_ne.reshape(1)), 0);
  // In-between frame 2 = cosine blend of keyframes 0 and 5 (t = 0.4).
  const cv::Mat expect = CosineBlend(r0, r5, 0.4);
  EXPECT_LT(cv::norm(r2, expect, cv::NORM_INF), 1e-5);
  // Outside the mask: exactly 1.
  cv::Mat outside = mask == 0;
  std::vector<cv::Mat> ch;
  cv::split(r5, ch);
  double lo, hi;
  cv::minMaxLoc(ch[1], &lo, &hi, nullptr, nullptr, outside);
  EXPECT_EQ(lo, 1.0);
  EXPECT_EQ(hi, 1.0);
  const auto j = nlohmann::json::parse(std::ifstream(out / "details_summary.json"));
  EXPECT_EQ(j["termination"], "completed");
  // Cancelling stops early and says so.
  const RatioJobSummary c = RunRatioJob(in, o, out, [](int done, int) { return done < 2; });
  EXPECT_FALSE(c.ok);
  EXPECT_EQ(c.termination, "cancelled");
  // Bad input is an InputError naming the field.
  o.neutral_frame = 99;
  EXPECT_THROW(RunRatioJob(in, o, out), InputError);
  o.neutral_frame = 0;
  o.every = 0;
  EXPECT_THROW(RunRatioJob(in, o, out), InputError);
}

TEST(TransferJob, ImageSequenceAndVideo) {
  const Scene s = MakeScene(3, 1.0, 5);
  VectorSource src(s.frames);
  DetailsInput in{&src, {}, s.markers};
  MarkerSet target;
  for (const auto& [k, p] : s.markers[0]) target[k] = {0.9 * p.x + 5, 0.95 * p.y + 3};
  cv::Mat b(340, 450, CV_8UC3, cv::Scalar(90, 120, 170));
  TransferJobOptions o;
  const fs::path out = fs::path(MIRRORCAP_BINARY_DIR) / "tests" / "details_transfer";
  fs::remove_all(out);
  TransferJobSummary sum = RunTransferJob(in, b, target, o, out);
  ASSERT_TRUE(sum.IsUsable());
  EXPECT_EQ(sum.frames_written, 3);
  const cv::Mat t0 = cv::imread((out / "transfer_00000.png").string());
  EXPECT_EQ(cv::norm(t0, b, cv::NORM_INF), 0);  // the neutral ratio is exactly 1
  const cv::Mat t2 = cv::imread((out / "transfer_00002.png").string());
  EXPECT_GT(cv::norm(t2, b, cv::NORM_INF), 5);  // wrinkles transferred
  const fs::path video = out / "clip.avi";
  sum = RunTransferJob(in, b, target, o, video);
  ASSERT_TRUE(sum.IsUsable());
  EXPECT_TRUE(fs::exists(video));
  EXPECT_GT(fs::file_size(video), 1000u);
}
