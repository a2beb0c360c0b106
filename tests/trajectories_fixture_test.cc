// Accuracy on the simulated mirror rig (fixtures/): a chessboard take is rendered and
// calibrated with the calib module, a face take is rendered, markers are detected with the
// tracking module's detector, and the 3D points are triangulated with the CALIBRATED rig and
// compared with the renderer's ground truth. The truth is used for one thing only: to give
// each detection its marker identity (nearest projected truth centre within 2.5 px), which
// stands in for the tracker; positions come from the detector.

#include <bit>
#include <cmath>
#include <cstdio>
#include <ostream>

#include <gtest/gtest.h>

#include "calib_memory_source.h"
#include "mirrorcap/calib/calibration.h"
#include "mirrorcap/calib/target.h"
#include "mirrorcap/sim/simulator.h"
#include "mirrorcap/tracking/detector.h"
#include "mirrorcap/trajectories/calibration_uncertainty.h"
#include "mirrorcap/trajectories/triangulation.h"

namespace mirrorcap {
namespace {

struct FixtureCase {
  const char* name;
  int width, height;
  double max_rms_mm;
};
// So that ctest lists the case by name, not by its bytes.
void PrintTo(const FixtureCase& c, std::ostream* os) { *os << c.name; }

class TrajectoriesFixture : public ::testing::TestWithParam<FixtureCase> {};

struct Errors {
  double rms_mm = 0, max_mm = 0;
  int valid = 0, candidates = 0;
};

Errors Measure(const Rig& rig, const std::vector<Observation>& obs, const sim::FaceTake& take) {
  const Trajectories t =
      TriangulateTracks(rig, obs, take.labels, static_cast<int>(take.frames.size()), 30, {});
  Errors e;
  double sum2 = 0;
  for (int f = 0; f < t.frame_count; ++f)
    for (int m = 0; m < t.marker_count(); ++m) {
      const Point3D& p = t.at(f, m);
      if (std::popcount(unsigned(p.views_observed)) >= 2) ++e.candidates;
      if (!p.valid()) continue;
      const double d = (p.position_mm - take.frames[f].markers[m].center_mm).norm();
      sum2 += d * d;
      e.max_mm = std::max(e.max_mm, d);
      ++e.valid;
    }
  e.rms_mm = e.valid ? std::sqrt(sum2 / e.valid) : 0;
  return e;
}

TEST_P(TrajectoriesFixture, ThreeDErrorAgainstGroundTruthWithCalibratedRig) {
  const FixtureCase c = GetParam();
  sim::RigOptions rig_opt;
  rig_opt.width_px = c.width;
  rig_opt.height_px = c.height;
  sim::RenderOptions render;
  render.noise_sigma = 1.5;
  sim::CalibTakeOptions calib;
  calib.frames = 30;
  calib.square_mm = 15;
  const sim::CalibTake calib_take = sim::RenderCalibTake(rig_opt, render, calib);
  testutil::MemorySource source(calib_take.images);
  CalibrationOptions options;
  options.target = ParseTargetSpec("chessboard:9x6:15");
  const auto detections = DetectTargets(source, calib_take.rig.layout, options.target, 2);
  const CalibrationResult calibrated = CalibrateRig(detections, calib_take.rig.layout, options);

  sim::FaceTakeOptions face;
  face.frames = 8;
  face.dense_every = 0;
  render.seed = 2;
  const sim::FaceTake take = sim::RenderFaceTake(rig_opt, render, face);
  MarkerDetector detector(take.rig.layout, DetectorOptions{});
  std::vector<Observation> obs;
  for (size_t f = 0; f < take.images.size(); ++f) {
    const auto per_view = detector.Detect(take.images[f]);
    for (size_t v = 0; v < per_view.size(); ++v) {
      const std::string view = take.rig.layout.views[v].name;
      const int rv = take.rig.rig.ViewIndex(view);
      for (size_t m = 0; m < take.labels.size(); ++m) {
        const sim::MarkerViewTruth& truth = take.frames[f].markers[m].views[rv];
        if (truth.visibility != sim::MarkerVisibility::kVisible) continue;
        const Detection* best = nullptr;
        double best_d = 2.5;
        for (const Detection& d : per_view[v]) {
          const double dist = std::hypot(d.u_px - truth.center_px.x, d.v_px - truth.center_px.y);
          if (dist < best_d) best_d = dist, best = &d;
        }
        if (best == nullptr || best->partial) continue;
        obs.push_back({static_cast<int>(f), view, take.labels[m], best->u_px, best->v_px,
                       TrackStatus::kTracked});
      }
    }
  }
  const Errors est = Measure(calibrated.rig, obs, take);
  const Errors gt = Measure(take.rig.rig, obs, take);
  std::printf("[%s] calibrated rig (RMS %.3f px): 3D RMS %.3f mm, max %.3f mm, %d of %d points "
              "valid | ground-truth rig: 3D RMS %.3f mm, max %.3f mm, %d valid\n",
              c.name, calibrated.rms_px.at("all"), est.rms_mm, est.max_mm, est.valid,
              est.candidates, gt.rms_mm, gt.max_mm, gt.valid);
  EXPECT_GT(est.valid, 0.8 * est.candidates);
  EXPECT_LT(est.rms_mm, c.max_rms_mm);
  EXPECT_LT(est.max_mm, 1.5);  // every point reported valid

  // The calibration's own uncertainty at the points (from its stddev) against what this
  // calibration's error does: the same observations through the calibrated and the true rig.
  const int nf = static_cast<int>(take.frames.size());
  const Trajectories t_est = TriangulateTracks(calibrated.rig, obs, take.labels, nf, 30, {});
  const Trajectories t_gt = TriangulateTracks(take.rig.rig, obs, take.labels, nf, 30, {});
  const CalibrationUncertainty u = EstimateCalibrationUncertainty(calibrated.rig, calibrated.rig.stddev, t_est);
  ASSERT_TRUE(u.available()) << "the calibrated rig carries its stddev";
  double sum2 = 0;
  int n = 0;
  for (size_t i = 0; i < t_est.points.size(); ++i)
    if (t_est.points[i].status == PointStatus::kMeasured && t_gt.points[i].status == PointStatus::kMeasured)
      sum2 += (t_est.points[i].position_mm - t_gt.points[i].position_mm).squaredNorm(), ++n;
  const double from_calibration_mm = std::sqrt(sum2 / std::max(1, n));
  std::printf("[%s] %s | the calibration's actual effect: RMS %.3f mm over %d points\n", c.name,
              DescribeCalibrationUncertainty(u).c_str(), from_calibration_mm, n);
  // One calibration is one draw: its effect is of the order the deviations say, never far
  // beyond it (an over-confident stddev would claim sub-0.1 mm where the rig is 1 mm off).
  EXPECT_GT(u.median_mm, 0.0);
  EXPECT_LT(from_calibration_mm, 5 * u.p95_mm);
}

INSTANTIATE_TEST_SUITE_P(Sizes, TrajectoriesFixture,
                         ::testing::Values(FixtureCase{"hd1280x720", 1280, 720, 0.3},
                                           FixtureCase{"sd720x480", 720, 480, 0.6}),
                         [](const auto& info) { return std::string(info.param.name).substr(0, 2); });

}  // namespace
}  // namespace mirrorcap
