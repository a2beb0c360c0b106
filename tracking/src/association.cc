#include "mirrorcap/tracking/association.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

#include "assignment.h"

namespace mirrorcap {


std::vector<Ray3d> PixelRays3d(const Rig& rig, int view, const std::vector<cv::Point2d>& px) {
  std::vector<Ray3d> rays(px.size());
  if (px.empty()) return rays;
  const CameraIntrinsics& c = rig.camera;
  const cv::Matx33d K(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  const std::vector<double> dist(c.dist.begin(), c.dist.end());
  std::vector<cv::Point2d> out;
  // Iterative undistortion to well below a thousandth of a pixel.
  cv::undistortPoints(px, out, K, dist, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-12));
  const RigView& rv = rig.views.at(view);
  for (size_t i = 0; i < px.size(); ++i) {
    Ray3d& ray = rays[i];
    ray.dir = Eigen::Vector3d(out[i].x, out[i].y, 1.0).normalized();
    if (rv.mirror && rv.plane) {
      const Eigen::Vector3d& n = rv.plane->normal;
      ray.origin_mm = rv.plane->Reflect(Eigen::Vector3d::Zero());
      ray.dir = (ray.dir - 2 * n.dot(ray.dir) * n).normalized();
    }
  }
  return rays;
}

Ray3d PixelRay3d(const Rig& rig, int view, cv::Point2d px) {
  return PixelRays3d(rig, view, {px})[0];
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

// Pixel distances: cv::norm of a point is the plain root (std::hypot's care against overflow
// cost 3-4 % of a tracked frame).
double DistanceToCurve(const std::vector<cv::Point2d>& curve, cv::Point2d p) {
  double best = std::numeric_limits<double>::infinity();
  if (curve.size() == 1) return cv::norm(curve[0] - p);
  for (size_t i = 0; i + 1 < curve.size(); ++i) {
    const cv::Point2d a = curve[i], b = curve[i + 1];
    const cv::Point2d ab = b - a;
    const double len2 = ab.dot(ab);
    const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const cv::Point2d q = a + t * ab;
    best = std::min(best, cv::norm(q - p));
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
  // A is symmetric positive semidefinite: its eigenvalues are its singular values, and the
  // closed-form 3x3 solver is a tenth of an SVD's cost.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(A, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d s = es.eigenvalues();  // ascending
  if (s(0) < 1e-9 * s(2)) return std::nullopt;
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
    t.max_error_px = std::max(t.max_error_px, cv::norm(cv::Point2d(p->x(), p->y()) - pixels[i]));
  }
  return t;
}

std::vector<std::vector<PairCandidate>> FindPairCandidates(
    const Rig& rig, int front_view, const std::vector<cv::Point2d>& front, int mirror_view,
    const std::vector<cv::Point2d>& mirror, const AssociationOptions& opt) {
  return FindPairCandidates(rig, front_view, front, PixelRays3d(rig, front_view, front),
                            mirror_view, mirror, PixelRays3d(rig, mirror_view, mirror), opt);
}

std::vector<std::vector<PairCandidate>> FindPairCandidates(
    const Rig& rig, int front_view, const std::vector<cv::Point2d>& front,
    const std::vector<Ray3d>& fr, int mirror_view, const std::vector<cv::Point2d>& mirror,
    const std::vector<Ray3d>& mr, const AssociationOptions& opt) {
  const int nf = static_cast<int>(front.size()), nm = static_cast<int>(mirror.size());
  std::vector<std::vector<PairCandidate>> out(nf);
  const MirrorPlane* plane =
      rig.views.at(mirror_view).plane ? &*rig.views.at(mirror_view).plane : nullptr;
  for (int i = 0; i < nf; ++i) {
    for (int j = 0; j < nm; ++j) {
      auto X = TriangulateRays({fr[i], mr[j]});
      if (!X || X->z() < opt.near_mm || X->z() > opt.far_mm) continue;
      if (plane && plane->normal.dot(*X) - plane->d_mm > 0) continue;
      auto pf = rig.Project(front_view, *X);
      auto pm = rig.Project(mirror_view, *X);
      if (!pf || !pm) continue;
      const double err = std::max(cv::norm(cv::Point2d(pf->x(), pf->y()) - front[i]),
                                  cv::norm(cv::Point2d(pm->x(), pm->y()) - mirror[j]));
      if (err > opt.epipolar_tol_px) continue;
      out[i].push_back({j, err, *X});
    }
  }
  return out;
}

namespace {

// Gated assignment of `cost` (unitless, 1 = leaving a row or a column unmatched) and, per
// matched row, how much worse the best assignment without that pair is.
struct Solved {
  std::vector<int> match;
  std::vector<double> margin;
};
Solved Solve(const std::vector<std::vector<double>>& cost) {
  Solved s;
  s.match = internal::SolveGatedAssignment(cost, 1.0);
  s.margin = internal::AssignmentMargins(cost, 1.0, s.match);
  return s;
}

}  // namespace

ViewAssociation AssociateViews(const Rig& rig, int front_view,
                               const std::vector<cv::Point2d>& front, int mirror_view,
                               const std::vector<cv::Point2d>& mirror,
                               const AssociationOptions& opt,
                               const std::vector<std::optional<Eigen::Vector3d>>& expected_mm) {
  const int nf = static_cast<int>(front.size()), nm = static_cast<int>(mirror.size());
  ViewAssociation out;
  out.front_to_mirror.assign(nf, -1);
  out.ambiguous.assign(nf, false);
  out.point_mm.assign(nf, Eigen::Vector3d::Zero());
  const double tol = opt.epipolar_tol_px, stol = opt.surface_tol_mm;
  const auto found = FindPairCandidates(rig, front_view, front, mirror_view, mirror, opt);
  // (A) By reprojection error alone: cost (err / tol)^2. A pair is ambiguous when another
  // assignment (the marker with another dot, or the dot with another marker, and whatever that
  // displaces in turn) is nearly as cheap without it: within the cost of an error
  // `ambiguity_margin_px` larger than the pair's.
  std::vector<std::vector<double>> cost_a(nf, std::vector<double>(nm, internal::kNoEdge));
  std::vector<std::vector<double>> err(nf, std::vector<double>(nm, 0.0));
  for (int i = 0; i < nf; ++i)
    for (const PairCandidate& c : found[i]) {
      cost_a[i][c.mirror] = (c.err_px / tol) * (c.err_px / tol);
      err[i][c.mirror] = c.err_px;
    }
  const Solved a = Solve(cost_a);
  for (int i = 0; i < nf; ++i) {
    const int j = a.match[i];
    if (j < 0) continue;
    const double e = err[i][j];
    const double margin =
        ((e + opt.ambiguity_margin_px) * (e + opt.ambiguity_margin_px) - e * e) / (tol * tol);
    out.front_to_mirror[i] = j;
    out.ambiguous[i] = a.margin[i] < margin;
  }
  // (B) Where the marker's 3D position is expected (the surface its neighbours describe), the
  // ambiguous pairs are settled by depth: the cost adds (distance from the expected point /
  // surface_tol)^2, and a pair is taken when that assignment prefers it by a clear margin (a
  // rival some 7 mm farther from the surface at the default tolerance). A pair (A) is sure of
  // is kept, but flagged if (B) prefers another dot for it.
  if (static_cast<int>(expected_mm.size()) == nf) {
    std::vector<std::vector<double>> cost_b = cost_a;
    for (int i = 0; i < nf; ++i) {
      if (!expected_mm[i]) continue;
      for (const PairCandidate& c : found[i]) {
        const double dist = (c.point_mm - *expected_mm[i]).norm() / stol;
        cost_b[i][c.mirror] += dist * dist;
      }
    }
    const Solved b = Solve(cost_b);
    constexpr double kDepthMargin = 0.5;
    std::vector<int> owner(nm, -1);
    for (int i = 0; i < nf; ++i)
      if (out.front_to_mirror[i] >= 0 && !out.ambiguous[i]) owner[out.front_to_mirror[i]] = i;
    for (int i = 0; i < nf; ++i) {
      const int jb = b.match[i];
      if (out.front_to_mirror[i] >= 0 && !out.ambiguous[i]) {
        if (jb >= 0 && jb != out.front_to_mirror[i]) out.ambiguous[i] = true;
        continue;
      }
      if (!expected_mm[i] || jb < 0 || b.margin[i] < kDepthMargin || owner[jb] >= 0) continue;
      out.front_to_mirror[i] = jb;
      out.ambiguous[i] = false;
      owner[jb] = i;
    }
    // A dot claimed by a settled pair is not also another marker's ambiguous guess.
    for (int i = 0; i < nf; ++i) {
      const int j = out.front_to_mirror[i];
      if (j >= 0 && out.ambiguous[i] && owner[j] >= 0 && owner[j] != i) out.front_to_mirror[i] = -1;
    }
  }
  std::vector<bool> used(nm, false);
  for (int i = 0; i < nf; ++i) {
    const int j = out.front_to_mirror[i];
    if (j < 0) continue;
    used[j] = true;
    for (const PairCandidate& c : found[i])
      if (c.mirror == j) out.point_mm[i] = c.point_mm;
  }
  for (int j = 0; j < nm; ++j)
    if (!used[j]) out.unmatched_mirror.push_back(j);
  return out;
}

}  // namespace mirrorcap
