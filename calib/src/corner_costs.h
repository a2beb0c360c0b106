#pragma once
// Ceres cost functors of the rig adjustment (private to the calib library; tests check them
// against numeric derivatives). Parameters: intrinsics [fx fy cx cy k1 k2 p1 p2 k3], pose
// [angle-axis, t_mm] (board to real camera), mirror normal (unit 3-vector) and d_mm.

#include <Eigen/Core>
#include <ceres/rotation.h>

#include "mirrorcap/calib/camera_model.h"

namespace mirrorcap::internal {

// A board corner seen directly by the real camera.
struct FrontCornerCost {
  FrontCornerCost(const Eigen::Vector3d& board, const Eigen::Vector2d& px) : board_(board), px_(px) {}

  template <typename T>
  bool operator()(const T* intrinsics, const T* pose, T* residual) const {
    T board[3] = {T(board_[0]), T(board_[1]), T(board_[2])};
    T point[3];
    ceres::AngleAxisRotatePoint(pose, board, point);
    for (int i = 0; i < 3; ++i) point[i] += pose[3 + i];
    T uv[2];
    if (!ProjectCameraPoint(intrinsics, point, uv)) return false;
    residual[0] = uv[0] - T(px_[0]);
    residual[1] = uv[1] - T(px_[1]);
    return true;
  }

  Eigen::Vector3d board_;
  Eigen::Vector2d px_;
};

// A board corner seen in a mirror: the real camera looking at its reflection.
struct MirrorCornerCost {
  MirrorCornerCost(const Eigen::Vector3d& board, const Eigen::Vector2d& px) : board_(board), px_(px) {}

  template <typename T>
  bool operator()(const T* intrinsics, const T* pose, const T* normal, const T* d,
                  T* residual) const {
    T board[3] = {T(board_[0]), T(board_[1]), T(board_[2])};
    T point[3], reflected[3];
    ceres::AngleAxisRotatePoint(pose, board, point);
    for (int i = 0; i < 3; ++i) point[i] += pose[3 + i];
    ReflectAcrossPlane(normal, d[0], point, reflected);
    T uv[2];
    if (!ProjectCameraPoint(intrinsics, reflected, uv)) return false;
    residual[0] = uv[0] - T(px_[0]);
    residual[1] = uv[1] - T(px_[1]);
    return true;
  }

  Eigen::Vector3d board_;
  Eigen::Vector2d px_;
};

}  // namespace mirrorcap::internal
