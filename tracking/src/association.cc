#include "mirrorcap/tracking/association.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

#include "assignment.h"

namespace mirrorcap {

bool AssociationOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!(epipolar_tol_px > 0)) return fail("epipolar_tol_px must be positive");
  if (!(near_mm > 0 && far_mm > near_mm)) return fail("need 0 < near_mm < far_mm");
  if (!(ambiguity_margin_px >= 0)) return fail("ambiguity_margin_px must be >= 0");
  return true;
}

Ray3d PixelRay3d(const Rig& rig, int view, cv::Point2d px) {
  const CameraIntrinsics& c = rig.camera;
  const cv::Matx33d K(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  const std::vector<double> dist(c.dist.begin(), c.dist.end());
  std::vector<cv::Point2d> in{px}, out;
  // Iterative undistortion to well below a thousandth of a pixel.
  cv::undistortPoints(in, out, K, dist, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-12));
  Ray3d ray;
  ray.dir = Eigen::Vector3d(out[0].x, out[0].y, 1.0).normalized();
  const RigView& rv = rig.views.at(view);
  if (rv.mirror && rv.plane) {
    const Eigen::Vector3d& n = rv.plane->normal;
    ray.origin_mm = rv.plane->Reflect(Eigen::Vector3d::Zero());
    ray.dir = (ray.dir - 2 * n.dot(ray.dir) * n).normalized();
  }
  return ray;
}

std::vector<cv::Point2d> EpipolarCurve(const Rig& rig, int from_view, cv::Point2d px,
                                       int to_view, double near_mm, double far_mm,
                                       int samples) {
  const Ray3d ray = PixelRay3d(rig, from_view, px);
  // Parametrise by the depth of the unreflected camera ray (t * dir_cam has z = depth);
  // geometric spacing keeps the curve dense where it bends.
  const RigView& rv = rig.views.at(from_view);
  Eigen::Vector3d cam_dir = ray.dir;
  if (rv.mirror && rv.plane) {
    const Eigen::Vector3d& n = rv.plane->normal;
    cam_dir = ray.dir - 2 * n.dot(ray.dir) * n;
  }
  std::vector<cv::Point2d> curve;
  if (cam_dir.z() <= 0) return curve;
  samples = std::max(samples, 2);
  for (int i = 0; i < samples; ++i) {
    const double depth = near_mm * std::pow(far_mm / near_mm, i / double(samples - 1));
    const Eigen::Vector3d X = ray.origin_mm + ray.dir * (depth / cam_dir.z());
    auto p = rig.Project(to_view, X);
    if (p) curve.emplace_back(p->x(), p->y());
  }
  return curve;
}

double DistanceToCurve(const std::vector<cv::Point2d>& curve, cv::Point2d p) {
  double best = std::numeric_limits<double>::infinity();
  if (curve.size() == 1) return std::hypot(curve[0].x - p.x, curve[0].y - p.y);
  for (size_t i = 0; i + 1 < curve.size(); ++i) {
    const cv::Point2d a = curve[i], b = curve[i + 1];
    const cv::Point2d ab = b - a;
    const double len2 = ab.dot(ab);
    const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const cv::Point2d q = a + t * ab;
    best = std::min(best, std::hypot(q.x - p.x, q.y - p.y));
  }
  return best;
}

std::optional<Eigen::Vector3d> TriangulateRays(const std::vector<Ray3d>& rays) {
  if (rays.size() < 2) return std::nullopt;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Ray3d& r : rays) {
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - r.dir * r.dir.transpose();
    A += P;
    b += P * r.origin_mm;
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(A);
  const auto s = svd.singularValues();
  if (s(2) < 1e-9 * s(0)) return std::nullopt;
  return Eigen::Vector3d(A.ldlt().solve(b));
}

