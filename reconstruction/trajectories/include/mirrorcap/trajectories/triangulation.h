#pragma once
// Triangulation with the reflection model: a marker seen at pixel u in mirror view m is the
// projection of reflect(X, plane_m) by the one real camera (calib/rig.h), so every view gives
// a ray from a real or virtual camera centre. Per point: a linear estimate (least-squares
// intersection of the undistorted rays), then a Levenberg-Marquardt refinement of the
// reprojection error in pixels through the calibrated distortion (Ceres' Jets give the exact
// derivatives; optionally ceres::Solve does the whole refinement). With three or more views an
// observation that disagrees with the others is left out and flagged, never averaged in; a
// point seen in one view is reported missing, never invented.
// Thread-safety: the functions are reentrant.

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/tracking/tracks.h"
#include "mirrorcap/trajectories/trajectories.h"

namespace mirrorcap {

struct TriangulationOptions {
  double max_residual_px = 2.0;   // largest per-view reprojection residual of a kept point, px
  double min_ray_angle_deg = 3.0; // smallest angle between the two most separated rays, deg
  bool reject_outlier_views = true;  // with 3+ views, leave out views that disagree
  bool use_interpolated_2d = false;  // also use 2D positions the tracker interpolated
  bool use_jumped_2d = false;        // also use 2D positions flagged "jumped"
  bool use_ceres_solver = false;     // refine with ceres::Solve (slower) instead of the built-in LM
  int max_iterations = 15;           // refinement iterations per point
  bool Check(std::string* why) const;
};

// One 2D observation of a point in one rig view.
struct ViewObservation {
  int view = 0;             // rig view index
  Eigen::Vector2d uv_px;    // full-image pixels
};

// Triangulates one point from its observations (at most one per view). The result's
// views_observed / views_used / views_rejected / residual_px / rms follow trajectories.h.
Point3D TriangulatePoint(const Rig& rig, const std::vector<ViewObservation>& observations,
                         const TriangulationOptions& options);

// Only the linear estimate (least-squares ray intersection); false if the rays are degenerate.
bool TriangulateLinear(const Rig& rig, const std::vector<ViewObservation>& observations,
                       Eigen::Vector3d* point_mm);

struct TriangulationSummary {
  int points_measured = 0;
  int points_single_view = 0;
  int points_inconsistent = 0;
  int points_poor_geometry = 0;
  int views_rejected = 0;
  int observations_ignored = 0;  // unknown view or marker, frame out of range, or unusable status
  double median_rms_px = Point3D::kNaN;
};

// Triangulates every marker in every frame from 2D tracks (e.g. Tracks2D::All()). `markers`
// fixes the output order (empty: every marker in `observations`, sorted); frames 0 ..
// frame_count - 1 (frame_count <= 0: 1 + the largest frame seen). Views are matched to the
// rig by name. `progress(done_frames, total_frames)` is called now and then if set.
// Throws InputError if the rig has more than kMaxTrajectoryViews views.
Trajectories TriangulateTracks(const Rig& rig, const std::vector<Observation>& observations,
                               const std::vector<std::string>& markers, int frame_count,
                               double rate_hz, const TriangulationOptions& options,
                               TriangulationSummary* summary = nullptr,
                               const std::function<void(int, int)>& progress = {});

}  // namespace mirrorcap
