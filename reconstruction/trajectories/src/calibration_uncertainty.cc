#include "mirrorcap/trajectories/calibration_uncertainty.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>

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

// The measured points sampled evenly, with their nominal pixels.
std::vector<Sample> SamplePoints(const Rig& rig, const Trajectories& t, int max_points) {
  std::vector<int> measured;
  for (int i = 0; i < int(t.points.size()); ++i)
    if (t.points[i].status == PointStatus::kMeasured) measured.push_back(i);
  std::vector<Sample> samples;
  if (measured.empty()) return samples;
  const size_t stride = std::max<size_t>(1, measured.size() / std::max(1, max_points));
  for (size_t k = 0; k < measured.size(); k += stride) {
    const Point3D& p = t.points[measured[k]];
    Sample s{p.position_mm, {}};
    for (int v = 0; v < int(rig.views.size()) && v < kMaxTrajectoryViews; ++v) {
      if (!(p.views_used & (1u << v))) continue;
      if (const auto px = rig.Project(v, p.position_mm)) s.pixels.push_back({v, *px});
    }
    if (s.pixels.size() >= 2) samples.push_back(std::move(s));
  }
  return samples;
}

void Summarise(std::vector<double> sigma, CalibrationUncertainty* u) {
  std::sort(sigma.begin(), sigma.end());
  std::sort(u->sources_mm.begin(), u->sources_mm.end(),
            [](const auto& a, const auto& b) { return a.second > b.second; });
  u->points = static_cast<int>(sigma.size());
  if (sigma.empty()) return;
  u->median_mm = sigma[sigma.size() / 2];
  u->p95_mm = sigma[std::min(sigma.size() - 1, size_t(std::ceil(0.95 * (sigma.size() - 1))))];
  u->max_mm = sigma.back();
}

// With the joint covariance: D C D^T per point.
CalibrationUncertainty FromCovariance(const Rig& rig, const Trajectories& t, int max_points) {
  CalibrationUncertainty u;
  u.from_covariance = true;
  const std::vector<std::string>& names = rig.covariance_parameters;
  const size_t n = names.size();
  const std::vector<Sample> samples = SamplePoints(rig, t, max_points);
  if (samples.empty()) return u;
  // Per parameter: the points' derivatives (mm per unit), by a step of its 1-sigma.
  std::vector<std::vector<Eigen::Vector3d>> deriv(n);
  std::vector<std::string> group(n);
  const char* kCamera[9] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  for (size_t i = 0; i < n; ++i) {
    const double h = std::sqrt(std::max(0.0, rig.covariance[i * n + i]));
    deriv[i].assign(samples.size(), Eigen::Vector3d::Zero());
    group[i] = names[i];
    if (!(h > 0)) continue;
    Rig moved = rig;
    bool known = false;
    for (int c = 0; c < 9 && !known; ++c)
      if (names[i] == kCamera[c]) {
        std::array<double, 9> p = moved.camera.Packed();
        p[c] += h;
        moved.camera = CameraIntrinsics::FromPacked(p.data());
        known = true;
      }
    const auto dot = names[i].find('.');
    if (!known && dot != std::string::npos) {
      const int v = rig.ViewIndex(names[i].substr(0, dot));
      const std::string what = names[i].substr(dot + 1);
      if (v >= 0 && moved.views[v].plane) {
        auto& plane = *moved.views[v].plane;
        if (what == "d_mm") plane.d_mm += h, known = true;
        for (int c = 0; c < 3; ++c)
          if (what == std::string("n") + "xyz"[c]) {
            plane.normal[c] += h;
            plane.normal.normalize();
            known = true;
            group[i] = names[i].substr(0, dot) + ".normal";
          }
      }
    }
    if (!known) continue;
    for (size_t k = 0; k < samples.size(); ++k) {
      Eigen::Vector3d x;
      if (TriangulateLinear(moved, samples[k].pixels, &x)) deriv[i][k] = (x - samples[k].point_mm) / h;
    }
  }
  std::vector<double> sigma(samples.size());
  std::map<std::string, double> group_sum2;
  for (size_t k = 0; k < samples.size(); ++k) {
    double total = 0;
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j < n; ++j) {
        const double c = rig.covariance[i * n + j] * deriv[i][k].dot(deriv[j][k]);
        total += c;
        if (group[i] == group[j]) group_sum2[group[i]] += c;
      }
    sigma[k] = std::sqrt(std::max(0.0, total));
  }
  for (const auto& [g, s2] : group_sum2)
    if (s2 > 0) u.sources_mm.push_back({g, std::sqrt(s2 / samples.size())});
  Summarise(sigma, &u);
  return u;
}

}  // namespace

CalibrationUncertainty EstimateCalibrationUncertainty(const Rig& rig,
                                                      const std::map<std::string, double>& stddev,
                                                      const Trajectories& t, int max_points) {
  const size_t ncov = rig.covariance_parameters.size();
  if (ncov > 0 && rig.covariance.size() == ncov * ncov) return FromCovariance(rig, t, max_points);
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

  const std::vector<Sample> samples = SamplePoints(rig, t, max_points);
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
  std::vector<double> sigma(total2.size());
  for (size_t k = 0; k < total2.size(); ++k) sigma[k] = std::sqrt(total2[k]);
  Summarise(sigma, &u);
  return u;
}

std::string DescribeCalibrationUncertainty(const CalibrationUncertainty& u) {
  if (!u.available()) return "calibration uncertainty: not known (the rig has no stddev)";
  char buf[200];
  std::snprintf(buf, sizeof buf,
                "calibration uncertainty at the points (1 sigma, from the rig's %s, %d points): "
                "median %.3f mm, 95 %% %.3f mm, max %.3f mm",
                u.from_covariance ? "covariance" : "stddev, parameters taken as independent",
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
