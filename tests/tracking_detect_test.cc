// Marker colours and detection: parsing (and its errors), the click helper, centre accuracy
// against exact synthetic truth compared with a plain intensity-weighted centroid, and on
// chroma-subsampled (4:2:0, JPEG) copies of the frames.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/detector.h"
#include "mirrorcap/tracking/marker_color.h"
#include "tracking_synth.h"

using namespace mirrorcap;

namespace {

struct Errors {
  std::vector<double> err;
  int truth = 0, found = 0;
  double Median() const {
    auto e = err;
    std::nth_element(e.begin(), e.begin() + e.size() / 2, e.end());
    return e[e.size() / 2];
  }
  double Rms() const {
    double s = 0;
    for (double x : err) s += x * x;
    return std::sqrt(s / err.size());
  }
};

// Recall and centre error of `det` on frames f = 0.. (scene time 3 f) made by `frame_of`.
template <typename FrameOf>
Errors MeasureWith(const synth::SynthScene& scene, MarkerDetector& det, int frames,
                   FrameOf frame_of) {
  Errors e;
  for (int f = 0; f < frames; ++f) {
    const double t = f * 3.0;
    const cv::Mat img = frame_of(t, f);
    const auto truth = scene.Truth(t);
    const auto dets = det.Detect(img);
    for (size_t v = 0; v < scene.layout.views.size(); ++v) {
      for (size_t k = 0; k < scene.dirs.size(); ++k) {
        if (!truth.visible[v][k]) continue;
        ++e.truth;
        const cv::Point2d p = truth.px[v][k];
        double best = 1e9;
        for (const Detection& d : dets[v]) best = std::min(best, std::hypot(d.u_px - p.x, d.v_px - p.y));
        if (best < 1.5) {
          ++e.found;
          e.err.push_back(best);
        }
      }
    }
  }
  return e;
}

Errors Measure(const synth::SynthScene& scene, CentroidMethod method, int frames) {
  DetectorOptions opt;
  opt.centroid = method;
  MarkerDetector det(scene.layout, opt);
  return MeasureWith(scene, det, frames,
                     [&](double t, int f) { return scene.Render(t, static_cast<unsigned>(f)); });
}

// What a video decoder gives for a 4:2:0 stream without quantisation: the chroma (YCrCb)
// averaged over 2x2 blocks and brought back bilinearly; luma untouched.
cv::Mat ChromaSubsampled(const cv::Mat& bgr) {
  cv::Mat ycc;
  cv::cvtColor(bgr, ycc, cv::COLOR_BGR2YCrCb);
  std::vector<cv::Mat> ch;
  cv::split(ycc, ch);
  for (int c : {1, 2}) {
    cv::Mat half;
    cv::resize(ch[c], half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    cv::resize(half, ch[c], bgr.size(), 0, 0, cv::INTER_LINEAR);
  }
  cv::merge(ch, ycc);
  cv::Mat out;
  cv::cvtColor(ycc, out, cv::COLOR_YCrCb2BGR);
  return out;
}

// A JPEG round trip (libjpeg's default 4:2:0 chroma, then quantisation): an MJPEG frame.
cv::Mat JpegCopy(const cv::Mat& bgr, int quality) {
  std::vector<uchar> buf;
  cv::imencode(".jpg", bgr, buf, {cv::IMWRITE_JPEG_QUALITY, quality});
  return cv::imdecode(buf, cv::IMREAD_COLOR);
}

}  // namespace

TEST(MarkerColor, NamesAndHsvForms) {
  for (const std::string& n : MarkerColorNames()) {
    HsvRange r = ParseMarkerColor(n, "--marker-color");
    std::string why;
    EXPECT_TRUE(r.Check(&why)) << n << ": " << why;
  }
  HsvRange g = ParseMarkerColor("Green", "x");
  EXPECT_TRUE(g.ContainsBgr({30, 184, 36}));    // the fixture's green marker
  EXPECT_FALSE(g.ContainsBgr({128, 158, 217}));  // skin
  EXPECT_FALSE(g.ContainsBgr({40, 40, 40}));     // mirror frame
  HsvRange red = ParseMarkerColor("hsv:340-20,40-100,15-100", "x");
  EXPECT_TRUE(red.ContainsBgr({20, 10, 200}));
  EXPECT_FALSE(red.ContainsBgr({20, 200, 20}));
  EXPECT_EQ(ParseMarkerColor(red.ToString(), "x").ToString(), red.ToString());
}

TEST(MarkerColor, RejectsBadText) {
  for (const char* bad : {"chartreuse", "hsv:", "hsv:10-20,30-40", "hsv:10-20,30-40,50",
                          "hsv:10-20,50-40,10-100", "hsv:a-b,1-2,3-4", "hsv:0-400,10-100,10-100",
                          "hsv:10-10,10-100,10-100"}) {
    try {
      ParseMarkerColor(bad, "--marker-color");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--marker-color"), std::string::npos) << e.what();
    }
  }
}

TEST(MarkerColor, ProposesRangeFromClickedMarker) {
  synth::SynthScene scene(20, true);
  const cv::Mat img = scene.Render(0, 1);
  const auto truth = scene.Truth(0);
  const int front = scene.layout.ViewIndex("front");
  int k = 0;
  while (!truth.visible[front][k]) ++k;
  // Click 2 px off the centre: the helper starts from the most saturated pixel nearby.
  ColorProposal p = ProposeMarkerColor(img, truth.px[front][k] + cv::Point2d(2, 1));
  ASSERT_TRUE(p.ok) << p.message;
  EXPECT_NEAR(p.hue_deg, 118, 8);
  // The proposal finds (nearly) all visible markers, like the named colour does.
  DetectorOptions opt;
  opt.color = p.range;
  MarkerDetector det(scene.layout, opt);
  const auto dets = det.Detect(img);
  int visible = 0, found = 0;
  for (size_t v = 0; v < dets.size(); ++v)
    for (size_t i = 0; i < scene.dirs.size(); ++i) {
      if (!truth.visible[v][i]) continue;
      ++visible;
      for (const Detection& d : dets[v])
        if (std::hypot(d.u_px - truth.px[v][i].x, d.v_px - truth.px[v][i].y) < 1.5) { ++found; break; }
    }
  EXPECT_EQ(found, visible);
  // On skin or outside the image it says no.
  EXPECT_FALSE(ProposeMarkerColor(img, {-5, 3}).ok);
  EXPECT_FALSE(ProposeMarkerColor(img, {640, 700}, 3).ok);
}

TEST(Detector, RejectsBadOptions) {
  synth::SynthScene scene(5, true);
  DetectorOptions o;
  o.min_area_px = 0;
  EXPECT_THROW(MarkerDetector(scene.layout, o), InputError);
  o = {};
  o.min_roundness = 2;
  EXPECT_THROW(MarkerDetector(scene.layout, o), InputError);
  o = {};
  MarkerDetector det(scene.layout, o);
  EXPECT_THROW(det.Detect(cv::Mat(100, 100, CV_8UC3)), InputError);
  EXPECT_THROW(det.Detect(cv::Mat(720, 1280, CV_8UC1)), InputError);
}

TEST(Detector, SubPixelCentresBeatPlainCentroid) {
  synth::SynthScene scene(60, true);
  const Errors cov = Measure(scene, CentroidMethod::kCoverage, 6);
  const Errors plain = Measure(scene, CentroidMethod::kIntensity, 6);
  ASSERT_GT(cov.truth, 200);
  std::printf("[ figures ] coverage-weighted: median %.3f px, RMS %.3f px, recall %d/%d\n",
              cov.Median(), cov.Rms(), cov.found, cov.truth);
  std::printf("[ figures ] plain intensity-weighted centroid: median %.3f px, RMS %.3f px, recall %d/%d\n",
              plain.Median(), plain.Rms(), plain.found, plain.truth);
  EXPECT_GE(cov.found, 0.99 * cov.truth);
  EXPECT_LT(cov.Median(), 0.15);
  EXPECT_LT(cov.Rms(), 0.25);
  EXPECT_LT(cov.Median(), plain.Median());
}

TEST(Detector, PartialAtViewBorderAndSnap) {
  synth::SynthScene scene(60, true);
  const cv::Mat img = scene.Render(0, 3);
  const auto truth = scene.Truth(0);
  MarkerDetector det(scene.layout, {});
  const auto dets = det.Detect(img);
  const int front = scene.layout.ViewIndex("front");
  // Snap: a click 3 px off a visible marker returns its centre.
  int k = 0;
  while (!truth.visible[front][k]) ++k;
  auto snap = det.DetectNear(img, front, truth.px[front][k] + cv::Point2d(3, -2), 6);
  ASSERT_TRUE(snap.has_value());
  EXPECT_LT(std::hypot(snap->u_px - truth.px[front][k].x, snap->v_px - truth.px[front][k].y), 0.3);
  EXPECT_FALSE(det.DetectNear(img, front, {490, 30}, 4).has_value());
  // Any detection whose blob reaches the polygon edge is flagged partial.
  for (size_t v = 0; v < dets.size(); ++v)
    for (const Detection& d : dets[v]) {
      const auto& poly = scene.layout.views[v].polygon;
      const double edge = std::min({d.u_px - poly[0].x, poly[1].x - d.u_px, d.v_px - poly[0].y, poly[2].y - d.v_px});
      if (edge < d.minor_px - 1.0) {
        EXPECT_TRUE(d.partial) << "view " << v << " at " << d.u_px << "," << d.v_px;
      }
      if (edge > d.major_px + 3.0 && d.roundness >= DetectorOptions{}.trusted_roundness) {
        EXPECT_FALSE(d.partial) << "view " << v << " at " << d.u_px << "," << d.v_px;
      }
    }
}

// Small dots (5-6 px across) on 4:2:0 copies: the chroma keeps 2-3 samples across a dot and
// the codec smears its hue toward the skin's, so the HSV gate loses most of them; the detector
// sees on the first frame that the chroma has no fine detail (ChromaFineShare) and switches to
// the contrast score with luma centres.
TEST(Detector, ChromaSubsampledCopies) {
  synth::SynthScene scene(60, true);
  scene.marker_radius_mm = 1.4;
  constexpr int kFrames = 6;
  std::vector<cv::Mat> rendered;
  for (int f = 0; f < kFrames; ++f) rendered.push_back(scene.Render(f * 3.0, static_cast<unsigned>(f)));
  auto lossless = [&](double, int f) { return rendered.at(f); };
  auto subsampled = [&](double, int f) { return ChromaSubsampled(rendered.at(f)); };

  MarkerDetector plain(scene.layout, {});
  const Errors e0 = MeasureWith(scene, plain, kFrames, lossless);
  ASSERT_GT(e0.truth, 200);
  EXPECT_FALSE(plain.reduced_chroma());
  EXPECT_GT(plain.chroma_fine_share(), 0.55);
  std::printf("[ figures ] small dots as rendered: recall %d/%d, median %.3f px, RMS %.3f px, chroma "
              "fine share %.3f\n",
              e0.found, e0.truth, e0.Median(), e0.Rms(), plain.chroma_fine_share());
  EXPECT_GE(e0.found, 0.99 * e0.truth);
  EXPECT_LT(e0.Median(), 0.15);
  EXPECT_LT(e0.Rms(), 0.25);

  struct Copy {
    std::string name;
    std::function<cv::Mat(double, int)> make;
    double min_recall, max_median_px, max_rms_px;
    bool beats_hsv;  // the HSV gate loses the dots there: the contrast score must do better
  };
  // Tolerances: the figures measured on this scene with a margin (docs/tracking.md).
  const std::vector<Copy> copies = {
      // Unquantised 4:2:0: the gate still holds these dots (0.065 px median); the contrast
      // score, which every 4:2:0 frame gets, is within the 2D goals too (0.099 px).
      {"4:2:0", subsampled, 0.98, 0.12, 0.15, false},
      {"JPEG q75", [&](double, int f) { return JpegCopy(rendered.at(f), 75); }, 0.98, 0.25, 0.35,
       true},
      {"JPEG q50", [&](double, int f) { return JpegCopy(rendered.at(f), 50); }, 0.97, 0.45, 0.6,
       true},
  };
  for (const Copy& c : copies) {
    MarkerDetector det(scene.layout, {});
    const Errors e = MeasureWith(scene, det, kFrames, c.make);
    // The same detector settled on a lossless first frame keeps the HSV gate: what the copy
    // costs without the contrast score.
    MarkerDetector hsv(scene.layout, {});
    hsv.Detect(rendered.at(0));
    const Errors h = MeasureWith(scene, hsv, kFrames, c.make);
    std::printf("[ figures ] small dots, %s copy: recall %d/%d, median %.3f px, RMS %.3f px "
                "(contrast score %d, chroma fine share %.3f); HSV gate alone: recall %d/%d, median %.3f px, RMS %.3f px\n",
                c.name.c_str(), e.found, e.truth, e.Median(), e.Rms(), det.reduced_chroma() ? 1 : 0,
                det.chroma_fine_share(), h.found, h.truth, h.found ? h.Median() : NAN, h.found ? h.Rms() : NAN);
    // Every copy is 4:2:0: its chroma has no fine detail left for the round trip to remove.
    EXPECT_LT(det.chroma_fine_share(), 0.45) << c.name;
    EXPECT_TRUE(det.reduced_chroma()) << c.name;
    EXPECT_FALSE(hsv.reduced_chroma()) << c.name;
    EXPECT_GE(e.found, c.min_recall * e.truth) << c.name;
    EXPECT_LT(e.Median(), c.max_median_px) << c.name;
    EXPECT_LT(e.Rms(), c.max_rms_px) << c.name;
    if (c.beats_hsv) {
      EXPECT_GT(e.found, h.found) << c.name;
      EXPECT_LT(e.Median(), h.Median()) << c.name;
    }
  }
}
