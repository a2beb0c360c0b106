#include "mirrorcap/trajectories/triangulation.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include <ceres/ceres.h>
#include <ceres/jet.h>
#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

#include "mirrorcap/common/errors.h"
#include "reprojection_residual.h"

namespace mirrorcap {

bool TriangulationOptions::Check(std::string* why) const {
  auto fail = [why](const char* msg) {
    if (why) *why = msg;
    return false;
  };
  if (!(max_residual_px > 0) || !std::isfinite(max_residual_px))
    return fail("max_residual_px must be a positive number");
  if (!(min_ray_angle_deg >= 0) || !(min_ray_angle_deg < 90))
    return fail("min_ray_angle_deg must be in [0, 90)");
  if (max_iterations < 1) return fail("max_iterations must be at least 1");
  return true;
}

namespace {

constexpr double kPi = 3.14159265358979323846;

// The rig in the form the inner loop wants: packed intrinsics and raw plane arrays.
struct RigModel {
  std::array<double, kIntrinsicsSize> intrinsics{};
  struct View {
    bool mirror = false;
    double normal[3] = {0, 0, 0};
    double d_mm = 0;
  };
  std::vector<View> views;
  double mean_focal_px = 1;

  explicit RigModel(const Rig& rig) {
    intrinsics = rig.camera.Packed();
    mean_focal_px = 0.5 * (rig.camera.fx + rig.camera.fy);
    for (const RigView& v : rig.views) {
      View m;
      m.mirror = v.mirror && v.plane.has_value();
      if (m.mirror) {
        for (int k = 0; k < 3; ++k) m.normal[k] = v.plane->normal[k];
        m.d_mm = v.plane->d_mm;
      }
      views.push_back(m);
    }
  }

  internal::ReprojectionResidual Residual(int view, const Eigen::Vector2d& uv) const {
    const View& v = views[view];
    return internal::ReprojectionResidual(intrinsics.data(), v.mirror ? v.normal : nullptr,
                                          v.d_mm, uv.x(), uv.y());
  }

  // The ray of normalized (undistorted) image point `xy` in view `view`, in the real camera
  // frame: origin (the real or virtual camera centre) and unit direction.
  void Ray(int view, const Eigen::Vector2d& xy, Eigen::Vector3d* origin,
           Eigen::Vector3d* direction) const {
    Eigen::Vector3d dir(xy.x(), xy.y(), 1.0);
    dir.normalize();
    const View& v = views[view];
    if (!v.mirror) {
      origin->setZero();
      *direction = dir;
      return;
    }
    const Eigen::Map<const Eigen::Vector3d> n(v.normal);
    *origin = 2.0 * v.d_mm * n;
    *direction = dir - 2.0 * n.dot(dir) * n;
  }

  // Depth of `point` in the (virtual) camera of `view`, mm.
  double Depth(int view, const Eigen::Vector3d& point) const {
    const View& v = views[view];
    if (!v.mirror) return point.z();
    const Eigen::Map<const Eigen::Vector3d> n(v.normal);
    return (point - 2.0 * (n.dot(point) - v.d_mm) * n).z();
  }

  // True if `point` is on the reflective side of the mirror of `view` (the camera's side).
  bool InFrontOfMirror(int view, const Eigen::Vector3d& point) const {
    const View& v = views[view];
    if (!v.mirror) return true;
    const Eigen::Map<const Eigen::Vector3d> n(v.normal);
    return n.dot(point) < v.d_mm;  // the camera centre (origin) has n.0 - d < 0
  }
};

struct Obs {
  int view = 0;
  Eigen::Vector2d uv;  // full-image pixels
  Eigen::Vector2d xy;  // undistorted normalized coordinates (for the linear estimate)
};

bool LinearFromRays(const RigModel& model, const Obs* obs, int n, Eigen::Vector3d* point,
                    double* max_angle_deg) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  Eigen::Vector3d dirs[kMaxTrajectoryViews];
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d o, d;
    model.Ray(obs[i].view, obs[i].xy, &o, &d);
    dirs[i] = d;
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += P;
    b += P * o;
  }
  double min_cos = 1.0;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) min_cos = std::min(min_cos, std::abs(dirs[i].dot(dirs[j])));
  *max_angle_deg = std::acos(std::clamp(min_cos, -1.0, 1.0)) * 180.0 / kPi;
  Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
  if (ldlt.info() != Eigen::Success) return false;
  *point = ldlt.solve(b);
  return point->allFinite();
}

