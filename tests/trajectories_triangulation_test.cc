// Triangulation with the reflection model, on synthetic points projected with the Rig model.

#include <bit>
#include <cmath>
#include <random>

#include <ceres/ceres.h>
#include <ceres/gradient_checker.h>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/trajectories/reconstruct.h"
#include "mirrorcap/trajectories/triangulation.h"
#include "reprojection_residual.h"
#include "trajectories_synthetic.h"

namespace mirrorcap {
namespace {

using testing::FacePoints;
using testing::InImage;
using testing::MakeRig;
using testing::MarkerName;

std::vector<ViewObservation> Observe(const Rig& rig, const Eigen::Vector3d& X, double sigma_px,
                                     std::mt19937* rng) {
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<ViewObservation> obs;
  for (int v = 0; v < static_cast<int>(rig.views.size()); ++v) {
    auto uv = rig.Project(v, X);
    if (!uv || !InImage(rig, *uv)) continue;
    Eigen::Vector2d n(noise(*rng), noise(*rng));
    obs.push_back({v, *uv + sigma_px * n});
  }
  return obs;
}

TEST(TrajectoriesTriangulation, RigSeesFacePointsInAllThreeViews) {
  const Rig rig = MakeRig();
  std::mt19937 rng(1);
  int three = 0;
  for (const Eigen::Vector3d& X : FacePoints(200, 3)) three += Observe(rig, X, 0, &rng).size() == 3;
  EXPECT_GT(three, 190);
}

TEST(TrajectoriesTriangulation, ExactObservationsGiveExactPoints) {
  const Rig rig = MakeRig();
  std::mt19937 rng(2);
  for (const Eigen::Vector3d& X : FacePoints(50, 4)) {
    const auto obs = Observe(rig, X, 0.0, &rng);
    ASSERT_GE(obs.size(), 2u);
    const Point3D p = TriangulatePoint(rig, obs, {});
    ASSERT_EQ(p.status, PointStatus::kMeasured);
    EXPECT_LT((p.position_mm - X).norm(), 1e-6);
    EXPECT_LT(p.rms_px, 1e-6);
    EXPECT_EQ(p.views_rejected, 0);
  }
}

TEST(TrajectoriesTriangulation, LinearEstimateIsCloseAndRefinementExact) {
  // The linear estimate intersects undistorted rays; it must already be close (< 0.5 mm) for
  // exact data, so that LM starts in the right basin.
  const Rig rig = MakeRig();
  std::mt19937 rng(3);
  for (const Eigen::Vector3d& X : FacePoints(50, 5)) {
    const auto obs = Observe(rig, X, 0.0, &rng);
    Eigen::Vector3d lin;
    ASSERT_TRUE(TriangulateLinear(rig, obs, &lin));
    EXPECT_LT((lin - X).norm(), 0.5);
  }
}

struct NoiseCase {
  int width, height;
  double sigma_px;
  double max_rms_mm;
};

class TrajectoriesNoise : public ::testing::TestWithParam<NoiseCase> {};

TEST_P(TrajectoriesNoise, AccuracyAgainstTruth) {
  const NoiseCase c = GetParam();
  const Rig rig = MakeRig(c.width, c.height);
  std::mt19937 rng(7);
  double sum2 = 0, worst = 0;
  int n = 0;
  for (const Eigen::Vector3d& X : FacePoints(400, 11)) {
    const Point3D p = TriangulatePoint(rig, Observe(rig, X, c.sigma_px, &rng), {});
    ASSERT_EQ(p.status, PointStatus::kMeasured);
    const double e = (p.position_mm - X).norm();
    sum2 += e * e;
    worst = std::max(worst, e);
    ++n;
    // The per-view residuals are kept and consistent with the RMS.
    double r2 = 0;
    int used = 0;
    for (int v = 0; v < 3; ++v) {
      if (!((p.views_used >> v) & 1)) continue;
      ASSERT_TRUE(std::isfinite(p.residual_px[v]));
      r2 += double(p.residual_px[v]) * p.residual_px[v];
      ++used;
    }
    EXPECT_NEAR(std::sqrt(r2 / used), p.rms_px, 1e-5);
  }
  const double rms = std::sqrt(sum2 / n);
  RecordProperty("rms_mm", std::to_string(rms));
  EXPECT_LT(rms, c.max_rms_mm) << "3D RMS error " << rms << " mm";
  EXPECT_LT(worst, 4 * c.max_rms_mm) << "worst error " << worst << " mm";
}

INSTANTIATE_TEST_SUITE_P(Sizes, TrajectoriesNoise,
                         ::testing::Values(NoiseCase{1280, 720, 0.2, 0.18},
                                           NoiseCase{720, 480, 0.2, 0.3},
                                           NoiseCase{1280, 720, 0.5, 0.42}));

TEST(TrajectoriesTriangulation, DisagreeingViewIsRejectedNotAveraged) {
  const Rig rig = MakeRig();
  std::mt19937 rng(9);
  int rejected_right = 0;
  const auto points = FacePoints(100, 13);
  for (size_t i = 0; i < points.size(); ++i) {
    auto obs = Observe(rig, points[i], 0.1, &rng);
    ASSERT_EQ(obs.size(), 3u);
    const int bad = static_cast<int>(i % 3);
    obs[bad].uv_px += Eigen::Vector2d(12.0, -7.0);  // a wrong blob in one view
    const Point3D p = TriangulatePoint(rig, obs, {});
    ASSERT_EQ(p.status, PointStatus::kMeasured);
    EXPECT_EQ(p.views_rejected, 1 << bad);
    EXPECT_EQ(p.views_used, 0b111 & ~(1 << bad));
    EXPECT_GT(p.residual_px[bad], 5.0f);  // residual of the rejected view is kept
    EXPECT_LT((p.position_mm - points[i]).norm(), 0.5);
    rejected_right += bad == 2;
  }
  EXPECT_GT(rejected_right, 30);
}

TEST(TrajectoriesTriangulation, WithoutRejectionTheOutlierMakesThePointMissing) {
  const Rig rig = MakeRig();
  std::mt19937 rng(10);
  auto obs = Observe(rig, FacePoints(1, 1)[0], 0.0, &rng);
  obs[1].uv_px.x() += 15;
  TriangulationOptions opt;
  opt.reject_outlier_views = false;
  const Point3D p = TriangulatePoint(rig, obs, opt);
  EXPECT_EQ(p.status, PointStatus::kMissing);
  EXPECT_EQ(p.why_missing, MissingReason::kInconsistent);
}

TEST(TrajectoriesTriangulation, TwoDisagreeingViewsGiveMissingNotAGuess) {
  const Rig rig = MakeRig();
  std::mt19937 rng(11);
  auto obs = Observe(rig, FacePoints(1, 2)[0], 0.0, &rng);
  obs.pop_back();
  obs[0].uv_px.y() += 10;  // vertical error: off the epipolar line
  const Point3D p = TriangulatePoint(rig, obs, {});
  EXPECT_EQ(p.status, PointStatus::kMissing);
  EXPECT_EQ(p.why_missing, MissingReason::kInconsistent);
  EXPECT_FALSE(p.position_mm.allFinite());
}

TEST(TrajectoriesTriangulation, SingleViewIsMissingNotInvented) {
  const Rig rig = MakeRig();
  std::mt19937 rng(12);
  auto obs = Observe(rig, FacePoints(1, 3)[0], 0.0, &rng);
  obs.resize(1);
  const Point3D p = TriangulatePoint(rig, obs, {});
  EXPECT_EQ(p.status, PointStatus::kMissing);
  EXPECT_EQ(p.why_missing, MissingReason::kSingleView);
  EXPECT_EQ(p.views_observed, 1);
  EXPECT_EQ(TriangulatePoint(rig, {}, {}).why_missing, MissingReason::kNotSeen);
}

TEST(TrajectoriesTriangulation, TwoViewsOfTheSameCameraArePoorGeometry) {
  // Two "views" that are the same real camera see the point along one ray.
  Rig rig = MakeRig();
  rig.views[1] = {"front2", false, std::nullopt};
  const Eigen::Vector3d X(10, 5, 560);
  const Eigen::Vector2d uv = *rig.Project(0, X);
  const Point3D p = TriangulatePoint(rig, {{0, uv}, {1, uv}}, {});
  EXPECT_EQ(p.why_missing, MissingReason::kPoorGeometry);
}

TEST(TrajectoriesTriangulation, CeresSolverAndBuiltInLmAgree) {
  const Rig rig = MakeRig();
  std::mt19937 rng(14);
  TriangulationOptions ceres_opt;
  ceres_opt.use_ceres_solver = true;
  for (const Eigen::Vector3d& X : FacePoints(30, 15)) {
    const auto obs = Observe(rig, X, 0.3, &rng);
    const Point3D a = TriangulatePoint(rig, obs, {});
    const Point3D b = TriangulatePoint(rig, obs, ceres_opt);
    ASSERT_TRUE(a.valid() && b.valid());
    EXPECT_LT((a.position_mm - b.position_mm).norm(), 1e-6);
    EXPECT_NEAR(a.rms_px, b.rms_px, 1e-8);
  }
}

TEST(TrajectoriesTriangulation, ResidualFunctorMatchesNumericDerivatives) {
  const Rig rig = MakeRig();
  const auto intr = rig.camera.Packed();
  for (int v = 0; v < 3; ++v) {
    double normal[3] = {0, 0, 0};
    double d = 0;
    if (rig.views[v].mirror) {
      for (int k = 0; k < 3; ++k) normal[k] = rig.views[v].plane->normal[k];
      d = rig.views[v].plane->d_mm;
    }
    const internal::ReprojectionResidual functor(intr.data(), rig.views[v].mirror ? normal : nullptr,
                                                 d, 600.0, 300.0);
    ceres::AutoDiffCostFunction<internal::ReprojectionResidual, 2, 3> cost(
        new internal::ReprojectionResidual(functor));
    ceres::NumericDiffOptions numeric;
    const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
    ceres::GradientChecker checker(&cost, no_manifolds, numeric);
    for (const Eigen::Vector3d& X : FacePoints(10, 20 + v)) {
      const double* params[] = {X.data()};
      ceres::GradientChecker::ProbeResults results;
      EXPECT_TRUE(checker.Probe(params, 1e-7, &results)) << results.error_log;
    }
  }
}

TEST(TrajectoriesTriangulation, BadInputs) {
  Rig rig = MakeRig();
  EXPECT_THROW(TriangulatePoint(rig, {{5, {1, 1}}}, {}), InputError);
  EXPECT_THROW(TriangulatePoint(rig, {{0, {1, 1}}, {0, {2, 2}}}, {}), InputError);
  TriangulationOptions bad;
  bad.max_residual_px = -1;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("max_residual_px"), std::string::npos);
  EXPECT_THROW(TriangulateTracks(rig, {}, {}, 1, 30, bad), InputError);
  for (int i = 0; i < 6; ++i) rig.views.push_back({std::string("v") + std::to_string(i), false, std::nullopt});
  EXPECT_THROW(TriangulateTracks(rig, {}, {}, 1, 30, {}), InputError);  // 9 views > 7
}

// --- TriangulateTracks and Reconstruct on a synthetic take -------------------------------

std::vector<Observation> TakeObservations(const Rig& rig,
                                          const std::vector<std::vector<Eigen::Vector3d>>& truth,
                                          double sigma_px, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma_px);
  std::vector<Observation> obs;
  for (size_t f = 0; f < truth.size(); ++f)
    for (size_t m = 0; m < truth[f].size(); ++m)
      for (int v = 0; v < 3; ++v) {
        auto uv = rig.Project(v, truth[f][m]);
        if (!uv || !InImage(rig, *uv)) continue;
        Observation o;
        o.frame = static_cast<int>(f);
        o.view = rig.views[v].name;
        o.marker = MarkerName(static_cast<int>(m));
        o.u_px = uv->x() + noise(rng);
        o.v_px = uv->y() + noise(rng);
        obs.push_back(o);
      }
  return obs;
}

