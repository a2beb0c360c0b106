// A sweep of faces the details stage was not tuned on (issue 16): the simulator renders each
// face with its own skin (smooth, pores, freckles, stubble-like texture), albedo, key-light
// direction, wrinkle width (about 1-7 px) and depth, marker count, sensor noise (sigma 1-4)
// and, for some, a lossy (JPEG) copy of the frames, at 1280x720 or 720x480. Each take is short:
// the neutral frame and one full expression (sim::FaceTakeOptions frames = 2). Markers are the
// truth's front-view projections of the visible ones, so what is measured is the registration,
// the ratio, the marker fill and the normals.
//
// Per face (defaults = the refined path; plain = --plain, the paper's RBF):
//   ratio     median |luminance ratio - truth| over the evaluation mask (goal < 0.02)
//   rel       median |ratio - truth| / median |1 - truth| over the wrinkle pixels: the error
//             against that of the trivial answer ratio = 1 where there is detail to capture
//             (goal < 0.5; over the whole mask the truth is ~1 almost everywhere)
//   wcorr     Pearson correlation of the high-passes (minus a Gaussian low-pass of one wrinkle
//             period, within the mask) of the ratio and of the truth over the wrinkle pixels
//             (true wrinkle normal tilted > 3 deg) (goal > 0.9)
//   drop      share of the face mask dropped as unregistered (goal < 0.1)
//   corr      median and p90 correspondence error of the defaults / of the plain RBF (goal <= 1)
//   disc      max over marker discs and channels of |mean ratio over the filled region (the
//             extractor's marker_holes() component) - mean over the ring 1-4 px outside it| / the ratio's per-pixel noise sd (sqrt(2) sigma / level)
//             (goal < 1: the filled discs differ from their surroundings by less than the noise)
//   ceil      the wrinkle correlation with the exact correspondence (the frame resampled through
//             the truth's map, divided, smoothed 0.5 px like the defaults): what a perfect
//             registration would reach on this face (printed, not asserted)
//   bump      max over discs of the normal map's mean tilt in the disc minus that on its ring,
//             deg (goal: no bump where a marker was)
//   disc_vs_truth  the disc figure against the truth: max over discs and channels of
//             |(disc - ring of the ratio) - (disc - ring of the TRUE ratio)| / the same noise sd.
//             The take's truth has no ratio under a dot (1 there: face_mask leaves markers out),
//             so the face is rendered a second time with no markers (markers place themselves
//             from their own generator; the surface, albedo, lights and wrinkles are the same),
//             whose frame-1 ratio is what the disc would show if the skin under it were seen
//             (goal < 1: a real wrinkle through a dot is not counted as residue)
//   bump_vs_truth  max over discs of (bump of the normal map - bump of the normal map of the
//             marker-free truth ratio (channel mean, as the ratio figure's truth; same mask and
//             NormalMapOptions)) at the same disc and ring, deg, signed as bump: a disc tilting
//             more than the truth says (the simulator's wrinkle normals are the true surface, not
//             the ratio's pseudo surface: another tilt scale). Biased low: the noise tilts the
//             ring's normals (the truth has none) more than the smooth fill's. Discs or rings
//             touching the face's outline, where the truth is 1, are left out of both figures.
// The table (every face, then median and worst) is printed; MIRRORCAP_SWEEP_DUMP=<dir> writes
// each face's ratio, truth and normal map as PNGs; MIRRORCAP_SWEEP_FACES=0,3,7 runs only those;
// MIRRORCAP_SWEEP_SET="refine.x=1 ratio.y=2" changes settings of the defaults path (as
// `mirrorcap ratio --set`; a changed run prints only, it asserts nothing);
// MIRRORCAP_SWEEP_COLOUR=1 also prints each face's wcorr of the B, G, R ratio channels;
// MIRRORCAP_SWEEP_DISC_DIAG=1 prints every disc's disc and disc_vs_truth (channel, the ratio's
// and the truth's disc - ring) and the mean tilts behind bump and bump_vs_truth.
// Documented in docs/details.md ("Face sweep").

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/details/details_settings.h"
#include "mirrorcap/details/normal_map.h"
#include "mirrorcap/details/ratio.h"
#include "mirrorcap/sim/simulator.h"
#include "image_stats.h"

using namespace mirrorcap;
using Skin = sim::FaceTakeOptions::Skin;

