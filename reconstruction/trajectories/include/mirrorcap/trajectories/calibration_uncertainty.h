#pragma once
// How far the calibration's own uncertainty moves the reconstructed points: the absolute error
// source reconstruction can estimate (issue 15). rig.json's `stddev` (1-sigma of fx, fy, cx,
// cy, k1..k3, and per mirror its normal's angle and d) is turned into millimetres at the
// face: each parameter in turn is moved by its 1-sigma and every sampled point re-triangulated
// from the pixels the nominal rig projects it to (the pixels stay, the model moves), so the
// displacement is what that parameter's error does to that point, to first order. A point's
// uncertainty is the quadrature sum over the parameters, taken as independent: rig.json keeps
// no correlations, and a mirror's tilt and offset, or fx and cx, partly cancel in a real
// calibration, so this errs high (on the simulated fixture takes 4-5x the calibration's actual
// effect: trajectories_fixture_test prints both). It agrees with a Monte Carlo over rigs drawn
// with the same independent deviations (trajectories_uncertainty_test). Thread-safety:
// reentrant.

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
  bool available() const { return points > 0; }
};

// `stddev` as Rig::stddev has it; `max_points` measured points are sampled evenly.
// Camera-frame trajectories (before a head-fixed transform).
CalibrationUncertainty EstimateCalibrationUncertainty(const Rig& rig,
                                                      const std::map<std::string, double>& stddev,
                                                      const Trajectories& trajectories,
                                                      int max_points = 2000);

// One line for a terminal: "calibration uncertainty at the points (1 sigma, ...): ...".
std::string DescribeCalibrationUncertainty(const CalibrationUncertainty& u);

}  // namespace mirrorcap
