#pragma once
// 3D marker trajectories: per frame and marker, a point in millimetres with how it was made
// (measured from 2+ views, interpolated in a gap, or missing and why) and its quality figures.
//
// Coordinates are millimetres in the real camera frame (x right, y down, z forward) unless
// `frame_name` says a head-fixed frame (postprocess.h). View bits follow the rig's view order
// (bit i = rig view i), at most kMaxTrajectoryViews views (the C3D camera mask has 7 bits).
// Thread-safety: value types, reentrant.

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace mirrorcap {

constexpr int kMaxTrajectoryViews = 7;

enum class PointStatus : std::uint8_t {
  kMissing,       // no position (see MissingReason)
  kMeasured,      // triangulated from two or more views that agree
  kInterpolated,  // filled in a gap on request (postprocess.h), not observed
};

enum class MissingReason : std::uint8_t {
  kNone,          // not missing
  kNotSeen,       // no usable 2D observation in any view
  kSingleView,    // seen in one view only: a point is never invented from one view
  kInconsistent,  // the views disagree and no subset of 2+ views agrees
  kPoorGeometry,  // rays nearly parallel or the point behind a (virtual) camera
  kNoHeadFrame,   // fewer than 3 head markers in this frame (head-fixed output only)
};

const char* PointStatusName(PointStatus status);      // missing, measured, interpolated
const char* MissingReasonName(MissingReason reason);  // none, not_seen, single_view, ...

struct Point3D {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  Eigen::Vector3d position_mm{kNaN, kNaN, kNaN};
  PointStatus status = PointStatus::kMissing;
  MissingReason why_missing = MissingReason::kNotSeen;
  double rms_px = kNaN;  // RMS reprojection error over the views used, px (measured only)
  double rms_mm = kNaN;  // rms_px scaled to mm at the point's depth in those views
  std::uint8_t views_observed = 0;  // views with a usable 2D observation (bit mask)
  std::uint8_t views_used = 0;      // views the point was triangulated from (bit mask)
  std::uint8_t views_rejected = 0;  // observed, but disagreed with the others and left out
  bool smoothed = false;            // position low-pass filtered (postprocess.h)
  // Per view: the reprojection residual of this point, px, for used and rejected views
  // (NaN where the view has no usable observation or the point is missing).
  std::array<float, kMaxTrajectoryViews> residual_px;

  Point3D() { residual_px.fill(std::numeric_limits<float>::quiet_NaN()); }
  bool valid() const { return status != PointStatus::kMissing; }
};

struct Trajectories {
  std::vector<std::string> markers;  // labels, in output order
  std::vector<std::string> views;    // rig view names; bit i of the masks is views[i]
  int frame_count = 0;
  double rate_hz = 0;                // frames per second of the take
  std::string frame_name = "camera"; // "camera" or "head:<m1,m2,m3,...>"
  std::vector<Point3D> points;       // frame-major: points[frame * markers.size() + marker]

  int marker_count() const { return static_cast<int>(markers.size()); }
  Point3D& at(int frame, int marker) { return points[Index(frame, marker)]; }
  const Point3D& at(int frame, int marker) const { return points[Index(frame, marker)]; }
  int MarkerIndex(const std::string& label) const;  // -1 if absent
  double TimeS(int frame) const { return rate_hz > 0 ? frame / rate_hz : 0.0; }
  // Sizes `points` for frame_count x markers, all missing (kNotSeen).
  void Resize();

 private:
  size_t Index(int frame, int marker) const {
    return static_cast<size_t>(frame) * markers.size() + static_cast<size_t>(marker);
  }
};

// Per-marker quality figures.
struct MarkerQuality {
  std::string marker;
  int frames = 0;               // frames in the take
  int frames_measured = 0;      // frames with a measured point
  int frames_interpolated = 0;  // frames filled by gap filling
  int frames_single_view = 0;   // seen in one view only (reported missing)
  int frames_inconsistent = 0;  // views disagreed, nothing kept
  int views_rejected = 0;       // observations rejected as outliers (points still measured)
  double share_measured = 0;    // frames_measured / frames
  double median_rms_px = Point3D::kNaN;  // over measured points
  double max_rms_px = Point3D::kNaN;
};

std::vector<MarkerQuality> ComputeMarkerQuality(const Trajectories& trajectories);

// Names of the views in `mask`, joined with '+' in view order ("front+left"); "" for none.
std::string ViewMaskToString(std::uint8_t mask, const std::vector<std::string>& views);

}  // namespace mirrorcap
