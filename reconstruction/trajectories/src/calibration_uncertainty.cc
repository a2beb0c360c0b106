#include "mirrorcap/trajectories/calibration_uncertainty.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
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

// The deviations as a covariance with no correlations: the camera's terms and d as their
// variances; a normal's angle as a tilt of sigma/sqrt(2) in each of the two directions across
// it, i.e. the 3x3 block s^2 (e1 e1^T + e2 e2^T) over its components.
void IndependentCovariance(const std::map<std::string, double>& stddev, Rig* rig) {
  std::vector<std::string> names;
  std::vector<std::vector<double>> blocks;  // per group: its rows x rows block, row-major
  std::vector<int> rows;
  const char* kCamera[9] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  for (const char* c : kCamera)
    if (const auto it = stddev.find(c); it != stddev.end() && it->second > 0)
      names.push_back(c), blocks.push_back({it->second * it->second}), rows.push_back(1);
  for (const RigView& v : rig->views) {
    if (!v.plane) continue;
    if (const auto a = stddev.find(v.name + ".normal_deg"); a != stddev.end() && a->second > 0) {
      const Eigen::Vector3d n = v.plane->normal.normalized();
      Eigen::Vector3d e1 = n.cross(Eigen::Vector3d::UnitY());
      if (e1.norm() < 1e-6) e1 = n.cross(Eigen::Vector3d::UnitX());
      e1.normalize();
      const Eigen::Vector3d e2 = n.cross(e1).normalized();
      const double s = a->second * M_PI / 180 / std::sqrt(2.0);
      const Eigen::Matrix3d block = s * s * (e1 * e1.transpose() + e2 * e2.transpose());
      for (const char* c : {".nx", ".ny", ".nz"}) names.push_back(v.name + c);
      blocks.push_back(std::vector<double>(block.data(), block.data() + 9));  // symmetric
      rows.push_back(3);
    }
    if (const auto d = stddev.find(v.name + ".d_mm"); d != stddev.end() && d->second > 0)
      names.push_back(v.name + ".d_mm"), blocks.push_back({d->second * d->second}), rows.push_back(1);
  }
  const size_t n = names.size();
  rig->covariance_parameters = names;
  rig->covariance.assign(n * n, 0.0);
  size_t at = 0;
  for (size_t g = 0; g < blocks.size(); at += rows[g], ++g)
    for (int r = 0; r < rows[g]; ++r)
      for (int c = 0; c < rows[g]; ++c) rig->covariance[(at + r) * n + at + c] = blocks[g][r * rows[g] + c];
}

}  // namespace

CalibrationUncertainty EstimateCalibrationUncertainty(const Rig& rig,
                                                      const std::map<std::string, double>& stddev,
                                                      const Trajectories& t, int max_points) {
  const size_t ncov = rig.covariance_parameters.size();
  if (ncov > 0 && rig.covariance.size() == ncov * ncov) return FromCovariance(rig, t, max_points);
  if (stddev.empty()) return {};
  Rig independent = rig;
  IndependentCovariance(stddev, &independent);
  if (independent.covariance_parameters.empty()) return {};
  CalibrationUncertainty u = FromCovariance(independent, t, max_points);
  u.from_covariance = false;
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