std::vector<std::vector<Eigen::Vector3d>> MovingTake(int frames, int markers) {
  const auto base = FacePoints(markers, 31);
  std::vector<std::vector<Eigen::Vector3d>> truth(frames);
  for (int f = 0; f < frames; ++f)
    for (const Eigen::Vector3d& p : base)
      truth[f].push_back(p + Eigen::Vector3d(3 * std::sin(0.2 * f), 2 * std::cos(0.1 * f), f * 0.05));
  return truth;
}

TEST(TrajectoriesTracks, TakeWithStatusesOutliersAndUnknowns) {
  const Rig rig = MakeRig();
  const auto truth = MovingTake(20, 12);
  auto obs = TakeObservations(rig, truth, 0.15, 3);
  // Marker m0 occluded everywhere but the front; m1's left view lost in frames 5..9; one
  // outlier in m2 frame 3 view right; an unknown view name and a status the tracker flagged.
  std::vector<Observation> edited;
  for (Observation o : obs) {
    if (o.marker == "m0" && o.view != "front") o.status = TrackStatus::kOccluded;
    if (o.marker == "m1" && o.view == "left" && o.frame >= 5 && o.frame < 10)
      o.status = TrackStatus::kLost;
    if (o.marker == "m2" && o.view == "right" && o.frame == 3) o.u_px += 20;
    if (o.marker == "m3" && o.frame == 4) o.status = TrackStatus::kPredicted;
    edited.push_back(o);
  }
  Observation stray;
  stray.view = "top";
  stray.marker = "m4";
  edited.push_back(stray);

  TriangulationSummary sum;
  const Trajectories t = TriangulateTracks(rig, edited, {}, 0, 30.0, {}, &sum);
  ASSERT_EQ(t.frame_count, 20);
  ASSERT_EQ(t.marker_count(), 12);
  EXPECT_EQ(t.views, (std::vector<std::string>{"front", "left", "right"}));
  EXPECT_EQ(sum.observations_ignored, 1 + 20 * 2 + 5 + 3);
  const int m0 = t.MarkerIndex("m0");
  for (int f = 0; f < 20; ++f) EXPECT_EQ(t.at(f, m0).why_missing, MissingReason::kSingleView);
  const int m1 = t.MarkerIndex("m1");
  for (int f = 5; f < 10; ++f) {
    EXPECT_EQ(t.at(f, m1).views_used, 0b101);  // front + right
    EXPECT_TRUE(t.at(f, m1).valid());
  }
  const int m2 = t.MarkerIndex("m2");
  EXPECT_EQ(t.at(3, m2).views_rejected, 0b100);
  EXPECT_EQ(sum.views_rejected, 1);
  const int m3 = t.MarkerIndex("m3");
  EXPECT_EQ(std::popcount(unsigned(t.at(4, m3).views_observed)), 0);
  EXPECT_EQ(t.at(4, m3).why_missing, MissingReason::kNotSeen);

  double sum2 = 0, worst = 0;
  int n = 0;
  for (int f = 0; f < 20; ++f)
    for (int m = 0; m < 12; ++m) {
      const Point3D& p = t.at(f, t.MarkerIndex(MarkerName(m)));
      if (!p.valid()) continue;
      const double e = (p.position_mm - truth[f][m]).norm();
      sum2 += e * e;
      worst = std::max(worst, e);
      ++n;
    }
  EXPECT_EQ(n, sum.points_measured);
  EXPECT_EQ(n, 20 * 12 - 20 - 1);
  EXPECT_LT(std::sqrt(sum2 / n), 0.15);
  EXPECT_LT(worst, 0.6);

  const auto quality = ComputeMarkerQuality(t);
  EXPECT_EQ(quality[m0].frames_measured, 0);
  EXPECT_EQ(quality[m0].frames_single_view, 20);
  EXPECT_DOUBLE_EQ(quality[m1].share_measured, 1.0);
  EXPECT_EQ(quality[m2].views_rejected, 1);
  EXPECT_NEAR(quality[m3].share_measured, 19.0 / 20, 1e-12);
}