using Jet3 = ceres::Jet<double, 3>;
// At most 2 residuals per view: fixed capacity, so the inner loop never allocates.
using Jacobian = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::ColMajor, 2 * kMaxTrajectoryViews, 3>;

// Residuals (2 per observation) and their Jacobian at `point`; false if the point is behind
// a (virtual) camera.
bool Evaluate(const RigModel& model, const Obs* obs, int n, const Eigen::Vector3d& point,
              double* residuals, Jacobian* jacobian) {
  Jet3 x[3];
  for (int k = 0; k < 3; ++k) x[k] = Jet3(point[k], k);
  for (int i = 0; i < n; ++i) {
    Jet3 r[2];
    if (!model.Residual(obs[i].view, obs[i].uv)(x, r)) return false;
    for (int k = 0; k < 2; ++k) {
      residuals[2 * i + k] = r[k].a;
      if (jacobian) jacobian->row(2 * i + k) = r[k].v.transpose();
    }
  }
  return true;
}

// Levenberg-Marquardt on the 3 coordinates. Written here because a ceres::Problem per point
// costs more than the whole solve of 3 unknowns; the derivatives still come from Ceres' Jets.
// Leaves the residuals at the solution in `r` (2 per observation).
bool RefineLm(const RigModel& model, const Obs* obs, int n, int max_iterations,
              Eigen::Vector3d* point, double* r) {
  const int m = 2 * n;
  Jacobian J(m, 3);
  double r_new[2 * kMaxTrajectoryViews];
  if (!Evaluate(model, obs, n, *point, r, &J)) return false;
  double cost = 0;
  for (int i = 0; i < m; ++i) cost += r[i] * r[i];
  double lambda = 1e-4;
  for (int it = 0; it < max_iterations; ++it) {
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 2 * kMaxTrajectoryViews, 1>> rv(r, m);
    const Eigen::Matrix3d H = J.transpose() * J;
    const Eigen::Vector3d g = J.transpose() * rv;
    Eigen::Matrix3d Hd = H;
    Hd.diagonal() *= (1.0 + lambda);
    const Eigen::Vector3d step = -Hd.ldlt().solve(g);
    if (!step.allFinite()) return false;
    const Eigen::Vector3d candidate = *point + step;
    Jacobian J_new(m, 3);
    double cost_new = std::numeric_limits<double>::infinity();
    if (Evaluate(model, obs, n, candidate, r_new, &J_new)) {
      cost_new = 0;
      for (int i = 0; i < m; ++i) cost_new += r_new[i] * r_new[i];
    }
    if (cost_new <= cost) {
      *point = candidate;
      J = J_new;
      std::copy(r_new, r_new + m, r);
      const double decrease = cost - cost_new;
      cost = cost_new;
      lambda = std::max(lambda * 0.1, 1e-12);
      // Converged: the step is below a nanometre, or the cost no longer moves.
      if (step.norm() < 1e-6 || decrease <= 1e-12 * cost) break;
    } else {
      lambda *= 10.0;
      if (lambda > 1e8) break;
    }
  }
  return true;
}

bool RefineCeres(const RigModel& model, const Obs* obs, int n, int max_iterations,
                 Eigen::Vector3d* point) {
  ceres::Problem problem;
  for (int i = 0; i < n; ++i) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<internal::ReprojectionResidual, 2, 3>(
            new internal::ReprojectionResidual(model.Residual(obs[i].view, obs[i].uv))),
        nullptr, point->data());
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = max_iterations;
  options.function_tolerance = 1e-14;
  options.parameter_tolerance = 1e-12;
  options.gradient_tolerance = 1e-14;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  return summary.IsSolutionUsable() && point->allFinite();
}

struct Solution {
  bool ok = false;
  bool geometry_ok = false;
  Eigen::Vector3d point;
  double residual_px[kMaxTrajectoryViews] = {};
  double max_residual_px = 0;
  double rms_px = 0;
  int views = 0;
};

