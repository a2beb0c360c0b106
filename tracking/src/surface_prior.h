#pragma once
// Where a marker's ray meets the face, predicted from its neighbours (internal).
//
// Markers near one epipolar curve cannot be told apart by reprojection error alone, but the
// wrong pairings triangulate off the face, tens of millimetres in front of or behind the
// surface that the neighbouring markers describe (about 1 px along a mirror's epipolar curve
// is 1-2 mm of depth on a face-sized rig, and dots sit 10-20 px apart). The prior fits a plane
// to the 3D positions of the nearest markers (nearest in one view's image, robust to one or
// two wrong neighbours) and intersects a ray with it.
// Thread-safety: immutable after construction.

#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

#include "mirrorcap/tracking/association.h"

namespace mirrorcap::internal {

struct SurfaceSample {
  int marker = -1;           // identity, so that a marker is never its own neighbour
  cv::Point2d key_px;        // its pixel in the view the neighbourhood is measured in
  Eigen::Vector3d point_mm;  // its 3D position, camera frame
};

struct SurfacePrediction {
  Eigen::Vector3d point_mm;  // the ray's intersection with the local plane
  double fit_rms_mm = 0;     // how well the neighbours fit that plane
};

class SurfacePrior {
 public:
  explicit SurfacePrior(std::vector<SurfaceSample> samples, int neighbours = 12);
  int size() const { return static_cast<int>(samples_.size()); }
  // Needs at least three neighbours (other than `exclude_marker`); nullopt otherwise, or when
  // the ray misses the plane.
  std::optional<SurfacePrediction> Predict(const Ray3d& ray, cv::Point2d key_px,
                                           int exclude_marker = -1) const;

 private:
  std::vector<SurfaceSample> samples_;
  int neighbours_;
};

}  // namespace mirrorcap::internal
