#pragma once
// The pinhole camera with OpenCV's 5-term distortion, written once as templates so the same
// code serves plain projection, the fixture renderer and Ceres' automatic derivatives.
//
// Intrinsics are packed as [fx, fy, cx, cy, k1, k2, p1, p2, k3] (pixels; distortion terms
// unitless), the order of cv::calibrateCamera's outputs. Points are in the real camera frame
// (x right, y down, z forward, mm). Pixel coordinates follow OpenCV: the centre of the top-left
// pixel is (0, 0).

namespace mirrorcap {

constexpr int kIntrinsicsSize = 9;

// Projects a point already in the (real or virtual) camera frame. Returns false if the point
// is not in front of the camera.
template <typename T>
bool ProjectCameraPoint(const T* intrinsics, const T* point_in_cam, T* pixel) {
  const T& z = point_in_cam[2];
  if (!(z > T(0))) return false;
  const T x = point_in_cam[0] / z;
  const T y = point_in_cam[1] / z;
  const T& k1 = intrinsics[4];
  const T& k2 = intrinsics[5];
  const T& p1 = intrinsics[6];
  const T& p2 = intrinsics[7];
  const T& k3 = intrinsics[8];
  const T r2 = x * x + y * y;
  const T radial = T(1) + r2 * (k1 + r2 * (k2 + r2 * k3));
  const T xd = x * radial + T(2) * p1 * x * y + p2 * (r2 + T(2) * x * x);
  const T yd = y * radial + p1 * (r2 + T(2) * y * y) + T(2) * p2 * x * y;
  pixel[0] = intrinsics[0] * xd + intrinsics[2];
  pixel[1] = intrinsics[1] * yd + intrinsics[3];
  return true;
}

// Reflects a point across the plane n·X = d (n unit length): X' = X - 2 (n·X - d) n.
template <typename T>
void ReflectAcrossPlane(const T* normal, const T& d, const T* point, T* reflected) {
  const T signed_distance =
      normal[0] * point[0] + normal[1] * point[1] + normal[2] * point[2] - d;
  for (int i = 0; i < 3; ++i) reflected[i] = point[i] - T(2) * signed_distance * normal[i];
}

}  // namespace mirrorcap
