#pragma once
// Starting values for the mirror planes (private to the calib library).
//
// The same board seen directly (pose R_f, t_f) and in a mirror (a pose R_v, t_v fitted to the
// mirrored board) gives the mirror's reflection S = [R_v M R_f^T | t_v - S t_f], M = diag(-1,1,1).
// Its rotation part must be I - 2 n n^T and d = n·(t_f + t_v)/2. Chessboard ids in the mirror
// view are tried under every grid symmetry; only the right one gives a true reflection.

#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/calib/target.h"
#include "mirrorcap/calib/target_detection.h"

namespace mirrorcap::internal {

struct BoardPose {
  Eigen::Matrix3d R;  // board to camera
  Eigen::Vector3d t;  // mm
};

// Pose of a (non-mirrored) board from a direct view. nullopt if PnP fails.
std::optional<BoardPose> PoseFromDirectView(const TargetDetection& det, const std::vector<int>& perm,
                                            const TargetSpec& target, const CameraIntrinsics& camera);

// Pose of the virtual (mirrored) board M X seen in a mirror view.
std::optional<BoardPose> PoseFromMirrorView(const TargetDetection& det, const std::vector<int>& perm,
                                            const TargetSpec& target, const CameraIntrinsics& camera);

struct PlaneCandidate {
  MirrorPlane plane;
  double reflection_error = 0;  // Frobenius distance of the rotation part from a reflection
  int symmetry = 0;             // index into GridSymmetries()
};

// The plane implied by one frame's direct and mirrored poses, for one symmetry hypothesis.
PlaneCandidate PlaneFromPosePair(const BoardPose& direct, const BoardPose& mirrored);

// Robust consensus of per-frame plane candidates: the largest group agreeing within
// `max_angle_deg` and `max_d_mm`, averaged. nullopt if `candidates` is empty.
std::optional<MirrorPlane> ConsensusPlane(const std::vector<MirrorPlane>& candidates,
                                          double max_angle_deg, double max_d_mm, int* inliers);

// Real board pose from its mirrored pose and the mirror plane.
BoardPose DirectPoseFromMirrored(const BoardPose& mirrored, const MirrorPlane& plane);

// RMS reprojection error (px) of `det` (ids relabelled by `perm`) for a board at `pose`, seen
// directly (plane == nullptr) or through `plane`.
double ReprojectionRms(const TargetDetection& det, const std::vector<int>& perm,
                       const TargetSpec& target, const CameraIntrinsics& camera,
                       const BoardPose& pose, const MirrorPlane* plane);

}  // namespace mirrorcap::internal
