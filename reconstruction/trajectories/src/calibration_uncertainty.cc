#include "mirrorcap/trajectories/calibration_uncertainty.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>

#include <Eigen/Geometry>

#include "mirrorcap/trajectories/triangulation.h"

namespace mirrorcap {

namespace {

// One measured point and the pixels the nominal rig projects it to in the views it was made
// from.
struct Sample {
  Eigen::Vector3d point_mm;
  std::vector<ViewObservation> pixels;
};

// A rig with one parameter moved by `delta` (its 1-sigma, or a part of it for the normal's
// two tilt directions).
using Perturbation = std::function<void(Rig&)>;

}  // namespace

CalibrationUncertainty EstimateCalibrationUncertainty(const Rig& rig,
                                                      const std::map<std::string, double>& stddev,
                                                      const Trajectories& t, int max_points) {
  CalibrationUncertainty u;
  if (stddev.empty()) return u;
  // The perturbations: the camera's terms, and per mirror its d and the two tilts of its
  // normal (the stddev is of the normal's angle; each tilt direction gets 1/sqrt(2) of it).
  std::vector<std::pair<std::string, std::vector<Perturbation>>> params;
  const char* kCamera[9] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  for (int i = 0; i < 9; ++i) {
    const auto it = stddev.find(kCamera[i]);
    if (it == stddev.end() || it->second <= 0) continue;
    const double s = it->second;
    params.push_back({kCamera[i], {[i, s](Rig& r) {
                        std::array<double, 9> p = r.camera.Packed();
                        p[i] += s;
                        r.camera = CameraIntrinsics::FromPacked(p.data());
                      }}});
  }
  for (int v = 0; v < int(rig.views.size()); ++v) {
    if (!rig.views[v].plane) continue;
    const std::string& name = rig.views[v].name;
    if (const auto d = stddev.find(name + ".d_mm"); d != stddev.end() && d->second > 0)
      params.push_back({name + ".d_mm", {[v, s = d->second](Rig& r) { r.views[v].plane->d_mm += s; }}});
    if (const auto a = stddev.find(name + ".normal_deg"); a != stddev.end() && a->second > 0) {
      const Eigen::Vector3d n = rig.views[v].plane->normal.normalized();
      Eigen::Vector3d e1 = n.cross(Eigen::Vector3d::UnitY());
      if (e1.norm() < 1e-6) e1 = n.cross(Eigen::Vector3d::UnitX());
      e1.normalize();
      const Eigen::Vector3d e2 = n.cross(e1).normalized();
      const double tilt = a->second * M_PI / 180 / std::sqrt(2.0);
      std::vector<Perturbation> tilts;
      for (const Eigen::Vector3d& axis : {e1, e2})
        tilts.push_back([v, axis, tilt](Rig& r) {
          auto& plane = *r.views[v].plane;
          plane.normal = (Eigen::AngleAxisd(tilt, axis) * plane.normal).normalized();
        });
      params.push_back({name + ".normal_deg", tilts});
    }
  }
  if (params.empty()) return u;

  // The sampled points, with their nominal pixels.
  std::vector<int> measured;
  for (int i = 0; i < int(t.points.size()); ++i)
    if (t.points[i].status == PointStatus::kMeasured) measured.push_back(i);
  if (measured.empty()) return u;
  const size_t stride = std::max<size_t>(1, measured.size() / std::max(1, max_points));
  std::vector<Sample> samples;
  for (size_t k = 0; k < measured.size(); k += stride) {
    const Point3D& p = t.points[measured[k]];
    Sample s{p.position_mm, {}};
    for (int v = 0; v < int(rig.views.size()) && v < kMaxTrajectoryViews; ++v) {
      if (!(p.views_used & (1u << v))) continue;
      if (const auto px = rig.Project(v, p.position_mm)) s.pixels.push_back({v, *px});
    }
    if (s.pixels.size() >= 2) samples.push_back(std::move(s));
  }
  if (samples.empty()) return u;

  std::vector<double> total2(samples.size(), 0.0);
  for (const auto& [name, moves] : params) {
    double sum2 = 0;
    int n = 0;
    for (const Perturbation& move : moves) {
      Rig moved = rig;
      move(moved);
      for (size_t k = 0; k < samples.size(); ++k) {
        Eigen::Vector3d x;
        if (!TriangulateLinear(moved, samples[k].pixels, &x)) continue;
        const double d2 = (x - samples[k].point_mm).squaredNorm();
        total2[k] += d2;
        sum2 += d2;
        ++n;
      }
    }
    // Over the points (the tilts' two parts of one parameter add up per point).
    if (n > 0) u.sources_mm.push_back({name, std::sqrt(sum2 * moves.size() / n)});
  }
  std::sort(u.sources_mm.begin(), u.sources_mm.end(),
            [](const auto& a, const auto& b) { return a.second > b.second; });
  std::vector<double> sigma(total2.size());
  for (size_t k = 0; k < total2.size(); ++k) sigma[k] = std::sqrt(total2[k]);
  std::sort(sigma.begin(), sigma.end());
  u.points = static_cast<int>(sigma.size());
  u.median_mm = sigma[sigma.size() / 2];
  u.p95_mm = sigma[std::min(sigma.size() - 1, size_t(std::ceil(0.95 * (sigma.size() - 1))))];
  u.max_mm = sigma.back();
  return u;
}

std::string DescribeCalibrationUncertainty(const CalibrationUncertainty& u) {
  if (!u.available()) return "calibration uncertainty: not known (the rig has no stddev)";
  char buf[160];
  std::snprintf(buf, sizeof buf,
                "calibration uncertainty at the points (1 sigma, from the rig's stddev, %d points): "
                "median %.3f mm, 95 %% %.3f mm, max %.3f mm",
                u.points, u.median_mm, u.p95_mm, u.max_mm);
  std::string out = buf;
  for (size_t i = 0; i < u.sources_mm.size() && i < 3; ++i) {
    std::snprintf(buf, sizeof buf, "%s%s %.3f mm", i == 0 ? "; largest sources: " : ", ",
                  u.sources_mm[i].first.c_str(), u.sources_mm[i].second);
    out += buf;
  }
  return out;
}

}  // namespace mirrorcap
