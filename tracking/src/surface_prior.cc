#include "surface_prior.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

namespace mirrorcap::internal {

SurfacePrior::SurfacePrior(std::vector<SurfaceSample> samples, int neighbours)
    : samples_(std::move(samples)), neighbours_(std::max(3, neighbours)) {}

std::optional<SurfacePrediction> SurfacePrior::Predict(const Ray3d& ray, cv::Point2d key_px,
                                                       int exclude_marker) const {
  std::vector<std::pair<double, int>> near;
  near.reserve(samples_.size());
  for (int i = 0; i < size(); ++i) {
    if (samples_[i].marker == exclude_marker) continue;
    const cv::Point2d d = samples_[i].key_px - key_px;
    near.emplace_back(d.dot(d), i);
  }
  if (near.size() < 3) return std::nullopt;
  const size_t k = std::min<size_t>(near.size(), neighbours_);
  std::partial_sort(near.begin(), near.begin() + k, near.end());
  near.resize(k);
  std::vector<double> w(k);
  std::vector<bool> keep(k, true);
  Eigen::Vector3d normal = -ray.dir, centre = Eigen::Vector3d::Zero();
  double rms = 0;
  // Weighted plane fit, then once more without the neighbours far off it (a wrong pair
  // among them, or a fold of the face such as the nose's side).
  for (int pass = 0; pass < 2; ++pass) {
    double sw = 0;
    centre.setZero();
    for (size_t i = 0; i < k; ++i) {
      w[i] = keep[i] ? 1.0 / (std::sqrt(near[i].first) + 5.0) : 0.0;
      sw += w[i];
      centre += w[i] * samples_[near[i].second].point_mm;
    }
    const int kept = static_cast<int>(std::count(keep.begin(), keep.end(), true));
    if (kept < 3 || sw <= 0) return std::nullopt;
    centre /= sw;
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (size_t i = 0; i < k; ++i) {
      const Eigen::Vector3d d = samples_[near[i].second].point_mm - centre;
      C += w[i] * d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
    const Eigen::Vector3d ev = es.eigenvalues();  // ascending
    // Neighbours nearly on a line span no plane: fall back to the plane facing the ray.
    normal = ev(1) > 0.01 * ev(2) ? Eigen::Vector3d(es.eigenvectors().col(0))
                                       : Eigen::Vector3d(-ray.dir);
    std::vector<double> res(k), kept_res;
    double s2 = 0;
    for (size_t i = 0; i < k; ++i) {
      res[i] = std::abs(normal.dot(samples_[near[i].second].point_mm - centre));
      if (keep[i]) {
        kept_res.push_back(res[i]);
        s2 += w[i] * res[i] * res[i];
      }
    }
    rms = std::sqrt(s2 / sw);
    if (pass == 0) {
      std::nth_element(kept_res.begin(), kept_res.begin() + kept_res.size() / 2, kept_res.end());
      const double limit = std::max(4.0, 3.0 * kept_res[kept_res.size() / 2]);
      int dropped = 0;
      for (size_t i = 0; i < k; ++i) {
        if (res[i] > limit && dropped < 2 && kept - dropped > 3) {
          keep[i] = false;
          ++dropped;
        }
      }
      if (dropped == 0) break;
    }
  }
  double den = normal.dot(ray.dir);
  if (std::abs(den) < 0.25) {  // the plane grazes the ray: use the depth of the neighbours
    normal = -ray.dir;
    den = -1;
  }
  double t = normal.dot(centre - ray.origin_mm) / den;
  if (!(t > 0)) return std::nullopt;
  // A face is curved (a plane through the neighbours lies a few mm behind a cheek): with
  // enough neighbours, fit the height above that plane as a quadric of the in-plane
  // coordinates and intersect the ray with it (a few Newton steps from the plane's point).
  if (std::count(keep.begin(), keep.end(), true) >= 8) {
    Eigen::Vector3d e1 = normal.unitOrthogonal(), e2 = normal.cross(e1);
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
    auto basis = [&](const Eigen::Vector3d& P) {
      const Eigen::Vector3d d = P - centre;
      const double x = e1.dot(d), y = e2.dot(d);
      Eigen::Matrix<double, 6, 1> f;
      f << 1, x, y, x * x, x * y, y * y;
      return f;
    };
    for (size_t i = 0; i < k; ++i) {
      if (!keep[i]) continue;
      const Eigen::Vector3d& P = samples_[near[i].second].point_mm;
      const auto f = basis(P);
      A += w[i] * f * f.transpose();
      b += w[i] * f * normal.dot(P - centre);
    }
    A.diagonal().tail<3>().array() += 1e-6 * A.trace();  // mild ridge: flat when unsure
    const Eigen::Matrix<double, 6, 1> q = A.ldlt().solve(b);
    double tq = t;
    bool ok = q.allFinite();
    double s2 = 0, sw = 0;
    for (size_t i = 0; i < k; ++i) {
      if (!keep[i]) continue;
      const Eigen::Vector3d& P = samples_[near[i].second].point_mm;
      const double r = normal.dot(P - centre) - basis(P).dot(q);
      s2 += w[i] * r * r;
      sw += w[i];
    }
    const double quadric_rms = sw > 0 ? std::sqrt(s2 / sw) : rms;
    for (int it = 0; it < 8 && ok; ++it) {
      auto g = [&](double tt) {
        const Eigen::Vector3d P = ray.origin_mm + tt * ray.dir;
        return normal.dot(P - centre) - basis(P).dot(q);
      };
      const double g0 = g(tq), g1 = g(tq + 0.1);
      const double slope = (g1 - g0) / 0.1;
      if (std::abs(slope) < 1e-3) { ok = false; break; }
      tq -= g0 / slope;
      if (std::abs(g0) < 1e-3) break;
    }
    if (ok && std::abs(tq - t) < 30) {
      t = tq;
      rms = quadric_rms;
    }
  }
  return SurfacePrediction{ray.origin_mm + t * ray.dir, rms};
}

}  // namespace mirrorcap::internal
