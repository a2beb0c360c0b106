#include "mirrorcap/calib/calibration.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <mutex>
#include <numeric>
#include <set>
#include <sstream>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>
#include <spdlog/spdlog.h>

#include "bundle_adjustment.h"
#include "mirror_init.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap {
using internal::BoardPose;
using nlohmann::json;

bool CalibrationOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (fix_intrinsics && !known_intrinsics) return fail("fixing the intrinsics needs known intrinsics");
  if (huber_px < 0) return fail("huber_px must be >= 0");
  if (outlier_factor <= 1) return fail("outlier_factor must be > 1");
  if (min_front_frames < 1) return fail("min_front_frames must be >= 1");
  return true;
}

namespace {

// Compact list of frame numbers for messages: "0-4, 7, 9-12".
std::string FrameList(const std::vector<int>& frames) {
  std::ostringstream out;
  for (size_t i = 0; i < frames.size();) {
    size_t j = i;
    while (j + 1 < frames.size() && frames[j + 1] == frames[j] + 1) ++j;
    if (i) out << ", ";
    out << frames[i];
    if (j > i) out << "-" << frames[j];
    i = j + 1;
  }
  return out.str();
}

std::vector<int> IdentityPerm(const TargetSpec& t) {
  std::vector<int> p(t.CornerCount());
  std::iota(p.begin(), p.end(), 0);
  return p;
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

// Initial intrinsics with OpenCV's calibrateCamera over every detection, each with a pose of
// its own. A mirror view is the real camera imaging a mirrored board, so its detections enter
// with mirrored board points (x -> -x): the same intrinsics, a proper pose. Using the mirror
// views here matters: boards in the front view seldom reach the image sides where the mirrors
// are, and a distortion model fitted to the centre alone does not hold there.
CameraIntrinsics InitialIntrinsics(const std::vector<std::pair<const TargetDetection*, bool>>& dets,
                                   const TargetSpec& target, cv::Size image_size,
                                   const CalibrationOptions& options) {
  std::vector<std::vector<cv::Point3f>> object(dets.size());
  std::vector<std::vector<cv::Point2f>> image(dets.size());
  for (size_t f = 0; f < dets.size(); ++f) {
    const auto& [det, mirrored] = dets[f];
    for (size_t i = 0; i < det->ids.size(); ++i) {
      Eigen::Vector3d X = target.CornerPosition(det->ids[i]);
      object[f].emplace_back(mirrored ? -X.x() : X.x(), X.y(), X.z());
      image[f].emplace_back(det->px[i].x, det->px[i].y);
    }
  }
  cv::Mat K, dist;
  std::vector<cv::Mat> rvecs, tvecs;
  int flags = 0;
  if (options.fix_k3) flags |= cv::CALIB_FIX_K3;
  if (options.fix_distortion) flags |= cv::CALIB_FIX_K1 | cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3 |
                                       cv::CALIB_ZERO_TANGENT_DIST;
  if (options.known_intrinsics) {
    const auto& c = *options.known_intrinsics;
    K = (cv::Mat_<double>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
    dist = cv::Mat(c.dist.size(), 1, CV_64F, const_cast<double*>(c.dist.data())).clone();
    flags |= cv::CALIB_USE_INTRINSIC_GUESS;
    if (options.fix_distortion) flags &= ~cv::CALIB_ZERO_TANGENT_DIST, flags |= cv::CALIB_FIX_TANGENT_DIST;
  } else {
    dist = cv::Mat::zeros(5, 1, CV_64F);
  }
  cv::calibrateCamera(object, image, image_size, K, dist, rvecs, tvecs, flags);
  CameraIntrinsics c;
  c.fx = K.at<double>(0, 0);
  c.fy = K.at<double>(1, 1);
  c.cx = K.at<double>(0, 2);
  c.cy = K.at<double>(1, 2);
  for (int i = 0; i < 5; ++i) c.dist[i] = dist.at<double>(i);
  return c;
}

// The rotation of an angle-axis vector (the adjustment's pose parametrisation).
Eigen::Matrix3d RotationFromAngleAxis(const Eigen::Vector3d& r) {
  return r.norm() > 0 ? Eigen::AngleAxisd(r.norm(), r.normalized()).toRotationMatrix()
                      : Eigen::Matrix3d::Identity();
}

struct ViewObservationSet {
  int view;
  const TargetDetection* det;
  std::vector<int> perm;  // detection id -> board corner id
};

struct FrameModel {
  int frame;
  BoardPose pose;
  std::vector<ViewObservationSet> views;
};

}  // namespace

std::vector<FrameDetections> DetectTargets(FrameSource& source, const ViewLayout& layout,
                                           const TargetSpec& target, int num_threads,
                                           const CalibrationProgress& progress) {
  CheckLayoutMatchesFrame(layout, source.FrameSize(), source.Describe());
  const int n = source.FrameCount();
  std::vector<FrameDetections> all;
  const int batch = std::max(1, num_threads) * 2;
  std::mutex mutex;
  for (int start = 0; start < n; start += batch) {
    const int end = std::min(n, start + batch);
    std::vector<cv::Mat> frames;
    for (int i = start; i < end; ++i) frames.push_back(source.Read(i).image);
    std::vector<FrameDetections> batch_result(end - start);
    const int jobs = (end - start) * static_cast<int>(layout.views.size());
    cv::parallel_for_(cv::Range(0, jobs), [&](const cv::Range& r) {
      for (int j = r.start; j < r.end; ++j) {
        const int f = j / static_cast<int>(layout.views.size());
        const int v = j % static_cast<int>(layout.views.size());
        auto det = DetectTargetInView(frames[f], layout, v, target);
        std::lock_guard<std::mutex> lock(mutex);
        batch_result[f].frame = start + f;
        if (det) batch_result[f].views.emplace(v, std::move(*det));
      }
    }, num_threads);
    for (auto& fd : batch_result) all.push_back(std::move(fd));
    if (progress) progress("detecting", end, n);
  }
  return all;
}

namespace {

// One calibration from detections to results, as the stages a person sees in its progress:
// "intrinsics", "mirror planes", "frame poses", "adjustment", "covariance". The members are
// what one stage hands to the next.
struct RigCalibration {
  RigCalibration(const std::vector<FrameDetections>& detections, const ViewLayout& layout,
                 const CalibrationOptions& options, const CalibrationProgress& progress)
      : detections(detections), layout(layout), options(options), progress(progress),
        target(options.target), num_views(static_cast<int>(layout.views.size())) {}

  void Report(const std::string& stage, int done, int total) const {
    if (progress) progress(stage, done, total);
  }

  void CheckInput();
  void Intrinsics();
  void MirrorPlanes();
  void FramePoses();
  void Adjustment();
  void Covariance();
  void Results();

  void MakeModels(bool direct_only, double max_rms_px);
  void BuildProblem();
  void KeepSolution();

  const std::vector<FrameDetections>& detections;
  const ViewLayout& layout;
  const CalibrationOptions& options;
  const CalibrationProgress& progress;
  const TargetSpec& target;
  const int num_views;

  int front = -1;
  CalibrationResult result;
  std::vector<std::vector<int>> seen;  // per view, the frames that saw the board
  CameraIntrinsics camera;
  std::vector<std::vector<int>> symmetries;
  std::vector<int> identity;
  std::map<int, BoardPose> direct_pose;  // by frame
  std::vector<std::optional<MirrorPlane>> planes;
  std::vector<FrameModel> models;
  std::set<int> dropped;
  internal::BaOptions ba_options;
  internal::BaProblem problem;
  std::vector<int> obs_frame;      // frame of each observation
  std::vector<int> pose_of_model;  // pose index of each model, -1 if dropped
  internal::BaResult ba;
};

// The layout and options, and which frames saw the board in which view.
void RigCalibration::CheckInput() {
  std::string why;
  Require(options.Check(&why), "calibration options", why);
  for (int v = 0; v < num_views; ++v) {
    if (!layout.views[v].mirror) {
      Require(front < 0, "layout", "calibration needs exactly one non-mirror (front) view");
      front = v;
    }
  }
  Require(front >= 0, "layout", "calibration needs a non-mirror (front) view");
  if (options.known_intrinsics && options.known_intrinsics_image_size) {
    const cv::Size k = *options.known_intrinsics_image_size;
    Require(k == layout.image_size, "--intrinsics",
            "field 'image_size' " + std::to_string(k.width) + "x" + std::to_string(k.height) +
                " differs from the frames' " + std::to_string(layout.image_size.width) + "x" +
                std::to_string(layout.image_size.height) +
                " (intrinsics are in pixels of the image they were calibrated at)");
  }

  // Which frames saw the board in which view.
  seen.resize(num_views);
  for (const auto& fd : detections) {
    if (fd.views.empty()) result.frames_without_board.push_back(fd.frame);
    for (const auto& [v, det] : fd.views) seen[v].push_back(fd.frame);
  }
  const int total_frames = static_cast<int>(detections.size());
  for (int v = 0; v < num_views; ++v) {
    Require(!seen[v].empty(), "calibration",
            "no " + target.ToString() + " found in view '" + layout.views[v].name + "' in any of " +
                std::to_string(total_frames) + " frames" +
                (total_frames ? " (0-" + std::to_string(total_frames - 1) + ")" : ""));
  }
  Require(static_cast<int>(seen[front].size()) >= options.min_front_frames || options.fix_intrinsics,
          "calibration",
          "too few usable frames: the board is fully seen in view '" + layout.views[front].name +
              "' in " + std::to_string(seen[front].size()) + " frames (" + FrameList(seen[front]) +
              "), at least " + std::to_string(options.min_front_frames) + " are needed");
}

// 1. Intrinsics and direct board poses.
void RigCalibration::Intrinsics() {
  Report("intrinsics", 0, 1);
  std::vector<std::pair<const TargetDetection*, bool>> all_dets;
  for (const auto& fd : detections)
    for (const auto& [v, det] : fd.views) all_dets.emplace_back(&det, layout.views[v].mirror);
  camera = options.fix_intrinsics || all_dets.size() < 3
               ? options.known_intrinsics.value_or(CameraIntrinsics{})
               : InitialIntrinsics(all_dets, target, layout.image_size, options);
  spdlog::debug("initial camera from {} boards: fx {:.2f} fy {:.2f} cx {:.2f} cy {:.2f}",
                all_dets.size(), camera.fx, camera.fy, camera.cx, camera.cy);
  Require(camera.fx > 0, "calibration", "cannot start: too few front-view boards and no --intrinsics");

  symmetries = target.kind == TargetSpec::Kind::kChessboard
                   ? target.GridSymmetries()
                   : std::vector<std::vector<int>>{IdentityPerm(target)};
  identity = IdentityPerm(target);

  std::vector<Eigen::Vector3d> board_normals;
  for (const auto& fd : detections) {
    if (auto it = fd.views.find(front); it != fd.views.end()) {
      if (auto pose = internal::PoseFromDirectView(it->second, identity, target, camera)) {
        direct_pose[fd.frame] = *pose;
        board_normals.push_back(pose->R.col(2));
      }
    }
  }
  double tilt_spread = 0;
  for (size_t i = 0; i < board_normals.size(); ++i)
    for (size_t j = i + 1; j < board_normals.size(); ++j)
      tilt_spread = std::max(tilt_spread, AngleDeg(board_normals[i], board_normals[j]));
  if (!options.fix_intrinsics) {
    Require(tilt_spread >= options.min_tilt_spread_deg, "calibration",
            "degenerate board poses: all boards in view '" + layout.views[front].name +
                "' are nearly parallel (orientations differ by at most " +
                std::to_string(tilt_spread).substr(0, 4) + " deg); tilt the board between frames");
  }
  Report("intrinsics", 1, 1);
}

// 2. Mirror planes from direct/mirrored pose pairs, robust over frames.
void RigCalibration::MirrorPlanes() {
  int num_mirrors = 0, mirrors_done = 0;
  for (int v = 0; v < num_views; ++v) num_mirrors += layout.views[v].mirror ? 1 : 0;
  Report("mirror planes", 0, num_mirrors);
  planes.resize(num_views);
  for (int v = 0; v < num_views; ++v) {
    if (!layout.views[v].mirror) continue;
    std::vector<MirrorPlane> candidates;
    for (const auto& fd : detections) {
      auto it = fd.views.find(v);
      auto dp = direct_pose.find(fd.frame);
      if (it == fd.views.end() || dp == direct_pose.end()) continue;
      std::optional<internal::PlaneCandidate> best;
      for (size_t s = 0; s < symmetries.size(); ++s) {
        auto mp = internal::PoseFromMirrorView(it->second, symmetries[s], target, camera);
        if (!mp) continue;
        internal::PlaneCandidate c = internal::PlaneFromPosePair(dp->second, *mp);
        c.symmetry = static_cast<int>(s);
        if (!best || c.reflection_error < best->reflection_error) best = c;
      }
      if (best && best->reflection_error < 0.5) candidates.push_back(best->plane);
    }
    int inliers = 0;
    planes[v] = internal::ConsensusPlane(candidates, 3.0, 30.0, &inliers);
    Require(planes[v].has_value(), "calibration",
            "view '" + layout.views[v].name +
                "': the board is never seen in this mirror and the front view in the same frame "
                "(mirror frames: " + FrameList(seen[v]) + "; front frames: " + FrameList(seen[front]) +
                "), so the mirror plane cannot be found");
    spdlog::debug("view {}: initial plane n=({:.4f},{:.4f},{:.4f}) d={:.1f} mm from {}/{} frames",
                  layout.views[v].name, planes[v]->normal.x(), planes[v]->normal.y(),
                  planes[v]->normal.z(), planes[v]->d_mm, inliers, candidates.size());
    Report("mirror planes", ++mirrors_done, num_mirrors);
  }
}

// 3. Per frame: a reference pose and, for every other view, the corner labelling that
// agrees with it through the mirror planes. Views that disagree badly with the current model
// (a wrong detection, or a model still far off) are left out until the model improves.
void RigCalibration::MakeModels(bool direct_only, double max_rms_px) {
  models.clear();
  for (const auto& fd : detections) {
    if (fd.views.empty()) continue;
    FrameModel model;
    model.frame = fd.frame;
    int reference = -1;
    if (auto it = fd.views.find(front); it != fd.views.end()) {
      if (auto pose = internal::PoseFromDirectView(it->second, identity, target, camera)) {
        model.pose = *pose;
        reference = front;
      }
    }
    if (reference < 0 && !direct_only) {
      for (const auto& [v, det] : fd.views) {
        if (!layout.views[v].mirror) continue;
        if (auto mp = internal::PoseFromMirrorView(det, identity, target, camera)) {
          model.pose = internal::DirectPoseFromMirrored(*mp, *planes[v]);
          reference = v;
          break;
        }
      }
    }
    if (reference < 0) continue;
    if (!model.pose.R.allFinite() || !model.pose.t.allFinite()) {
      spdlog::warn("frame {}: no valid starting pose (reference view {})", fd.frame, reference);
      continue;
    }
    for (const auto& [v, det] : fd.views) {
      const MirrorPlane* plane = layout.views[v].mirror ? &*planes[v] : nullptr;
      double best_rms = 1e18;
      const std::vector<int>* best_perm = &identity;
      if (v != reference) {
        for (const auto& perm : symmetries) {
          const double rms = internal::ReprojectionRms(det, perm, target, camera, model.pose, plane);
          if (rms < best_rms) {
            best_rms = rms;
            best_perm = &perm;
          }
        }
        if (best_rms > max_rms_px) {
          spdlog::debug("frame {} view {}: left out for now (RMS {:.1f} px against the model)",
                        fd.frame, layout.views[v].name, best_rms);
          continue;
        }
      }
      model.views.push_back({v, &det, *best_perm});
    }
    models.push_back(std::move(model));
  }
}

void RigCalibration::BuildProblem() {
  problem = {};
  obs_frame.clear();
  problem.intrinsics = camera.Packed();
  problem.view_is_mirror.resize(num_views);
  problem.planes.resize(num_views);
  for (int v = 0; v < num_views; ++v) {
    problem.view_is_mirror[v] = layout.views[v].mirror;
    if (planes[v])
      problem.planes[v] = {planes[v]->normal.x(), planes[v]->normal.y(), planes[v]->normal.z(),
                           planes[v]->d_mm};
  }
  pose_of_model.assign(models.size(), -1);
  for (size_t mi = 0; mi < models.size(); ++mi) {
    const FrameModel& m = models[mi];
    if (dropped.count(m.frame)) continue;
    pose_of_model[mi] = static_cast<int>(problem.poses.size());
    const Eigen::AngleAxisd aa(m.pose.R);
    const Eigen::Vector3d r = aa.angle() * aa.axis();
    const int pose_index = pose_of_model[mi];
    problem.poses.push_back({r.x(), r.y(), r.z(), m.pose.t.x(), m.pose.t.y(), m.pose.t.z()});
    for (const auto& set : m.views) {
      for (size_t i = 0; i < set.det->ids.size(); ++i) {
        problem.observations.push_back({pose_index, set.view,
                                        target.CornerPosition(set.perm[set.det->ids[i]]),
                                        {set.det->px[i].x, set.det->px[i].y}});
        obs_frame.push_back(m.frame);
      }
    }
  }
  Require(!problem.poses.empty(), "calibration", "every frame was dropped as an outlier");
}

void RigCalibration::KeepSolution() {
  camera = CameraIntrinsics::FromPacked(problem.intrinsics.data());
  for (int v = 0; v < num_views; ++v) {
    if (!planes[v]) continue;
    const auto& q = problem.planes[v];
    planes[v] = MirrorPlane{Eigen::Vector3d(q[0], q[1], q[2]), q[3]};
  }
  for (size_t mi = 0; mi < models.size(); ++mi) {
    if (pose_of_model[mi] < 0) continue;
    const auto& p = problem.poses[pose_of_model[mi]];
    models[mi].pose.R = RotationFromAngleAxis({p[0], p[1], p[2]});
    models[mi].pose.t = {p[3], p[4], p[5]};
  }
}

// Stage A: frames with a direct view only, to settle intrinsics and planes; then every
// frame re-initialised from the refined model.
void RigCalibration::FramePoses() {
  Report("frame poses", 0, 2);
  ba_options.fix_intrinsics = options.fix_intrinsics;
  ba_options.fix_distortion = options.fix_distortion;
  ba_options.fix_k3 = options.fix_k3;
  ba_options.huber_px = options.huber_px;
  ba_options.compute_covariance = false;
  MakeModels(/*direct_only=*/true, /*max_rms_px=*/30.0);
  BuildProblem();
  ba = internal::SolveBundleAdjustment(problem, ba_options);
  KeepSolution();
  spdlog::debug("stage A: {} (cost {:.3g} -> {:.3g})", ba.message, ba.initial_cost, ba.final_cost);
  Report("frame poses", 1, 2);
  MakeModels(/*direct_only=*/false, /*max_rms_px=*/10.0);
  Report("frame poses", 2, 2);
}

// 4. Joint adjustment, dropping outlier frames and adjusting again.
void RigCalibration::Adjustment() {
  constexpr int kMaxRounds = 4;
  Report("adjustment", 0, kMaxRounds + 1);
  for (int round = 0;; ++round) {
    BuildProblem();
    ba_options.compute_covariance = false;
    ba = internal::SolveBundleAdjustment(problem, ba_options);
    KeepSolution();
    Report("adjustment", round + 1, kMaxRounds + 1);
    if (round == kMaxRounds) break;
    Require(ba.usable, "calibration", "the adjustment failed: " + ba.message);
    // Per-frame RMS; frames far above the typical one are outliers.
    std::map<int, std::pair<double, int>> per_frame;
    for (size_t k = 0; k < problem.observations.size(); ++k) {
      auto& acc = per_frame[obs_frame[k]];
      acc.first += ba.residuals_px[k].squaredNorm();
      acc.second += 1;
    }
    std::vector<double> rms;
    for (const auto& [f, acc] : per_frame) rms.push_back(std::sqrt(acc.first / acc.second));
    std::vector<double> sorted = rms;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double limit =
        std::max(options.outlier_min_rms_px, options.outlier_factor * sorted[sorted.size() / 2]);
    bool changed = false;
    size_t idx = 0;
    spdlog::debug("round {}: {} (cost {:.3g} -> {:.3g}), outlier limit {:.3f} px", round, ba.message,
                  ba.initial_cost, ba.final_cost, limit);
    for (const auto& [f, acc] : per_frame) {
      spdlog::debug("  frame {} rms {:.3f} px over {} corners", f, rms[idx], acc.second);
      if (rms[idx++] > limit && per_frame.size() - dropped.size() > 3) {
        dropped.insert(f);
        changed = true;
      }
    }
    if (!changed) break;
  }
  Report("adjustment", kMaxRounds + 1, kMaxRounds + 1);
}

// Once more from the converged values, with the covariance.
void RigCalibration::Covariance() {
  Report("covariance", 0, 1);
  BuildProblem();
  ba_options.compute_covariance = true;
  ba = internal::SolveBundleAdjustment(problem, ba_options);
  Require(ba.usable, "calibration", "the adjustment failed: " + ba.message);
  Report("covariance", 1, 1);
}

// 5. Results.
void RigCalibration::Results() {
  result.termination = ba.message;
  result.rig.image_size = layout.image_size;
  result.rig.camera = CameraIntrinsics::FromPacked(problem.intrinsics.data());
  for (int v = 0; v < num_views; ++v) {
    RigView view{layout.views[v].name, layout.views[v].mirror, std::nullopt};
    if (view.mirror) {
      view.plane = MirrorPlane{Eigen::Vector3d(problem.planes[v][0], problem.planes[v][1], problem.planes[v][2]), problem.planes[v][3]}.Canonical();
    }
    result.rig.views.push_back(view);
  }
  std::vector<double> sum_v(num_views, 0);
  std::vector<int> count_v(num_views, 0);
  std::map<std::pair<int, int>, std::pair<double, int>> per_frame_view;
  double sum_all = 0;
  for (size_t k = 0; k < problem.observations.size(); ++k) {
    const int v = problem.observations[k].view;
    const double e2 = ba.residuals_px[k].squaredNorm();
    sum_v[v] += e2;
    count_v[v] += 1;
    sum_all += e2;
    auto& acc = per_frame_view[{obs_frame[k], v}];
    acc.first += e2;
    acc.second += 1;
    result.residuals.push_back({obs_frame[k], v, ba.residuals_px[k].x(), ba.residuals_px[k].y()});
  }
  // A view none of whose boards survived the adjustment has nothing behind its plane (or, for
  // the front view, behind the camera): refuse rather than write "RMS nan px over 0 frames".
  for (int v = 0; v < num_views; ++v) {
    Require(count_v[v] > 0, "calibration",
            "view '" + layout.views[v].name + "': no board in this view fits the adjusted model " +
                "(0 of " + std::to_string(seen[v].size()) + " frames used: " + FrameList(seen[v]) +
                "), so its " + (layout.views[v].mirror ? "mirror plane" : "camera model") +
                " cannot be trusted; check --intrinsics and the layout");
    result.rms_px[layout.views[v].name] = std::sqrt(sum_v[v] / count_v[v]);
  }
  result.rms_px["all"] = std::sqrt(sum_all / std::max<size_t>(1, problem.observations.size()));
  result.frames_used = static_cast<int>(problem.poses.size());
  for (const FrameModel& m : models) {
    FrameReport report;
    report.frame = m.frame;
    report.dropped = dropped.count(m.frame) > 0;
    if (report.dropped) report.why_dropped = "reprojection RMS far above the other frames";
    for (const auto& set : m.views) {
      auto it = per_frame_view.find({m.frame, set.view});
      if (it != per_frame_view.end()) {
        report.rms_px[layout.views[set.view].name] = std::sqrt(it->second.first / it->second.second);
        result.frames_seen[layout.views[set.view].name] += 1;
      }
    }
    result.frames.push_back(report);
    const int pose = pose_of_model[&m - models.data()];
    if (pose >= 0) {
      const auto& q = problem.poses[pose];
      result.board_poses.push_back(
          {m.frame, RotationFromAngleAxis({q[0], q[1], q[2]}), {q[3], q[4], q[5]}});
    }
  }
  if (ba.has_stddev) {
    static const char* kNames[9] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
    if (!options.fix_intrinsics)
      for (int i = 0; i < 9; ++i) result.stddev[kNames[i]] = ba.intrinsics_stddev[i];
    for (int v = 0; v < num_views; ++v) {
      if (!layout.views[v].mirror) continue;
      result.stddev[layout.views[v].name + ".normal_deg"] = ba.normal_stddev_deg[v];
      result.stddev[layout.views[v].name + ".d_mm"] = ba.d_stddev_mm[v];
    }
  }
  result.rig.stddev = result.stddev;  // the rig carries its uncertainty (rig.json, sessions)
  // ... and its joint covariance, the bundle adjustment's "v<index>." names made view names.
  for (const std::string& name : ba.covariance_parameters) {
    std::string out = name;
    if (name.size() > 1 && name[0] == 'v' && std::isdigit(static_cast<unsigned char>(name[1]))) {
      const auto dot = name.find('.');
      out = layout.views[std::stoi(name.substr(1, dot - 1))].name;
      out.append(name, dot, std::string::npos);
    }
    result.rig.covariance_parameters.push_back(out);
  }
  result.rig.covariance = ba.covariance;
}

}  // namespace

CalibrationResult CalibrateRig(const std::vector<FrameDetections>& detections,
                               const ViewLayout& layout, const CalibrationOptions& options,
                               const CalibrationProgress& progress) {
  RigCalibration c(detections, layout, options, progress);
  c.CheckInput();
  c.Intrinsics();
  c.MirrorPlanes();
  c.FramePoses();
  c.Adjustment();
  c.Covariance();
  c.Results();
  return std::move(c.result);
}

json CalibrationResult::ToJson() const {
  Rig with_stddev = rig;
  with_stddev.stddev = stddev;  // (Results sets rig.stddev too; a result built by hand may not)
  json j = RigToJson(with_stddev);
  if (!j.contains("stddev")) j["stddev"] = json::object();
  j["rms_px"] = rms_px;
  j["frames_used"] = frames_used;
  std::vector<int> dropped;
  for (const auto& f : frames)
    if (f.dropped) dropped.push_back(f.frame);
  j["frames_dropped"] = dropped;
  j["frames_seen"] = frames_seen;
  return j;
}

}  // namespace mirrorcap