std::optional<Triangulation> TriangulatePixels(const Rig& rig, const std::vector<int>& views,
                                               const std::vector<cv::Point2d>& pixels) {
  std::vector<Ray3d> rays;
  for (size_t i = 0; i < views.size(); ++i) rays.push_back(PixelRay3d(rig, views[i], pixels[i]));
  auto X = TriangulateRays(rays);
  if (!X) return std::nullopt;
  Triangulation t;
  t.point_mm = *X;
  for (size_t i = 0; i < views.size(); ++i) {
    auto p = rig.Project(views[i], *X);
    if (!p) return std::nullopt;
    t.max_error_px = std::max(t.max_error_px, std::hypot(p->x() - pixels[i].x, p->y() - pixels[i].y));
  }
  return t;
}

ViewAssociation AssociateViews(const Rig& rig, int front_view,
                               const std::vector<cv::Point2d>& front, int mirror_view,
                               const std::vector<cv::Point2d>& mirror,
                               const AssociationOptions& opt) {
  const int nf = static_cast<int>(front.size()), nm = static_cast<int>(mirror.size());
  ViewAssociation out;
  out.front_to_mirror.assign(nf, -1);
  out.ambiguous.assign(nf, false);
  const MirrorPlane* plane =
      rig.views.at(mirror_view).plane ? &*rig.views.at(mirror_view).plane : nullptr;
  // Candidate pairs: small reprojection error, plausible depth, on the camera's side of the
  // mirror.
  struct Cand {
    double err = 0, z = 0;
  };
  std::vector<std::vector<std::optional<Cand>>> cand(nf, std::vector<std::optional<Cand>>(nm));
  std::vector<Ray3d> fr(nf), mr(nm);
  for (int i = 0; i < nf; ++i) fr[i] = PixelRay3d(rig, front_view, front[i]);
  for (int j = 0; j < nm; ++j) mr[j] = PixelRay3d(rig, mirror_view, mirror[j]);
  for (int i = 0; i < nf; ++i) {
    for (int j = 0; j < nm; ++j) {
      // Cheap reject: the angle between the rays' closest points.
      auto X = TriangulateRays({fr[i], mr[j]});
      if (!X || X->z() < opt.near_mm || X->z() > opt.far_mm) continue;
      if (plane && plane->normal.dot(*X) - plane->d_mm > 0) continue;
      auto pf = rig.Project(front_view, *X);
      auto pm = rig.Project(mirror_view, *X);
      if (!pf || !pm) continue;
      const double err = std::max(std::hypot(pf->x() - front[i].x, pf->y() - front[i].y),
                                  std::hypot(pm->x() - mirror[j].x, pm->y() - mirror[j].y));
      if (err > opt.epipolar_tol_px) continue;
      cand[i][j] = Cand{err, X->z()};
    }
  }
  std::vector<std::vector<double>> cost(nf, std::vector<double>(nm, internal::kNoEdge));
  for (int i = 0; i < nf; ++i)
    for (int j = 0; j < nm; ++j)
      if (cand[i][j]) cost[i][j] = cand[i][j]->err * cand[i][j]->err;
  // Leaving a marker unmatched costs as much as a pair at the gate.
  const double tol2 = opt.epipolar_tol_px * opt.epipolar_tol_px;
  const std::vector<int> match = internal::SolveGatedAssignment(cost, tol2);
  std::vector<bool> used(nm, false);
  for (int i = 0; i < nf; ++i) {
    const int j = match[i];
    if (j < 0) continue;
    out.front_to_mirror[i] = j;
    used[j] = true;
  }
  // Ambiguity: a different partner (for the row or the column) within the margin.
  for (int i = 0; i < nf; ++i) {
    const int j = match[i];
    if (j < 0) continue;
    const double e = cand[i][j]->err;
    for (int k = 0; k < nm; ++k)
      if (k != j && cand[i][k] && cand[i][k]->err < e + opt.ambiguity_margin_px)
        out.ambiguous[i] = true;
    for (int r = 0; r < nf; ++r)
      if (r != i && cand[r][j] && cand[r][j]->err < e + opt.ambiguity_margin_px) out.ambiguous[i] = true;
  }
  for (int j = 0; j < nm; ++j)
    if (!used[j]) out.unmatched_mirror.push_back(j);
  return out;
}

}  // namespace mirrorcap