namespace {

struct FaceSpec {
  int width_px, height_px;
  Skin skin;
  double texture_contrast;
  cv::Scalar skin_bgr;
  cv::Vec3d key_light_dir;  // camera frame, toward the light (0 = the rig's default)
  double wrinkle_period_mm, wrinkle_sharpness, wrinkle_depth_mm;
  double noise_sigma;
  int jpeg_quality;  // 0: lossless frames
  unsigned seed;
  int markers;
  double marker_radius_mm;
  double expression;
  double head_motion_mm;
};

const cv::Scalar kPale{0.42, 0.52, 0.74}, kDark{0.16, 0.22, 0.34}, kOlive{0.30, 0.42, 0.55},
    kVeryPale{0.60, 0.66, 0.82}, kRuddy{0.33, 0.38, 0.70};
const cv::Vec3d kDefaultLight{0, 0, 0}, kRight{0.8, -0.2, -0.6}, kLeftLow{-0.8, 0.3, -0.6},
    kTop{0.0, -0.9, -0.45}, kFront{0, 0, -1}, kBelowRight{0.4, 0.6, -0.7};

// The sweep: every skin at both sizes, every light, wrinkle widths from ~1 px (720x480, narrow)
// to ~7 px (1280x720, wide), noise 1-4, JPEG copies for half of the faces.
const std::vector<FaceSpec>& Sweep() {
  static const std::vector<FaceSpec> faces = {
      {1280, 720, Skin::kSmooth, 1.0, kPale, kDefaultLight, 6.5, 4.0, 0.30, 1.5, 0, 11, 60, 2.5, 1.0, 4},
      {720, 480, Skin::kPores, 1.0, kOlive, kRight, 5.0, 8.0, 0.20, 2.0, 90, 12, 80, 2.5, 1.0, 6},
      {1280, 720, Skin::kFreckles, 1.0, kRuddy, kLeftLow, 9.0, 2.0, 0.50, 3.0, 0, 13, 60, 2.5, 1.2, 5},
      {720, 480, Skin::kStubble, 1.0, kDark, kTop, 7.0, 3.0, 0.35, 4.0, 85, 14, 60, 3.0, 1.0, 4},
      {1280, 720, Skin::kPores, 1.5, kVeryPale, kFront, 10.0, 1.5, 0.60, 1.0, 92, 15, 100, 2.0, 0.9, 8},
      {720, 480, Skin::kSmooth, 1.0, kRuddy, kBelowRight, 6.0, 6.0, 0.25, 3.0, 0, 16, 40, 2.5, 1.1, 4},
      {1280, 720, Skin::kStubble, 1.0, kOlive, kDefaultLight, 5.0, 8.0, 0.15, 2.0, 88, 17, 80, 2.5, 1.0, 6},
      {720, 480, Skin::kFreckles, 1.5, kPale, kRight, 8.0, 2.5, 0.40, 1.5, 0, 18, 60, 2.5, 0.8, 3},
      {1280, 720, Skin::kDefault, 1.0, kDark, kTop, 6.5, 4.0, 0.30, 4.0, 85, 19, 60, 3.0, 1.0, 5},
      {720, 480, Skin::kDefault, 1.0, kVeryPale, kLeftLow, 9.0, 1.5, 0.50, 2.5, 90, 20, 100, 2.0, 1.2, 7},
      {1280, 720, Skin::kSmooth, 1.0, kOlive, kBelowRight, 4.5, 6.0, 0.20, 2.5, 0, 21, 40, 2.5, 1.0, 4},
      {720, 480, Skin::kPores, 2.0, kDark, kFront, 6.0, 4.0, 0.30, 1.0, 80, 22, 80, 2.5, 1.0, 5},
      {1280, 720, Skin::kFreckles, 1.0, kVeryPale, kRight, 7.5, 3.0, 0.45, 3.5, 0, 23, 80, 2.5, 1.1, 6},
      {720, 480, Skin::kStubble, 1.5, kRuddy, kDefaultLight, 5.5, 5.0, 0.30, 2.0, 0, 24, 60, 2.5, 1.0, 4},
  };
  return faces;
}

// Full width at half depth of the groove profile (0.5 + 0.5 cos(2 pi t))^s, in px.
double GrooveWidthPx(const FaceSpec& f, const sim::FaceTake& take) {
  const double phi = std::acos(std::pow(0.5, 1.0 / (2 * f.wrinkle_sharpness)));
  const double px_per_mm = take.rig.rig.camera.fx / take.rig.options.subject_distance_mm;
  return 2 * phi / M_PI * f.wrinkle_period_mm * px_per_mm;
}

struct Rendered {
  sim::FaceTake take;
  cv::Mat frame0, frame1;  // what the details stage sees (JPEG copies where asked)
  MarkerSet markers0, markers1;
  cv::Mat bare_ratio;      // frame 1's true ratio of the same face rendered without markers
  cv::Mat bare_mask;       // that render's face_mask (no marker holes)
};

MarkerSet VisibleMarkers(const sim::FaceTake& t, int f) {
  MarkerSet m;
  for (size_t k = 0; k < t.frames[f].markers.size(); ++k) {
    const auto& v = t.frames[f].markers[k].views[0];
    if (v.visibility == sim::MarkerVisibility::kVisible) m[t.labels[k]] = v.center_px;
  }
  return m;
}

cv::Mat Lossy(const cv::Mat& img, int quality) {
  if (quality <= 0) return img;
  std::vector<uchar> buf;
  cv::imencode(".jpg", img, buf, {cv::IMWRITE_JPEG_QUALITY, quality});
  return cv::imdecode(buf, cv::IMREAD_COLOR);
}

Rendered Render(const FaceSpec& f) {
  sim::RigOptions rig;
  rig.width_px = f.width_px;
  rig.height_px = f.height_px;
  sim::RenderOptions render;
  render.supersample = 3;
  render.noise_sigma = f.noise_sigma;
  render.seed = f.seed;
  sim::FaceTakeOptions face;
  face.frames = 2;
  face.dense_every = 1;
  face.markers = f.markers;
  face.marker_radius_mm = f.marker_radius_mm;
  face.expression = f.expression;
  face.head_motion_mm = f.head_motion_mm;
  face.wrinkle_depth_mm = f.wrinkle_depth_mm;
  face.skin = f.skin;
  face.skin_texture_contrast = f.texture_contrast;
  face.skin_bgr = f.skin_bgr;
  face.key_light_dir = f.key_light_dir;
  face.wrinkle_period_mm = f.wrinkle_period_mm;
  face.wrinkle_sharpness = f.wrinkle_sharpness;
  Rendered r{sim::RenderFaceTake(rig, render, face), {}, {}, {}, {}, {}, {}};
  r.frame0 = Lossy(r.take.images[0], f.jpeg_quality);
  r.frame1 = Lossy(r.take.images[1], f.jpeg_quality);
  r.markers0 = VisibleMarkers(r.take, 0);
  r.markers1 = VisibleMarkers(r.take, 1);
  // The truth under the dots (disc_vs_truth, bump_vs_truth): the same face with no markers.
  // The dense truth always takes every S x S sample, so it matches the take's truth wherever
  // that one has skin (checked in Measure).
  face.markers = 0;
  const sim::FaceTake bare = sim::RenderFaceTake(rig, render, face);
  r.bare_ratio = bare.frames[1].ratio;
  r.bare_mask = bare.face_mask;
  return r;
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  const size_t k = static_cast<size_t>(q * (v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

// x minus its Gaussian low-pass within `mask` (normalised convolution), CV_32F.
cv::Mat HighPassIn(const cv::Mat& x, const cv::Mat& mask, double sigma) {
  cv::Mat m, xm, num, den;
  mask.convertTo(m, CV_32F, 1.0 / 255);
  xm = x.mul(m);
  cv::GaussianBlur(xm, num, {0, 0}, sigma);
  cv::GaussianBlur(m, den, {0, 0}, sigma);
  cv::Mat low = num / cv::max(den, 1e-6);
  return x - low;
}


// The defaults, with MIRRORCAP_SWEEP_SET's changes.
DetailOptions SweepOptions() {
  RatioJobOptions o;
  if (const char* set = std::getenv("MIRRORCAP_SWEEP_SET")) {
    std::stringstream ss(set);
    for (std::string tok; ss >> tok;) DetailSettings().SetFromText(&o, tok, "MIRRORCAP_SWEEP_SET");
  }
  return o.details;
}

struct Figures {
  double ratio = 0, rel = 0, wcorr = 0, drop = 0, corr_med = 0, corr_p90 = 0, disc = 0, bump = 0;
  double disc_vs_truth = 0, bump_vs_truth = 0;  // against the marker-free truth (see the top)
  double plain_wcorr = 0;  // the plain RBF's wrinkle correlation (printed for reference)
  double ceiling = 0;      // the wrinkle correlation with the exact correspondence
  double groove_px = 0;
};

Figures Measure(const FaceSpec& spec, const Rendered& r, int index) {
  const sim::FaceTake& t = r.take;
  const cv::Mat view_mask = ViewMask(t.rig.layout, 0);
  auto run = [&](const DetailOptions& o, FrameDetails* d) {
    RatioExtractor ex(r.frame0, r.markers0, view_mask, {}, o, "sweep");
    *d = ex.Process(r.frame1, r.markers1, kKeepWarp | kKeepConfidence);
    EXPECT_TRUE(d->ok) << d->message;
    return std::make_pair(ex.mask().clone(), ex.marker_holes().clone());
  };
  DetailOptions plain;
  plain.refine.mode = RefineMode::kNone;
  plain.refine.confidence = false;
  FrameDetails dp, dd;
  run(plain, &dp);
  const auto [mask, holes] = run(SweepOptions(), &dd);
  Figures f;
  f.groove_px = GrooveWidthPx(spec, t);
  cv::Mat eval;
  cv::bitwise_and(mask, t.face_mask, eval);
  const cv::Mat& truth = t.frames[1].ratio;
  const cv::Mat& corr = t.frames[1].correspondence;
  const cv::Mat& wn = t.frames[1].wrinkle_normal;
  cv::Mat truth_l(truth.size(), CV_32F);
  for (int y = 0; y < truth.rows; ++y)
    for (int x = 0; x < truth.cols; ++x) {
      const cv::Vec3f v = truth.at<cv::Vec3f>(y, x);
      truth_l.at<float>(y, x) = (v[0] + v[1] + v[2]) / 3;
    }
  std::vector<double> err, werr, triv, ce_d, ce_p;
  cv::Mat wrinkle = cv::Mat::zeros(eval.size(), CV_8U);
  for (int y = 0; y < eval.rows; ++y)
    for (int x = 0; x < eval.cols; ++x) {
      if (!eval.at<uchar>(y, x)) continue;
      const double tr = truth_l.at<float>(y, x);
      err.push_back(std::abs(dd.ratio_luma.at<float>(y, x) - tr));
      if (wn.at<cv::Vec3f>(y, x)[0] < std::cos(3 * CV_PI / 180)) {
        wrinkle.at<uchar>(y, x) = 255;
        werr.push_back(err.back());
        triv.push_back(std::abs(1.0 - tr));
      }
      const cv::Vec3f c = corr.at<cv::Vec3f>(y, x);
      if (c[2] != 1.f) continue;
      const cv::Vec2f md = dd.warp_map.at<cv::Vec2f>(y - dd.roi.y, x - dd.roi.x);
      const cv::Vec2f mp = dp.warp_map.at<cv::Vec2f>(y - dp.roi.y, x - dp.roi.x);
      ce_d.push_back(std::hypot(md[0] - c[0], md[1] - c[1]));
      ce_p.push_back(std::hypot(mp[0] - c[0], mp[1] - c[1]));
    }
  f.ratio = Quantile(err, 0.5);
  f.rel = Quantile(werr, 0.5) / std::max(Quantile(triv, 0.5), 1e-9);
  f.corr_med = Quantile(ce_d, 0.5) / Quantile(ce_p, 0.5);
  f.corr_p90 = Quantile(ce_d, 0.9) / Quantile(ce_p, 0.9);
  f.drop = dd.dropped_fraction;
  const double px_per_mm = t.rig.rig.camera.fx / t.rig.options.subject_distance_mm;
  const double hp_sigma = std::max(3.0, spec.wrinkle_period_mm * px_per_mm);  // one period
  const cv::Mat ht = HighPassIn(truth_l, eval, hp_sigma);
  f.wcorr = test_util::MaskedPearson(HighPassIn(dd.ratio_luma, eval, hp_sigma), ht, wrinkle);
  f.plain_wcorr = test_util::MaskedPearson(HighPassIn(dp.ratio_luma, eval, hp_sigma), ht, wrinkle);
  if (std::getenv("MIRRORCAP_SWEEP_COLOUR")) {
    // The colour ratio's channels against the truth's wrinkles, as wcorr (the table scores the
    // luminance only; the disc fill treats the colour's chroma differently, docs/details.md).
    std::vector<cv::Mat> c3;
    cv::split(dd.ratio, c3);
    double cw[3];
    for (int k = 0; k < 3; ++k) cw[k] = test_util::MaskedPearson(HighPassIn(c3[k], eval, hp_sigma), ht, wrinkle);
    std::printf("face %d colour wcorr B %.3f G %.3f R %.3f\n", index, cw[0], cw[1], cw[2]);
  }
  {
    // Ceiling: the exact correspondence where the truth has one (the RBF map elsewhere).
    cv::Mat map(eval.size(), CV_32FC2, cv::Scalar(-1, -1)), warped, f0, f1, lr;
    for (int y = 0; y < eval.rows; ++y)
      for (int x = 0; x < eval.cols; ++x) {
        const cv::Vec3f c = corr.at<cv::Vec3f>(y, x);
        if (c[2] == 1.f) map.at<cv::Vec2f>(y, x) = {c[0], c[1]};
      }
    cv::Mat w32, n32;  // luminance in float (no 8-bit rounding)
    r.frame0.convertTo(n32, CV_32FC3);
    cv::remap(r.frame1, warped, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    r.frame1.convertTo(w32, CV_32FC3);
    cv::remap(w32, warped, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::transform(n32, f0, cv::Matx13f(0.114f, 0.587f, 0.299f));
    cv::transform(warped, f1, cv::Matx13f(0.114f, 0.587f, 0.299f));
    lr = (f1 + 1) / (f0 + 1);
    cv::GaussianBlur(lr, lr, {0, 0}, 0.5);
    f.ceiling = test_util::MaskedPearson(HighPassIn(lr, eval, hp_sigma), ht, wrinkle);
  }

  // Disc residue and normal bump, per visible neutral marker: its filled region (the
  // extractor's hole component at the marker) against the ring 1-4 px outside the holes around
  // it, where both lie inside the mask.
  const cv::Mat normals = NormalsFromRatio(dd.ratio_luma, mask, NormalMapOptions{});
  std::vector<cv::Mat> ch;
  cv::split(dd.ratio, ch);
  // The marker-free truth: its channels, its luminance (channel mean, as truth_l) and the
  // normal map of that luminance over the same mask where the truth is defined (the marker-free
  // face mask: the extractor's mask also takes a rim of the face's outline, where the truth is
  // 1; a disc whose disc or ring touches that rim is left out of the two figures).
  std::vector<cv::Mat> tch;
  cv::split(r.bare_ratio, tch);
  const cv::Mat bare_l = (tch[0] + tch[1] + tch[2]) / 3;
  const cv::Mat truth_normals = NormalsFromRatio(bare_l, mask & r.bare_mask, NormalMapOptions{});
  {
    // Where the take's truth has skin, the marker-free render's truth is the same.
    double diff = 0;
    cv::Mat d3;
    cv::absdiff(r.bare_ratio, truth, d3);
    std::vector<cv::Mat> dk;
    cv::split(d3, dk);
    for (int k = 0; k < 3; ++k) {
      double mx = 0;
      cv::minMaxLoc(dk[k], nullptr, &mx, nullptr, nullptr, t.face_mask);
      diff = std::max(diff, mx);
    }
    EXPECT_LT(diff, 1e-5) << "face " << index << ": the marker-free render's truth differs from the take's";
  }
  const cv::Mat neutral = t.images[0];
  cv::Mat labels, dist, outside = holes == 0;
  cv::connectedComponents(holes, labels, 8, CV_32S);
  cv::distanceTransform(outside, dist, cv::DIST_L2, 3);
  for (const auto& [label, c] : r.markers0) {
    const int cx = cvRound(c.x), cy = cvRound(c.y);
    if (cx < 0 || cy < 0 || cx >= holes.cols || cy >= holes.rows || !holes.at<uchar>(cy, cx)) continue;
    const int id = labels.at<int>(cy, cx);
    const int R = 40;  // search window around the marker, px
    const cv::Rect box = cv::Rect(cx - R, cy - R, 2 * R + 1, 2 * R + 1) & cv::Rect(0, 0, mask.cols, mask.rows);
    cv::Rect comp;  // the component's bounding box, grown by the ring
    {
      std::vector<cv::Point> pts;
      for (int y = box.y; y < box.y + box.height; ++y)
        for (int x = box.x; x < box.x + box.width; ++x)
          if (labels.at<int>(y, x) == id) pts.emplace_back(x, y);
      comp = cv::boundingRect(pts);
      comp = cv::Rect(comp.x - 5, comp.y - 5, comp.width + 10, comp.height + 10);
    }
    if ((comp & cv::Rect(0, 0, mask.cols, mask.rows)) != comp) continue;
    double in_s[3] = {0, 0, 0}, ring_s[3] = {0, 0, 0}, lev[3] = {0, 0, 0}, tilt_in = 0, tilt_ring = 0;
    double tin_s[3] = {0, 0, 0}, tring_s[3] = {0, 0, 0}, ttilt_in = 0, ttilt_ring = 0;  // the truth
    int n_in = 0, n_ring = 0, n_off = 0;
    bool inside = true, truth_there = true;  // truth_there: disc and ring all skin in the bare render
    for (int y = comp.y; y < comp.y + comp.height && inside; ++y)
      for (int x = comp.x; x < comp.x + comp.width; ++x) {
        const bool in = labels.at<int>(y, x) == id;
        const float d = dist.at<float>(y, x);
        const bool ring = !holes.at<uchar>(y, x) && d > 1 && d <= 4;
        if (!in && !ring) continue;
        if (!mask.at<uchar>(y, x)) { inside = false; break; }
        const cv::Vec3f n = normals.at<cv::Vec3f>(y, x);
        const double tilt = std::acos(std::clamp(double(n[2]), -1.0, 1.0)) * 180 / CV_PI;
        const cv::Vec3f tn = truth_normals.at<cv::Vec3f>(y, x);
        const double ttilt = std::acos(std::clamp(double(tn[2]), -1.0, 1.0)) * 180 / CV_PI;
        if (!r.bare_mask.at<uchar>(y, x)) { truth_there = false; ++n_off; }
        for (int k = 0; k < 3; ++k) (in ? in_s : ring_s)[k] += ch[k].at<float>(y, x);
        for (int k = 0; k < 3; ++k) (in ? tin_s : tring_s)[k] += tch[k].at<float>(y, x);
        if (in) { tilt_in += tilt; ttilt_in += ttilt; ++n_in; }
        if (ring) {
          const cv::Vec3b b = neutral.at<cv::Vec3b>(y, x);
          for (int k = 0; k < 3; ++k) lev[k] += b[k];
          tilt_ring += tilt;
          ttilt_ring += ttilt;
          ++n_ring;
        }
      }
    if (!inside || n_in == 0 || n_ring == 0) continue;
    // Per channel: the noise sd, the ratio's disc - ring step and the truth's.
    double noise_sd[3], step[3], tstep[3];
    for (int k = 0; k < 3; ++k) {
      noise_sd[k] = std::sqrt(2.0) * spec.noise_sigma / std::max(lev[k] / n_ring, 1.0);
      step[k] = in_s[k] / n_in - ring_s[k] / n_ring;
      tstep[k] = tin_s[k] / n_in - tring_s[k] / n_ring;
      f.disc = std::max(f.disc, std::abs(step[k]) / noise_sd[k]);
      if (truth_there) f.disc_vs_truth = std::max(f.disc_vs_truth, std::abs(step[k] - tstep[k]) / noise_sd[k]);
    }
    f.bump = std::max(f.bump, tilt_in / n_in - tilt_ring / n_ring);
    if (truth_there) {
      const double b = tilt_in / n_in - tilt_ring / n_ring, tb = ttilt_in / n_in - ttilt_ring / n_ring;
      f.bump_vs_truth = std::max(f.bump_vs_truth, b - tb);  // signed, as bump: a disc tilting more
    }
    if (std::getenv("MIRRORCAP_SWEEP_DISC_DIAG")) {
      // Per disc: the disc figure and its channel, the figure against the truth and its
      // channel (with the ratio's and the truth's disc - ring there), and the mean tilts.
      double dw = 0, tw = 0;
      int dk = 0, tk = 0;
      for (int k = 0; k < 3; ++k) {
        if (std::abs(step[k]) / noise_sd[k] > dw) { dw = std::abs(step[k]) / noise_sd[k]; dk = k; }
        if (std::abs(step[k] - tstep[k]) / noise_sd[k] > tw) { tw = std::abs(step[k] - tstep[k]) / noise_sd[k]; tk = k; }
      }
      std::printf("face %d %s at (%d,%d) n %d/%d: disc %.2f (ch %d) vs_truth %.2f (ch %d: %+.4f, truth %+.4f) "
                  "tilt disc %.2f ring %.2f truth disc %.2f ring %.2f deg; %d px off the marker-free face mask%s\n",
                  index, label.c_str(), cx, cy, n_in, n_ring, dw, dk, tw, tk, step[tk],
                  tstep[tk], tilt_in / n_in, tilt_ring / n_ring, ttilt_in / n_in,
                  ttilt_ring / n_ring, n_off, truth_there ? "" : " (not counted)");
    }
  }

  if (const char* dump = std::getenv("MIRRORCAP_SWEEP_DUMP")) {
    auto vis = [](const cv::Mat& x) { cv::Mat o; x.convertTo(o, CV_8U, 400, -400 + 128); return o; };
    const std::string tag = std::string(dump) + "/face" + std::to_string(index);
    // The mask's bounding box, doubled for the small faces (nearest: pixels stay pixels).
    const cv::Rect box = cv::boundingRect(mask);
    auto put = [&](const std::string& name, const cv::Mat& img) {
      cv::Mat c = img(box), o;
      if (box.width < 400) cv::resize(c, o, {}, 2, 2, cv::INTER_NEAREST); else o = c;
      cv::imwrite(tag + name, o);
    };
    put("_ratio.png", vis(dd.ratio_luma));
    put("_ratio_plain.png", vis(dp.ratio_luma));
    put("_truth.png", vis(truth_l));
    cv::Mat rgb;  // the B, G, R ratios, deviations x 4 around mid-grey
    dd.ratio.convertTo(rgb, CV_8UC3, 512, -512 + 128);
    put("_ratio_bgr.png", rgb);
    put("_normal.png", EncodeNormalMap(normals));
    cv::Mat conf8;
    dd.confidence.convertTo(conf8, CV_8U, 255);
    put("_confidence.png", conf8);
    put("_frame0.png", r.frame0);
    put("_frame1.png", r.frame1);
  }
  return f;
}

const char* SkinLabel(Skin s) { return sim::SkinName(s); }

}  // namespace

TEST(DetailsSweep, FacesNeverSeenMeetTheGoals) {
  std::vector<int> which;
  if (const char* sel = std::getenv("MIRRORCAP_SWEEP_FACES")) {
    std::stringstream ss(sel);
    for (std::string tok; std::getline(ss, tok, ',');) which.push_back(std::stoi(tok));
  } else {
    for (int i = 0; i < static_cast<int>(Sweep().size()); ++i) which.push_back(i);
  }
  std::vector<Figures> all;
  std::printf("face  size      skin      noise jpeg groove_px | ratio   rel    wcorr (plain) (ceil) drop   corr_med corr_p90 disc/noise bump_deg disc_vs_truth bump_vs_truth\n");
  for (int i : which) {
    const FaceSpec& spec = Sweep().at(i);
    const Rendered r = Render(spec);
    const Figures f = Measure(spec, r, i);
    all.push_back(f);
    std::printf("%4d  %4dx%-4d %-9s %5.1f %4d %9.1f | %.4f %.3f %.3f (%.3f) (%.3f) %.3f %8.2f %8.2f %10.2f %8.2f %13.2f %13.2f\n", i,
                spec.width_px, spec.height_px, SkinLabel(spec.skin), spec.noise_sigma, spec.jpeg_quality,
                f.groove_px, f.ratio, f.rel, f.wcorr, f.plain_wcorr, f.ceiling, f.drop, f.corr_med, f.corr_p90, f.disc,
                f.bump, f.disc_vs_truth, f.bump_vs_truth);
    std::fflush(stdout);
  }
  auto col = [&](double Figures::*m) {
    std::vector<double> v;
    for (const auto& f : all) v.push_back(f.*m);
    return v;
  };
  auto med = [&](double Figures::*m) { return Quantile(col(m), 0.5); };
  auto hi = [&](double Figures::*m) { const auto v = col(m); return *std::max_element(v.begin(), v.end()); };
  auto lo = [&](double Figures::*m) { const auto v = col(m); return *std::min_element(v.begin(), v.end()); };
  std::printf("median                                         | %.4f %.3f %.3f (%.3f) (%.3f) %.3f %8.2f %8.2f %10.2f %8.2f %13.2f %13.2f\n",
              med(&Figures::ratio), med(&Figures::rel), med(&Figures::wcorr), med(&Figures::plain_wcorr),
              med(&Figures::ceiling),
              med(&Figures::drop), med(&Figures::corr_med), med(&Figures::corr_p90), med(&Figures::disc),
              med(&Figures::bump), med(&Figures::disc_vs_truth), med(&Figures::bump_vs_truth));
  std::printf("worst                                          | %.4f %.3f %.3f (%.3f) (%.3f) %.3f %8.2f %8.2f %10.2f %8.2f %13.2f %13.2f\n",
              hi(&Figures::ratio), hi(&Figures::rel), lo(&Figures::wcorr), lo(&Figures::plain_wcorr),
              lo(&Figures::ceiling),
              hi(&Figures::drop), hi(&Figures::corr_med), hi(&Figures::corr_p90), hi(&Figures::disc),
              hi(&Figures::bump), hi(&Figures::disc_vs_truth), hi(&Figures::bump_vs_truth));
  if (which.size() != Sweep().size() || std::getenv("MIRRORCAP_SWEEP_SET")) return;  // print only
  // Goals met on the worst face are asserted as goals; the others are held at today's level
  // (non-regression) with the goal in the comment. (Before the dot footprints and the
  // shift-projection confidence: ratio 0.0203, rel 1.05, wcorr 0.199, drop 0.79, disc 28.7 by
  // a circle-radius metric, bump 2.4 deg; docs/details.md "Face sweep".)
  // Correspondence never worse than the plain RBF (goal, met): median and p90, every face.
  EXPECT_LT(hi(&Figures::corr_med), 1.0);
  EXPECT_LT(hi(&Figures::corr_p90), 1.0);
  // Goal ratio median error < 0.02 on every face; held at ~0.038 (face 3: noise 4, JPEG 85,
  // dark skin: the noise itself; ratio.denoise_sigma_px = 2 halves it, see the doc).
  EXPECT_LT(hi(&Figures::ratio), 0.041);
  // Goal < 0.5; held at ~1.12 (face 1: 0.9 px grooves, where even the exact correspondence
  // correlates only 0.24 with the truth).
  EXPECT_LT(hi(&Figures::rel), 1.2);
  // Goal wrinkle correlation > 0.9 on the worst face; held at ~0.26 (face 1, at its ceiling).
  EXPECT_GT(lo(&Figures::wcorr), 0.23);
  // Goal < 10 % of the face dropped as unregistered; held at ~14 % (face 3).
  EXPECT_LT(hi(&Figures::drop), 0.16);
  // Goal: filled discs differ from their surroundings by less than the noise (< 1); held at
  // ~5.1 (face 4: a dot in a wrinkle's trough, rightly darker than its ring; ~11.2 on face 11
  // before the chroma guard and the luminance fill's weights).
  EXPECT_LT(hi(&Figures::disc), 6.0);
  // Goal: no bump where a marker was; held at ~2.7 deg (face 5: a disc on a wrinkle's slope;
  // ~3.1 on face 11 before the luminance fill's weights).
  EXPECT_LT(hi(&Figures::bump), 3.0);
  // The disc figure against the marker-free truth (a real wrinkle through a dot is not
  // residue, a real wrinkle the fill erases is). Goal < 1 on the worst face; held at ~4.4
  // (face 4: dots the truth has 1-2.5 % brighter than their ring, filled up to 2 % darker;
  // face 11's luminance halo ~3.7 next; 9 of the 14 faces are over 1, docs/details.md "Face sweep").
  EXPECT_LT(hi(&Figures::disc_vs_truth), 5.0);
  // The bump against the normal map of the marker-free truth ratio, signed as bump (a disc
  // tilting more than the truth's disc does relative to its ring). Goal: no bump (< 1 deg on
  // the worst face); held at ~3.4 deg (face 5: a wrinkle in the ring the fill carries into a
  // disc the truth has flat between wrinkles).
  EXPECT_LT(hi(&Figures::bump_vs_truth), 3.8);
}
