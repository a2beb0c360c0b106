#pragma once
// The mirror rig: one physical camera and one plane per mirror view.
//
// A mirror view is the real camera looking at reflected points, so projecting a point X seen
// in mirror m is project(K, dist, reflect(X, plane_m)). All lengths are millimetres in the real
// camera frame (x right, y down, z forward); all pixels are full-image pixels.
// rig.json (docs/formats.md) is the stored form. Thread-safety: value types, reentrant.

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>
#include <opencv2/core/types.hpp>

namespace mirrorcap {

struct CameraIntrinsics {
  double fx = 0, fy = 0;   // focal lengths, px
  double cx = 0, cy = 0;   // principal point, px
  std::array<double, 5> dist{};  // k1, k2, p1, p2, k3 (OpenCV order)

  std::array<double, 9> Packed() const;  // [fx, fy, cx, cy, k1, k2, p1, p2, k3]
  static CameraIntrinsics FromPacked(const double* packed);
};

// A plane n·X = d_mm in the camera frame, n a unit vector; d_mm > 0 by convention.
struct MirrorPlane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitX();
  double d_mm = 0;

  Eigen::Vector3d Reflect(const Eigen::Vector3d& point_mm) const;
  // Flips the sign of (n, d) if needed so that d_mm >= 0 (the reflection is unchanged).
  MirrorPlane Canonical() const;
};

struct RigView {
  std::string name;
  bool mirror = false;
  std::optional<MirrorPlane> plane;  // set iff mirror
};

struct Rig {
  cv::Size image_size;
  CameraIntrinsics camera;
  std::vector<RigView> views;

  // Index of the named view, or -1.
  int ViewIndex(const std::string& name) const;
  // Projects a camera-frame point (mm) into view `view`; nullopt if behind the (virtual) camera.
  std::optional<Eigen::Vector2d> Project(int view, const Eigen::Vector3d& point_mm) const;
};

// rig.json: reads the contract fields; throws InputError naming the file and field.
Rig LoadRig(const std::filesystem::path& path);
Rig RigFromJson(const nlohmann::json& json, const std::string& context);
// The contract fields of `rig`; callers add rms_px, frames_used, stddev.
nlohmann::json RigToJson(const Rig& rig);

}  // namespace mirrorcap