TEST(TrajectoriesTracks, InterpolatedTwoDPointsOnlyWhenAsked) {
  const Rig rig = MakeRig();
  auto obs = TakeObservations(rig, MovingTake(3, 2), 0.0, 4);
  for (Observation& o : obs) o.status = TrackStatus::kInterpolated;
  EXPECT_EQ(TriangulateTracks(rig, obs, {}, 0, 30, {}).at(0, 0).why_missing,
            MissingReason::kNotSeen);
  TriangulationOptions opt;
  opt.use_interpolated_2d = true;
  EXPECT_TRUE(TriangulateTracks(rig, obs, {}, 0, 30, opt).at(0, 0).valid());
}

TEST(TrajectoriesReconstruct, BadInputsAreClearErrors) {
  const Rig rig = MakeRig();
  ReconstructInput in;
  in.rig = rig;
  in.input_size = {720, 480};
  in.rate_hz = 30;
  in.context = "session /x";
  in.observations = TakeObservations(rig, MovingTake(3, 2), 0.0, 5);
  try {
    Reconstruct(in, {});
    FAIL() << "size mismatch not caught";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("1280x720"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("720x480"), std::string::npos) << e.what();
  }
  in.input_size = rig.image_size;
  auto front_only = in;
  std::erase_if(front_only.observations, [](const Observation& o) { return o.view != "front"; });
  try {
    Reconstruct(front_only, {});
    FAIL() << "single-view take not caught";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("two views"), std::string::npos) << e.what();
  }
  ReconstructOptions opt;
  opt.smooth_hz = 20;  // above Nyquist of 30 fps
  EXPECT_THROW(Reconstruct(in, opt), InputError);
  opt.smooth_hz = 0;
  opt.head_markers = {"m0", "m1"};
  EXPECT_THROW(Reconstruct(in, opt), InputError);
  // A rig from another session: views disagree everywhere, nothing usable.
  ReconstructInput wrong = in;
  // Mirrors tilted about the horizontal axis: the mirror views' rays leave their epipolar
  // planes, so no two views agree.
  const Eigen::AngleAxisd tilt_left(6.0 * M_PI / 180, Eigen::Vector3d::UnitX());
  const Eigen::AngleAxisd tilt_right(-6.0 * M_PI / 180, Eigen::Vector3d::UnitX());
  wrong.rig.views[1].plane->normal = tilt_left * wrong.rig.views[1].plane->normal;
  wrong.rig.views[2].plane->normal = tilt_right * wrong.rig.views[2].plane->normal;
  const ReconstructResult r = Reconstruct(wrong, {});
  EXPECT_FALSE(r.IsUsable());
  EXPECT_EQ(r.termination, ReconstructTermination::kNoValidPoints);
  EXPECT_NE(r.message.find("rig"), std::string::npos);
  EXPECT_TRUE(Reconstruct(in, {}).IsUsable());
}

}  // namespace
}  // namespace mirrorcap
