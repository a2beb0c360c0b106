#pragma once
// Test helper: a synthetic mirror rig (front + two mirrors, like the fixtures' default) and
// face-like 3D points, projected with the Rig model itself.

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap::testing {

// A mirror whose plane holds the vertical through (x_mm, 0, z_mm) and makes `angle_deg` with
// the image plane, its reflective side toward the camera and the subject.
inline MirrorPlane MakeMirror(double x_mm, double z_mm, double angle_deg) {
  const double a = angle_deg * M_PI / 180.0;
  const double side = x_mm < 0 ? 1.0 : -1.0;  // normal points toward the middle
  MirrorPlane p;
  p.normal = Eigen::Vector3d(side * std::sin(a), 0, -std::cos(a));
  p.d_mm = p.normal.dot(Eigen::Vector3d(x_mm, 0, z_mm));
  return p.Canonical();
}

inline Rig MakeRig(int width = 1280, int height = 720, double angle_deg = 66.0) {
  Rig rig;
  rig.image_size = {width, height};
  const double f = 0.5 * width / std::tan(32.0 * M_PI / 180.0);
  rig.camera.fx = f;
  rig.camera.fy = f;
  rig.camera.cx = 0.5 * (width - 1) + 3.5;
  rig.camera.cy = 0.5 * (height - 1) - 2.5;
  rig.camera.dist = {-0.08, 0.03, 0.0006, -0.0004, 0.0};
  rig.views.push_back({"front", false, std::nullopt});
  rig.views.push_back({"left", true, MakeMirror(-150, 560, angle_deg)});
  rig.views.push_back({"right", true, MakeMirror(150, 560, angle_deg)});
  return rig;
}

// Points on a face-like cap around (0, 0, 560) mm.
inline std::vector<Eigen::Vector3d> FacePoints(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(-45, 45), uy(-60, 60);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i) {
    const double x = ux(rng), y = uy(rng);
    const double z = 560 - 80 * std::sqrt(std::max(0.0, 1 - (x * x) / (75 * 75) - (y * y) / (100 * 100)));
    pts.emplace_back(x, y, z);
  }
  return pts;
}

inline bool InImage(const Rig& rig, const Eigen::Vector2d& uv) {
  return uv.x() >= 0 && uv.y() >= 0 && uv.x() <= rig.image_size.width - 1 &&
         uv.y() <= rig.image_size.height - 1;
}

inline std::string MarkerName(int i) { return std::string("m") + std::to_string(i); }

}  // namespace mirrorcap::testing
