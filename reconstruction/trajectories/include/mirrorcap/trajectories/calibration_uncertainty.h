#pragma once
// How far the calibration's own uncertainty moves the reconstructed points: the absolute error
// source reconstruction can estimate (issue 15). Each calibration parameter in turn is moved
// by its 1-sigma and every sampled point re-triangulated from the pixels the nominal rig
// projects it to (the pixels stay, the model moves): the displacement over the step is that
// point's derivative by the parameter. With the rig's joint covariance C (rig.json's
// `covariance`, which mirrorcap calibrate writes) a point's covariance is D C D^T, its
// correlations included; with only `stddev` the same computation runs on a covariance with no
// correlations (a normal's angle spread over the two tilts across it), which errs
// high where they partly cancel (a mirror's tilt against its offset). On the simulated fixture
// takes the covariance says 0.28 / 0.59 mm (1280x720 / 720x480) where the calibration's actual
// effect was 0.12 / 0.30 mm RMS (one calibration is one draw); the independent stddevs said
// 0.56 / 1.20 mm (trajectories_fixture_test prints them). Both paths agree with Monte Carlo
// draws from the same model (trajectories_uncertainty_test). Thread-safety: reentrant.

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/trajectories/trajectories.h"

namespace mirrorcap {

struct CalibrationUncertainty {
  int points = 0;            // measured points sampled (0: no stddev, or nothing measured)
  double median_mm = Point3D::kNaN, p95_mm = Point3D::kNaN, max_mm = Point3D::kNaN;
  // Per parameter ("fx", "left.d_mm", ...): RMS displacement over the points at its 1-sigma,
  // mm, largest first.
  std::vector<std::pair<std::string, double>> sources_mm;
  bool from_covariance = false;  // the rig's joint covariance (correlations included)
  bool available() const { return points > 0; }
};

// With the rig's joint covariance (Rig::covariance, what mirrorcap calibrate writes) the
// point's covariance is D C D^T, D the points' derivatives by each parameter (finite
// differences at its 1-sigma), correlations included; without one, `stddev` (as Rig::stddev
// has it) with the parameters taken as independent. `max_points` measured points are sampled
// evenly.
// Camera-frame trajectories (before a head-fixed transform).
CalibrationUncertainty EstimateCalibrationUncertainty(const Rig& rig,
                                                      const std::map<std::string, double>& stddev,
                                                      const Trajectories& trajectories,
                                                      int max_points = 2000);

// One line for a terminal: "calibration uncertainty at the points (1 sigma, ...): ...".
std::string DescribeCalibrationUncertainty(const CalibrationUncertainty& u);

}  // namespace mirrorcap
