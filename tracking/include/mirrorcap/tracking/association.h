#pragma once
// Identity across views with the calibrated rig's reflection model.
//
// A pixel of view `v` defines a physical ray: the camera ray of that pixel, reflected across
// the mirror plane for a mirror view (the reflection is its own inverse). The epipolar curve
// of a front-view marker in a mirror view is the projection of that ray's points (a curve,
// not a line, because of lens distortion). Association of the neutral frame's detections pairs
// each front marker with at most one detection per mirror view: candidates within the
// epipolar tolerance whose triangulated point lies at a plausible depth on the camera's side
// of the mirror, solved as a gated assignment on the squared reprojection error; a pair with a
// second candidate (for either side) nearly as consistent is reported as ambiguous, because
// markers near one epipolar curve cannot be told apart by geometry alone.
// Thread-safety: free functions, reentrant.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

#include "mirrorcap/calib/rig.h"

namespace mirrorcap {

struct Ray3d {
  Eigen::Vector3d origin_mm = Eigen::Vector3d::Zero();  // camera frame
  Eigen::Vector3d dir = Eigen::Vector3d::UnitZ();       // unit, pointing into the scene
};

// The physical ray seen at full-image pixel `px` in view `view` of `rig`.
Ray3d PixelRay3d(const Rig& rig, int view, cv::Point2d px);
// The same for many pixels at once (one undistortion call: much cheaper per pixel).
std::vector<Ray3d> PixelRays3d(const Rig& rig, int view, const std::vector<cv::Point2d>& px);

// Projections into view `to_view` of the points of the ray of `px` in `from_view` at camera
// depths (z of the unreflected ray point) from `near_mm` to `far_mm`; points behind the
// (virtual) camera are skipped. For drawing, and for DistanceToCurve.
std::vector<cv::Point2d> EpipolarCurve(const Rig& rig, int from_view, cv::Point2d px,
                                       int to_view, double near_mm = 150,
                                       double far_mm = 2000, int samples = 96);
double DistanceToCurve(const std::vector<cv::Point2d>& curve, cv::Point2d p);  // px

// Least-squares (midpoint) intersection of two or more rays; nullopt if they are parallel.
std::optional<Eigen::Vector3d> TriangulateRays(const std::vector<Ray3d>& rays);

// Triangulates a marker from its pixels in two or more views; also returns the largest
// reprojection error over those views (px).
struct Triangulation {
  Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();
  double max_error_px = 0;
};
std::optional<Triangulation> TriangulatePixels(const Rig& rig, const std::vector<int>& views,
                                               const std::vector<cv::Point2d>& pixels);

struct AssociationOptions {
  double epipolar_tol_px = 1.5;   // largest reprojection error of a front/mirror pair, px
  double near_mm = 150;           // nearest plausible marker depth, mm
  double far_mm = 3000;           // farthest plausible marker depth, mm
  double ambiguity_margin_px = 0.5;  // a second candidate whose reprojection error is within
                                     // this of the chosen one makes the pair ambiguous, px
  double surface_tol_mm = 10;     // with an expected position (the surface the neighbouring
                                  // markers describe): pairs whose point lies farther than this
                                  // from it are not candidates, mm
  bool Check(std::string* why) const;
};

// A possible partner of a front pixel in a mirror view.
struct PairCandidate {
  int mirror = -1;                                   // index into the mirror pixels
  double err_px = 0;                                 // larger of the two reprojection errors
  Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();  // the pair's triangulated point
};

// Per front pixel, every mirror pixel within the epipolar tolerance whose pair triangulates at
// a plausible depth on the camera's side of the mirror.
std::vector<std::vector<PairCandidate>> FindPairCandidates(
    const Rig& rig, int front_view, const std::vector<cv::Point2d>& front, int mirror_view,
    const std::vector<cv::Point2d>& mirror, const AssociationOptions& options);
// The same with the pixels' rays already at hand (PixelRays3d), for callers that pair many
// front pixels with one frame's mirror detections.
std::vector<std::vector<PairCandidate>> FindPairCandidates(
    const Rig& rig, int front_view, const std::vector<cv::Point2d>& front,
    const std::vector<Ray3d>& front_rays, int mirror_view, const std::vector<cv::Point2d>& mirror,
    const std::vector<Ray3d>& mirror_rays, const AssociationOptions& options);

// Result of associating one mirror view with the front view.
struct ViewAssociation {
  std::vector<int> front_to_mirror;  // per front detection: mirror detection index or -1
  std::vector<Eigen::Vector3d> point_mm;  // per front detection: the pair's triangulated point
                                          // (camera frame; where front_to_mirror >= 0)
  std::vector<bool> ambiguous;       // per front detection: a close second candidate exists
  std::vector<int> unmatched_mirror; // mirror detections with no front partner
};

// Pairs `front` pixels (view `front_view`) with `mirror` pixels (view `mirror_view`).
// `expected_mm`, if not empty, holds per front pixel where its marker is expected in 3D (or
// nullopt): candidates must then lie within surface_tol_mm of it, and the cost and the
// ambiguity test weigh the distance to it as well as the reprojection error, so that two
// detections on one epipolar curve are told apart by depth.
ViewAssociation AssociateViews(const Rig& rig, int front_view,
                               const std::vector<cv::Point2d>& front, int mirror_view,
                               const std::vector<cv::Point2d>& mirror,
                               const AssociationOptions& options,
                               const std::vector<std::optional<Eigen::Vector3d>>& expected_mm = {});

}  // namespace mirrorcap