Solution Solve(const RigModel& model, const Obs* obs, int n, const TriangulationOptions& opt) {
  Solution s;
  s.views = n;
  double angle_deg = 0;
  if (!LinearFromRays(model, obs, n, &s.point, &angle_deg)) return s;
  if (angle_deg < opt.min_ray_angle_deg) return s;
  double r[2 * kMaxTrajectoryViews];
  if (opt.use_ceres_solver) {
    if (!RefineCeres(model, obs, n, opt.max_iterations, &s.point)) return s;
    if (!Evaluate(model, obs, n, s.point, r, nullptr)) return s;
  } else if (!RefineLm(model, obs, n, opt.max_iterations, &s.point, r)) {
    return s;
  }
  for (int i = 0; i < n; ++i)
    if (!model.InFrontOfMirror(obs[i].view, s.point)) return s;
  s.geometry_ok = true;
  double sum2 = 0;
  for (int i = 0; i < n; ++i) {
    s.residual_px[i] = std::hypot(r[2 * i], r[2 * i + 1]);
    s.max_residual_px = std::max(s.max_residual_px, s.residual_px[i]);
    sum2 += r[2 * i] * r[2 * i] + r[2 * i + 1] * r[2 * i + 1];
  }
  s.rms_px = std::sqrt(sum2 / n);
  s.ok = s.max_residual_px <= opt.max_residual_px;
  return s;
}

// The best agreeing subset of `obs` (most views, then lowest RMS): `used` gets its indices.
Solution SolveRobust(const RigModel& model, const std::vector<Obs>& obs,
                     const TriangulationOptions& opt, std::vector<int>* used,
                     bool* any_geometry_ok) {
  const int n = static_cast<int>(obs.size());
  Solution s = Solve(model, obs.data(), n, opt);
  *any_geometry_ok = *any_geometry_ok || s.geometry_ok;
  used->resize(n);
  for (int i = 0; i < n; ++i) (*used)[i] = i;
  if (s.ok || n <= 2 || !opt.reject_outlier_views) return s;
  Solution best;
  std::vector<int> best_used;
  for (int leave = 0; leave < n; ++leave) {
    std::vector<Obs> subset;
    std::vector<int> map;
    for (int i = 0; i < n; ++i) {
      if (i == leave) continue;
      subset.push_back(obs[i]);
      map.push_back(i);
    }
    std::vector<int> sub_used;
    Solution cand = SolveRobust(model, subset, opt, &sub_used, any_geometry_ok);
    if (!cand.ok) continue;
    if (!best.ok || cand.views > best.views ||
        (cand.views == best.views && cand.rms_px < best.rms_px)) {
      best = cand;
      best_used.clear();
      for (int k : sub_used) best_used.push_back(map[k]);
    }
  }
  if (best.ok) {
    *used = best_used;
    return best;
  }
  return s;
}

Point3D SolvePoint(const RigModel& model, const std::vector<Obs>& obs,
                   const TriangulationOptions& opt) {
  Point3D p;
  for (const Obs& o : obs) p.views_observed |= static_cast<std::uint8_t>(1u << o.view);
  if (obs.empty()) {
    p.why_missing = MissingReason::kNotSeen;
    return p;
  }
  if (obs.size() == 1) {
    p.why_missing = MissingReason::kSingleView;
    return p;
  }
  std::vector<int> used;
  bool any_geometry_ok = false;
  const Solution s = SolveRobust(model, obs, opt, &used, &any_geometry_ok);
  if (!s.ok) {
    p.why_missing = any_geometry_ok ? MissingReason::kInconsistent : MissingReason::kPoorGeometry;
    return p;
  }
  p.status = PointStatus::kMeasured;
  p.why_missing = MissingReason::kNone;
  p.position_mm = s.point;
  p.rms_px = s.rms_px;
  double depth_sum = 0;
  for (size_t k = 0; k < used.size(); ++k) {
    const Obs& o = obs[used[k]];
    p.views_used |= static_cast<std::uint8_t>(1u << o.view);
    p.residual_px[o.view] = static_cast<float>(s.residual_px[k]);
    depth_sum += model.Depth(o.view, s.point);
  }
  p.rms_mm = s.rms_px * (depth_sum / used.size()) / model.mean_focal_px;
  // Residuals of the rejected views against the kept point, so the operator sees how far off.
  for (size_t i = 0; i < obs.size(); ++i) {
    if (std::find(used.begin(), used.end(), static_cast<int>(i)) != used.end()) continue;
    p.views_rejected |= static_cast<std::uint8_t>(1u << obs[i].view);
    double r[2];
    if (Evaluate(model, &obs[i], 1, s.point, r, nullptr))
      p.residual_px[obs[i].view] = static_cast<float>(std::hypot(r[0], r[1]));
  }
  return p;
}

