#include "mirror_init.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

namespace mirrorcap::internal {
namespace {

cv::Mat CameraMatrix(const CameraIntrinsics& c) {
  return (cv::Mat_<double>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
}

std::optional<BoardPose> SolvePose(const TargetDetection& det, const std::vector<int>& perm,
                                   const TargetSpec& target, const CameraIntrinsics& camera,
                                   bool mirrored) {
  if (det.ids.size() < 4) return std::nullopt;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (size_t i = 0; i < det.ids.size(); ++i) {
    Eigen::Vector3d X = target.CornerPosition(perm.empty() ? det.ids[i] : perm[det.ids[i]]);
    object.emplace_back(mirrored ? -X.x() : X.x(), X.y(), X.z());
    image.push_back(det.px[i]);
  }
  cv::Mat dist(camera.dist.size(), 1, CV_64F, const_cast<double*>(camera.dist.data()));
  cv::Mat rvec, tvec;
  const cv::Mat K = CameraMatrix(camera);
  if (!cv::solvePnP(object, image, K, dist, rvec, tvec, false, cv::SOLVEPNP_IPPE)) return std::nullopt;
  // Refinement can turn NaN on exact (noise-free) data; keep the closed-form pose then.
  cv::Mat rvec_refined = rvec.clone(), tvec_refined = tvec.clone();
  cv::solvePnPRefineLM(object, image, K, dist, rvec_refined, tvec_refined);
  if (cv::checkRange(rvec_refined) && cv::checkRange(tvec_refined)) {
    rvec = rvec_refined;
    tvec = tvec_refined;
  }
  if (!cv::checkRange(rvec) || !cv::checkRange(tvec)) return std::nullopt;
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  BoardPose pose;
  cv::cv2eigen(R, pose.R);
  cv::cv2eigen(tvec, pose.t);
  if (pose.t.z() <= 0) return std::nullopt;
  return pose;
}

}  // namespace

std::optional<BoardPose> PoseFromDirectView(const TargetDetection& det, const std::vector<int>& perm,
                                            const TargetSpec& target, const CameraIntrinsics& camera) {
  return SolvePose(det, perm, target, camera, false);
}

std::optional<BoardPose> PoseFromMirrorView(const TargetDetection& det, const std::vector<int>& perm,
                                            const TargetSpec& target, const CameraIntrinsics& camera) {
  return SolvePose(det, perm, target, camera, true);
}

PlaneCandidate PlaneFromPosePair(const BoardPose& direct, const BoardPose& mirrored) {
  const Eigen::Matrix3d M = Eigen::Vector3d(-1, 1, 1).asDiagonal();
  const Eigen::Matrix3d A = mirrored.R * M * direct.R.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(0.5 * (A + A.transpose()));
  const Eigen::Vector3d n = eig.eigenvectors().col(0);  // eigenvalue closest to -1
  PlaneCandidate c;
  c.reflection_error = (A - (Eigen::Matrix3d::Identity() - 2 * n * n.transpose())).norm();
  c.plane = MirrorPlane{n, n.dot(0.5 * (direct.t + mirrored.t))}.Canonical();
  return c;
}

std::optional<MirrorPlane> ConsensusPlane(const std::vector<MirrorPlane>& candidates,
                                          double max_angle_deg, double max_d_mm, int* inliers) {
  if (candidates.empty()) return std::nullopt;
  const double cos_max = std::cos(max_angle_deg * M_PI / 180.0);
  auto agree = [&](const MirrorPlane& a, const MirrorPlane& b) {
    return a.normal.dot(b.normal) > cos_max && std::abs(a.d_mm - b.d_mm) < max_d_mm;
  };
  size_t best = 0;
  int best_count = -1;
  for (size_t i = 0; i < candidates.size(); ++i) {
    int count = 0;
    for (const auto& c : candidates) count += agree(candidates[i], c);
    if (count > best_count) {
      best_count = count;
      best = i;
    }
  }
  Eigen::Vector3d n_sum = Eigen::Vector3d::Zero();
  std::vector<double> ds;
  for (const auto& c : candidates) {
    if (!agree(candidates[best], c)) continue;
    n_sum += c.normal;
    ds.push_back(c.d_mm);
  }
  std::nth_element(ds.begin(), ds.begin() + ds.size() / 2, ds.end());
  if (inliers) *inliers = best_count;
  return MirrorPlane{n_sum.normalized(), ds[ds.size() / 2]}.Canonical();
}

BoardPose DirectPoseFromMirrored(const BoardPose& mirrored, const MirrorPlane& plane) {
  const Eigen::Matrix3d M = Eigen::Vector3d(-1, 1, 1).asDiagonal();
  const Eigen::Matrix3d S = Eigen::Matrix3d::Identity() - 2 * plane.normal * plane.normal.transpose();
  return {S * mirrored.R * M, plane.Reflect(mirrored.t)};
}

double ReprojectionRms(const TargetDetection& det, const std::vector<int>& perm,
                       const TargetSpec& target, const CameraIntrinsics& camera,
                       const BoardPose& pose, const MirrorPlane* plane) {
  Rig rig;
  rig.camera = camera;
  rig.views.push_back({"v", plane != nullptr, plane ? std::optional<MirrorPlane>(*plane) : std::nullopt});
  double sum = 0;
  for (size_t i = 0; i < det.ids.size(); ++i) {
    const Eigen::Vector3d X = pose.R * target.CornerPosition(perm[det.ids[i]]) + pose.t;
    auto uv = rig.Project(0, X);
    if (!uv) return 1e9;
    sum += ((*uv) - Eigen::Vector2d(det.px[i].x, det.px[i].y)).squaredNorm();
  }
  return std::sqrt(sum / std::max<size_t>(1, det.ids.size()));
}

}  // namespace mirrorcap::internal
