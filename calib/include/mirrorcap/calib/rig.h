#pragma once
// The mirror rig: one physical camera and one plane per mirror view.
//
// A mirror view is the real camera looking at reflected points, so projecting a point X seen
// in mirror m is project(K, dist, reflect(X, plane_m)). All lengths are millimetres in the real
// camera frame (x right, y down, z forward); all pixels are full-image pixels.
// rig.json (docs/formats.md) is the stored form. Thread-safety: value types, reentrant.

#include <array>
#include <filesystem>
#include <map>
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
  // The calibration's 1-sigma deviations as rig.json's `stddev` has them (mirrorcap calibrate
  // writes fx, fy, cx, cy, k1..k3 and per mirror view {normal_deg, d_mm}), flattened to "fx",
  // ..., "left.d_mm"; empty when unknown. Read and written with the rig, so a session keeps it.
  std::map<std::string, double> stddev;
  // The calibration's joint covariance (mirrorcap calibrate writes it as rig.json's
  // `covariance`: {"parameters": [...], "matrix": [[...], ...]}): parameters "fx".."k3" and per
  // mirror "<view>.nx", "<view>.ny", "<view>.nz" (the normal's components) and "<view>.d_mm";
  // row-major, n x n. Empty when unknown; carried like `stddev`.
  std::vector<std::string> covariance_parameters;
  std::vector<double> covariance;

  // Index of the named view, or -1.
  int ViewIndex(const std::string& name) const;
  // Projects a camera-frame point (mm) into view `view`; nullopt if behind the (virtual) camera.
  std::optional<Eigen::Vector2d> Project(int view, const Eigen::Vector3d& point_mm) const;
};

// Bounds RigFromJson enforces (docs/calibration.md), besides finite numbers: fx, fy > 0 and at
// most kMaxFocalPerSide x the longer image side; cx within -W/2 .. 3W/2 and cy within
// -H/2 .. 3H/2; |k1|, |k2|, |k3| <= kMaxRadialDistortion, |p1|, |p2| <=
// kMaxTangentialDistortion; 0 < plane.d <= kMaxMirrorDistanceMm; view names as in layout.json
// (IsSafeName); at most kMaxRigViews views.
inline constexpr double kMaxFocalPerSide = 100.0;
inline constexpr double kMaxRadialDistortion = 100.0;
inline constexpr double kMaxTangentialDistortion = 1.0;
inline constexpr double kMaxMirrorDistanceMm = 1e5;
inline constexpr size_t kMaxRigViews = 16;

// rig.json: reads the contract fields; throws InputError naming the file and field.
Rig LoadRig(const std::filesystem::path& path);
Rig RigFromJson(const nlohmann::json& json, const std::string& context);
// A camera model to start calibration from: {"camera":{...}} with an optional "image_size"
// (a rig.json works). Intrinsics are in pixels of that image size; CalibrateRig refuses them
// for frames of another size. Throws InputError naming the file and field.
struct IntrinsicsFile {
  CameraIntrinsics camera;
  std::optional<cv::Size> image_size;  // absent in a camera-only file without one
};
IntrinsicsFile LoadIntrinsicsFile(const std::filesystem::path& path);
// The contract fields of `rig`; callers add rms_px, frames_used, stddev.
nlohmann::json RigToJson(const Rig& rig);

}  // namespace mirrorcap