void RequireRigFits(const Rig& rig) {
  Require(!rig.views.empty() && static_cast<int>(rig.views.size()) <= kMaxTrajectoryViews, "rig",
          "needs 1 to " + std::to_string(kMaxTrajectoryViews) + " views, has " +
              std::to_string(rig.views.size()));
}

cv::Mat CameraMatrix(const Rig& rig) {
  return (cv::Mat_<double>(3, 3) << rig.camera.fx, 0, rig.camera.cx, 0, rig.camera.fy,
          rig.camera.cy, 0, 0, 1);
}

// Undistorts pixel positions to normalized coordinates (OpenCV's iterative inverse).
void Undistort(const Rig& rig, const std::vector<cv::Point2d>& px, std::vector<cv::Point2d>* xy) {
  xy->clear();
  if (px.empty()) return;
  const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(rig.camera.dist.data()));
  cv::undistortPoints(px, *xy, CameraMatrix(rig), dist, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 8, 1e-9));
}

bool Usable(TrackStatus status, const TriangulationOptions& opt) {
  switch (status) {
    case TrackStatus::kTracked:
    case TrackStatus::kManual:
      return true;
    case TrackStatus::kInterpolated:
      return opt.use_interpolated_2d;
    case TrackStatus::kJumped:
      return opt.use_jumped_2d;
    default:
      return false;
  }
}

}  // namespace

bool TriangulateLinear(const Rig& rig, const std::vector<ViewObservation>& observations,
                       Eigen::Vector3d* point_mm) {
  RequireRigFits(rig);
  const RigModel model(rig);
  std::vector<cv::Point2d> px, xy;
  for (const ViewObservation& o : observations) px.emplace_back(o.uv_px.x(), o.uv_px.y());
  Undistort(rig, px, &xy);
  std::vector<Obs> obs;
  for (size_t i = 0; i < observations.size(); ++i)
    obs.push_back({observations[i].view, observations[i].uv_px, {xy[i].x, xy[i].y}});
  double angle = 0;
  return obs.size() >= 2 && LinearFromRays(model, obs.data(), static_cast<int>(obs.size()),
                                           point_mm, &angle);
}

Point3D TriangulatePoint(const Rig& rig, const std::vector<ViewObservation>& observations,
                         const TriangulationOptions& options) {
  RequireRigFits(rig);
  const RigModel model(rig);
  std::vector<cv::Point2d> px, xy;
  std::uint8_t seen = 0;
  for (const ViewObservation& o : observations) {
    Require(o.view >= 0 && o.view < static_cast<int>(rig.views.size()), "observation",
            "view index " + std::to_string(o.view) + " is not in the rig");
    Require(!((seen >> o.view) & 1), "observation",
            "view " + rig.views[o.view].name + " is given twice");
    seen |= static_cast<std::uint8_t>(1u << o.view);
    px.emplace_back(o.uv_px.x(), o.uv_px.y());
  }
  Undistort(rig, px, &xy);
  std::vector<Obs> obs;
  for (size_t i = 0; i < observations.size(); ++i)
    obs.push_back({observations[i].view, observations[i].uv_px, {xy[i].x, xy[i].y}});
  return SolvePoint(model, obs, options);
}

