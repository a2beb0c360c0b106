// Smoothing (zero-phase low-pass), gap filling, head-fixed frame.

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/trajectories/postprocess.h"

namespace mirrorcap {
namespace {

std::vector<double> Sine(int n, double hz, double rate, double amplitude = 1.0) {
  std::vector<double> x(n);
  for (int i = 0; i < n; ++i) x[i] = amplitude * std::sin(2 * M_PI * hz * i / rate);
  return x;
}

double Rms(const std::vector<double>& x, int from, int to) {
  double s = 0;
  for (int i = from; i < to; ++i) s += x[i] * x[i];
  return std::sqrt(s / (to - from));
}

TEST(TrajectoriesSmoothing, MinusThreeDecibelsAtTheCutOffAndZeroPhase) {
  const double rate = 100, fc = 10;
  const int n = 2000;
  // At the cut-off, the two-pass filter passes 1/sqrt(2) of the amplitude.
  const auto at_fc = ZeroPhaseLowPass(Sine(n, fc, rate), fc, rate);
  EXPECT_NEAR(Rms(at_fc, 200, 1800) / Rms(Sine(n, fc, rate), 200, 1800), 1 / std::sqrt(2.0), 0.01);
  // Well below: passes unchanged, and in phase (zero-phase: no lag at all).
  const auto slow = Sine(n, 1.0, rate);
  const auto y = ZeroPhaseLowPass(slow, fc, rate);
  double max_diff = 0;
  for (int i = 0; i < n; ++i) max_diff = std::max(max_diff, std::abs(y[i] - slow[i]));
  EXPECT_LT(max_diff, 0.01);
  // Well above: removed.
  const auto fast = ZeroPhaseLowPass(Sine(n, 40, rate), fc, rate);
  EXPECT_LT(Rms(fast, 100, 1900), 0.01);
}

TEST(TrajectoriesSmoothing, KeepsAConstantAndARampAtTheEnds) {
  std::vector<double> ramp(50);
  for (int i = 0; i < 50; ++i) ramp[i] = 100 + 0.5 * i;
  const auto y = ZeroPhaseLowPass(ramp, 6, 30);
  for (int i = 0; i < 50; ++i) EXPECT_NEAR(y[i], ramp[i], 1e-3) << i;  // 1 um: no end effect
}

Trajectories Line(int frames, int markers, double rate = 60) {
  Trajectories t;
  for (int m = 0; m < markers; ++m) t.markers.push_back(std::string("m") + std::to_string(m));
  t.views = {"front", "left", "right"};
  t.frame_count = frames;
  t.rate_hz = rate;
  t.Resize();
  for (int f = 0; f < frames; ++f)
    for (int m = 0; m < markers; ++m) {
      Point3D& p = t.at(f, m);
      p.status = PointStatus::kMeasured;
      p.why_missing = MissingReason::kNone;
      p.position_mm = Eigen::Vector3d(10 * m + 0.3 * f, 5 * std::sin(0.05 * f), 560 + m);
      p.rms_px = 0.2;
      p.views_used = 0b111;
    }
  return t;
}

void MakeMissing(Trajectories* t, int marker, int from, int to) {
  for (int f = from; f < to; ++f) t->at(f, marker) = Point3D();
}

TEST(TrajectoriesSmoothing, ReducesNoiseAndNeverBridgesAGap) {
  Trajectories t = Line(300, 2);
  const Trajectories truth = t;
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0, 0.3);
  for (Point3D& p : t.points) p.position_mm += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  MakeMissing(&t, 0, 100, 140);
  MakeMissing(&t, 1, 10, 13);  // leaves a 3-frame run (frames 10..12 missing, 0..9 valid)
  MakeMissing(&t, 1, 0, 8);    // frames 8, 9: a run of 2, too short to smooth
  const Trajectories noisy = t;
  SmoothingOptions opt;
  opt.cutoff_hz = 4;
  const SmoothingSummary s = SmoothTrajectories(&t, opt);
  EXPECT_EQ(s.runs_smoothed, 3);
  EXPECT_EQ(s.runs_too_short, 1);
  for (int f = 100; f < 140; ++f) EXPECT_FALSE(t.at(f, 0).valid()) << "gap filled at " << f;
  EXPECT_FALSE(t.at(8, 1).smoothed);
  EXPECT_EQ(t.at(8, 1).position_mm, noisy.at(8, 1).position_mm);
  double before = 0, after = 0;
  int n = 0;
  for (int f = 0; f < 300; ++f) {
    if (!t.at(f, 0).valid()) continue;
    before += (noisy.at(f, 0).position_mm - truth.at(f, 0).position_mm).squaredNorm();
    after += (t.at(f, 0).position_mm - truth.at(f, 0).position_mm).squaredNorm();
    EXPECT_TRUE(t.at(f, 0).smoothed);
    EXPECT_EQ(t.at(f, 0).status, PointStatus::kMeasured);
    ++n;
  }
  EXPECT_LT(std::sqrt(after / n), 0.5 * std::sqrt(before / n));
}

TEST(TrajectoriesSmoothing, BadCutOffIsAnInputError) {
  Trajectories t = Line(10, 1, 30);
  SmoothingOptions opt;
  opt.cutoff_hz = 15;  // = Nyquist
  EXPECT_THROW(SmoothTrajectories(&t, opt), InputError);
  opt.cutoff_hz = -1;
  EXPECT_THROW(SmoothTrajectories(&t, opt), InputError);
  t.rate_hz = 0;
  opt.cutoff_hz = 5;
  std::string why;
  EXPECT_FALSE(opt.Check(t.rate_hz, &why));
  EXPECT_NE(why.find("frame rate"), std::string::npos);
}

TEST(TrajectoriesGaps, FillsShortInnerGapsOnlyAndFlagsThem) {
  Trajectories t = Line(60, 1);
  const Trajectories truth = t;
  MakeMissing(&t, 0, 0, 3);    // leading: never filled
  MakeMissing(&t, 0, 10, 14);  // 4 frames: filled
  MakeMissing(&t, 0, 20, 30);  // 10 frames: too long
  MakeMissing(&t, 0, 55, 60);  // trailing: never filled
  t.at(12, 0).views_observed = 0b001;
  EXPECT_EQ(FillGaps(&t, 0).points_filled, 0);
  const GapFillSummary s = FillGaps(&t, 5);
  EXPECT_EQ(s.gaps_filled, 1);
  EXPECT_EQ(s.points_filled, 4);
  EXPECT_EQ(s.gaps_left, 1);
  for (int f : {0, 1, 2, 20, 25, 29, 55, 59}) EXPECT_FALSE(t.at(f, 0).valid()) << f;
  for (int f = 10; f < 14; ++f) {
    const Point3D& p = t.at(f, 0);
    EXPECT_EQ(p.status, PointStatus::kInterpolated);
    EXPECT_EQ(p.views_used, 0);
    EXPECT_FALSE(std::isfinite(p.rms_px));
    // A smooth trajectory is filled close to the truth (cubic Hermite).
    EXPECT_LT((p.position_mm - truth.at(f, 0).position_mm).norm(), 0.05) << f;
  }
  EXPECT_EQ(t.at(12, 0).views_observed, 0b001);  // what the views saw is kept
}

TEST(TrajectoriesHead, RemovesRigidHeadMotion) {
  // Head markers move rigidly with the head; an expression marker also moves on the face.
  const std::vector<Eigen::Vector3d> local = {
      {-40, -50, 0}, {40, -50, 0}, {0, -20, -30}, {0, 40, -10}, {20, 20, 5}};
  Trajectories t;
  t.markers = {"fl", "fr", "nose", "chin", "cheek"};
  t.views = {"front", "left", "right"};
  t.frame_count = 40;
  t.rate_hz = 30;
  t.Resize();
  std::vector<Eigen::Vector3d> cheek_in_head;
  for (int f = 0; f < 40; ++f) {
    const Eigen::Matrix3d R =
        (Eigen::AngleAxisd(0.01 * f, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(0.005 * f, Eigen::Vector3d::UnitX())).toRotationMatrix();
    const Eigen::Vector3d T(0.5 * f, -0.2 * f, 560 + 0.1 * f);
    for (int m = 0; m < 5; ++m) {
      Eigen::Vector3d p = local[m];
      if (m == 4) p += Eigen::Vector3d(0, 0.1 * f, 0);  // the cheek moves
      Point3D& q = t.at(f, m);
      q.status = PointStatus::kMeasured;
      q.why_missing = MissingReason::kNone;
      q.position_mm = R * p + T;
      if (m == 4) cheek_in_head.push_back(p);
    }
  }
  MakeMissing(&t, 0, 5, 6);   // one head marker missing: 3 left, still a frame
  MakeMissing(&t, 1, 7, 8);
  MakeMissing(&t, 2, 7, 8);   // two missing in frame 7: no head frame
  HeadFrameOptions opt;
  opt.markers = {"fl", "fr", "nose", "chin"};
  const HeadFrameSummary s = ToHeadFrame(&t, opt);
  EXPECT_EQ(s.reference_frame, 0);
  EXPECT_EQ(s.frames_without_head, 1);
  EXPECT_LT(s.max_fit_rms_mm, 1e-9);
  EXPECT_EQ(t.frame_name, "head:fl,fr,nose,chin");
  EXPECT_EQ(t.at(7, 4).why_missing, MissingReason::kNoHeadFrame);
  // In the head frame the cheek moves only by its own motion; the origin is the centroid of
  // the head markers at frame 0 and the axes the camera's at frame 0 (R = I there).
  const Eigen::Vector3d centroid = (local[0] + local[1] + local[2] + local[3]) / 4;
  for (int f = 0; f < 40; ++f) {
    if (f == 7) continue;
    EXPECT_LT((t.at(f, 4).position_mm - (cheek_in_head[f] - centroid)).norm(), 1e-9) << f;
  }
}

TEST(TrajectoriesHead, BadSpecsAndMarkers) {
  EXPECT_TRUE(ParseFrameSpec("camera", "--frame").empty());
  EXPECT_EQ(ParseFrameSpec("head:a,b,c", "--frame"), (std::vector<std::string>{"a", "b", "c"}));
  for (const char* bad : {"head:a,b", "head:a,,b", "head:a,b,a", "world", "head:", "Camera"}) {
    try {
      ParseFrameSpec(bad, "--frame");
      FAIL() << bad;
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()).rfind("--frame", 0), 0u) << e.what();
    }
  }
  Trajectories t = Line(5, 3);
  HeadFrameOptions opt;
  opt.markers = {"m0", "m1", "nope"};
  EXPECT_THROW(ToHeadFrame(&t, opt), InputError);
  opt.markers = {"m0", "m1", "m2"};
  MakeMissing(&t, 2, 0, 5);
  EXPECT_THROW(ToHeadFrame(&t, opt), InputError);  // no frame has all three
}

}  // namespace
}  // namespace mirrorcap
