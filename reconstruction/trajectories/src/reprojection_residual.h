#pragma once
// Internal: the reprojection residual of one 3D point in one (real or mirror) view, templated
// for Ceres' automatic derivatives. Used by the built-in LM (evaluated with Jets), by the
// ceres::Solve path and by the tests' derivative checks.

#include "mirrorcap/calib/camera_model.h"

namespace mirrorcap::internal {

struct ReprojectionResidual {
  // `intrinsics`: packed [fx fy cx cy k1 k2 p1 p2 k3]; `normal` / `d_mm`: the mirror plane, or
  // normal == nullptr for the real (front) view. The pointers must outlive the functor.
  ReprojectionResidual(const double* intrinsics, const double* normal, double d_mm, double u_px,
                       double v_px)
      : intrinsics_(intrinsics), normal_(normal), d_mm_(d_mm), u_px_(u_px), v_px_(v_px) {}

  template <typename T>
  bool operator()(const T* point_mm, T* residual) const {
    T intr[kIntrinsicsSize];
    for (int i = 0; i < kIntrinsicsSize; ++i) intr[i] = T(intrinsics_[i]);
    T in_view[3];
    if (normal_ != nullptr) {
      const T n[3] = {T(normal_[0]), T(normal_[1]), T(normal_[2])};
      ReflectAcrossPlane(n, T(d_mm_), point_mm, in_view);
    } else {
      for (int i = 0; i < 3; ++i) in_view[i] = point_mm[i];
    }
    T uv[2];
    if (!ProjectCameraPoint(intr, in_view, uv)) return false;
    residual[0] = uv[0] - T(u_px_);
    residual[1] = uv[1] - T(v_px_);
    return true;
  }

  const double* intrinsics_;
  const double* normal_;
  double d_mm_, u_px_, v_px_;
};

}  // namespace mirrorcap::internal