Trajectories TriangulateTracks(const Rig& rig, const std::vector<Observation>& observations,
                               const std::vector<std::string>& markers, int frame_count,
                               double rate_hz, const TriangulationOptions& options,
                               TriangulationSummary* summary,
                               const std::function<void(int, int)>& progress) {
  RequireRigFits(rig);
  std::string why;
  Require(options.Check(&why), "triangulation options", why);
  const RigModel model(rig);
  const int n_views = static_cast<int>(rig.views.size());

  Trajectories out;
  out.views.reserve(rig.views.size());
  for (const RigView& v : rig.views) out.views.push_back(v.name);
  out.rate_hz = rate_hz;
  out.markers = markers;
  if (out.markers.empty()) {
    for (const Observation& o : observations) out.markers.push_back(o.marker);
    std::sort(out.markers.begin(), out.markers.end());
    out.markers.erase(std::unique(out.markers.begin(), out.markers.end()), out.markers.end());
  }
  std::unordered_map<std::string, int> marker_index;
  for (size_t i = 0; i < out.markers.size(); ++i) {
    Require(marker_index.emplace(out.markers[i], static_cast<int>(i)).second, "markers",
            "duplicate marker label '" + out.markers[i] + "'");
  }
  if (frame_count <= 0) {
    frame_count = 0;
    for (const Observation& o : observations) frame_count = std::max(frame_count, o.frame + 1);
  }
  out.frame_count = frame_count;
  out.Resize();

  TriangulationSummary sum;
  // Dense table of usable observations: slot (frame, marker, view) -> index into px, or -1.
  const size_t n_markers = out.markers.size();
  std::vector<int> slot(static_cast<size_t>(frame_count) * n_markers * n_views, -1);
  std::vector<std::vector<cv::Point2d>> px(n_views);
  std::vector<std::pair<size_t, int>> slot_of;  // (slot, view) per usable observation
  for (const Observation& o : observations) {
    const int v = rig.ViewIndex(o.view);
    auto it = marker_index.find(o.marker);
    if (v < 0 || it == marker_index.end() || o.frame < 0 || o.frame >= frame_count ||
        !Usable(o.status, options) || !std::isfinite(o.u_px) || !std::isfinite(o.v_px)) {
      ++sum.observations_ignored;
      continue;
    }
    const size_t s = (static_cast<size_t>(o.frame) * n_markers + it->second) * n_views + v;
    if (slot[s] < 0) {
      slot[s] = static_cast<int>(px[v].size());
      px[v].emplace_back(o.u_px, o.v_px);
    } else {
      px[v][slot[s]] = cv::Point2d(o.u_px, o.v_px);  // a repeated row replaces the earlier one
    }
  }
  std::vector<std::vector<cv::Point2d>> xy(n_views);
  for (int v = 0; v < n_views; ++v) Undistort(rig, px[v], &xy[v]);

  std::vector<double> rms;
  std::vector<Obs> obs;
  const int report_every = std::max(1, frame_count / 100);
  for (int f = 0; f < frame_count; ++f) {
    for (size_t m = 0; m < n_markers; ++m) {
      obs.clear();
      for (int v = 0; v < n_views; ++v) {
        const int k = slot[(static_cast<size_t>(f) * n_markers + m) * n_views + v];
        if (k < 0) continue;
        obs.push_back({v, {px[v][k].x, px[v][k].y}, {xy[v][k].x, xy[v][k].y}});
      }
      Point3D& p = out.at(f, static_cast<int>(m));
      p = SolvePoint(model, obs, options);
      switch (p.why_missing) {
        case MissingReason::kNone:
          ++sum.points_measured;
          rms.push_back(p.rms_px);
          break;
        case MissingReason::kSingleView: ++sum.points_single_view; break;
        case MissingReason::kInconsistent: ++sum.points_inconsistent; break;
        case MissingReason::kPoorGeometry: ++sum.points_poor_geometry; break;
        default: break;
      }
      for (int v = 0; v < n_views; ++v) sum.views_rejected += (p.views_rejected >> v) & 1;
    }
    if (progress && (f % report_every == 0 || f + 1 == frame_count)) progress(f + 1, frame_count);
  }
  if (!rms.empty()) {
    std::nth_element(rms.begin(), rms.begin() + rms.size() / 2, rms.end());
    sum.median_rms_px = rms[rms.size() / 2];
  }
  if (summary) *summary = sum;
  return out;
}

}  // namespace mirrorcap
