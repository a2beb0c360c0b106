// The calibration's uncertainty turned into millimetres at the points
// (trajectories/calibration_uncertainty.h): checked against a Monte Carlo over rigs drawn from
// the same deviations, its scaling, its sources, and the rig.json round trip of the stddev.

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "mirrorcap/trajectories/calibration_uncertainty.h"
#include "mirrorcap/trajectories/triangulation.h"
#include "trajectories_synthetic.h"

using namespace mirrorcap;

namespace {

// Face points measured from the views that see them (front and each mirror in the image).
Trajectories MeasuredFace(const Rig& rig, int n) {
  Trajectories t;
  for (int i = 0; i < n; ++i) t.markers.push_back(mirrorcap::testing::MarkerName(i));
  t.views = {"front", "left", "right"};
  t.frame_count = 1;
  t.Resize();
  const auto pts = mirrorcap::testing::FacePoints(n, 7);
  for (int i = 0; i < n; ++i) {
    Point3D& p = t.at(0, i);
    std::uint8_t used = 0;
    for (int v = 0; v < 3; ++v)
      if (const auto uv = rig.Project(v, pts[i]); uv && mirrorcap::testing::InImage(rig, *uv)) used |= 1u << v;
    if (std::popcount(unsigned(used)) < 2) continue;
    p.position_mm = pts[i];
    p.status = PointStatus::kMeasured;
    p.views_used = p.views_observed = used;
  }
  return t;
}

// Adds each measured point's squared displacement when re-triangulated through `drawn` from
// the pixels `nominal` projects it to; counts the points that triangulated.
void AddDisplacements(const Rig& nominal, const Rig& drawn, const Trajectories& t,
                      std::vector<double>* sum2, std::vector<int>* count) {
  for (size_t k = 0; k < t.points.size(); ++k) {
    const Point3D& p = t.points[k];
    if (p.status != PointStatus::kMeasured) continue;
    std::vector<ViewObservation> obs;
    for (int v = 0; v < 3; ++v)
      if (p.views_used & (1u << v)) obs.push_back({v, *nominal.Project(v, p.position_mm)});
    Eigen::Vector3d x;
    if (!TriangulateLinear(drawn, obs, &x)) continue;
    (*sum2)[k] += (x - p.position_mm).squaredNorm();
    ++(*count)[k];
  }
}

// The median over the points of their RMS displacement.
double MedianRms(const std::vector<double>& sum2, const std::vector<int>& count) {
  std::vector<double> rms;
  for (size_t k = 0; k < sum2.size(); ++k)
    if (count[k]) rms.push_back(std::sqrt(sum2[k] / count[k]));
  std::sort(rms.begin(), rms.end());
  return rms[rms.size() / 2];
}

// The per-point RMS displacement over `draws` rigs drawn from `stddev` (independent Gaussian
// terms; a normal tilted by a Gaussian in each of the two directions across it, σ/√2 each),
// re-triangulated from the nominal pixels; the median over the points.
double MonteCarloMedianMm(const Rig& rig, const std::map<std::string, double>& stddev,
                          const Trajectories& t, int draws) {
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> sum2(t.points.size(), 0.0);
  std::vector<int> count(t.points.size(), 0);
  for (int d = 0; d < draws; ++d) {
    Rig r = rig;
    auto cam = r.camera.Packed();
    const char* names[9] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
    for (int i = 0; i < 9; ++i)
      if (stddev.count(names[i])) cam[i] += g(rng) * stddev.at(names[i]);
    r.camera = CameraIntrinsics::FromPacked(cam.data());
    for (auto& v : r.views) {
      if (!v.plane) continue;
      if (stddev.count(v.name + ".d_mm")) v.plane->d_mm += g(rng) * stddev.at(v.name + ".d_mm");
      if (stddev.count(v.name + ".normal_deg")) {
        const Eigen::Vector3d n = v.plane->normal;
        const Eigen::Vector3d e1 = n.cross(Eigen::Vector3d::UnitY()).normalized(), e2 = n.cross(e1).normalized();
        const double s = stddev.at(v.name + ".normal_deg") * M_PI / 180 / std::sqrt(2.0);
        v.plane->normal = (n + g(rng) * s * e1 + g(rng) * s * e2).normalized();
      }
    }
    AddDisplacements(rig, r, t, &sum2, &count);
  }
  return MedianRms(sum2, count);
}

const std::map<std::string, double> kStddev = {
    {"fx", 1.5}, {"fy", 1.5}, {"cx", 0.8}, {"k1", 0.002},
    {"left.d_mm", 0.25}, {"left.normal_deg", 0.03}, {"right.d_mm", 0.2}, {"right.normal_deg", 0.04}};

}  // namespace

TEST(CalibrationUncertainty, NotKnownWithoutStddev) {
  const Rig rig = mirrorcap::testing::MakeRig();
  const CalibrationUncertainty u = EstimateCalibrationUncertainty(rig, {}, MeasuredFace(rig, 40));
  EXPECT_FALSE(u.available());
  EXPECT_NE(DescribeCalibrationUncertainty(u).find("not known"), std::string::npos);
}

TEST(CalibrationUncertainty, AgreesWithAMonteCarloOverTheRigsDeviations) {
  const Rig rig = mirrorcap::testing::MakeRig();
  const Trajectories t = MeasuredFace(rig, 80);
  const CalibrationUncertainty u = EstimateCalibrationUncertainty(rig, kStddev, t);
  ASSERT_TRUE(u.available());
  EXPECT_GE(u.points, 60);
  const double mc = MonteCarloMedianMm(rig, kStddev, t, 400);
  EXPECT_GT(u.median_mm, 0.01);
  // First order and quadrature against 400 draws: within the draws' own scatter and more.
  EXPECT_NEAR(u.median_mm, mc, 0.15 * mc) << "estimate " << u.median_mm << " mm, Monte Carlo " << mc << " mm";
  EXPECT_LE(u.median_mm, u.p95_mm);
  EXPECT_LE(u.p95_mm, u.max_mm);
  // Named sources, largest first; the description names the largest.
  ASSERT_FALSE(u.sources_mm.empty());
  for (size_t i = 1; i < u.sources_mm.size(); ++i) EXPECT_GE(u.sources_mm[i - 1].second, u.sources_mm[i].second);
  EXPECT_NE(DescribeCalibrationUncertainty(u).find(u.sources_mm[0].first), std::string::npos);
}

TEST(CalibrationUncertainty, ScalesWithTheDeviationsAndFollowsTheirSource) {
  const Rig rig = mirrorcap::testing::MakeRig();
  const Trajectories t = MeasuredFace(rig, 60);
  std::map<std::string, double> twice = kStddev;
  for (auto& [k, v] : twice) v *= 2;
  const CalibrationUncertainty a = EstimateCalibrationUncertainty(rig, kStddev, t);
  const CalibrationUncertainty b = EstimateCalibrationUncertainty(rig, twice, t);
  EXPECT_NEAR(b.median_mm, 2 * a.median_mm, 0.03 * a.median_mm);
  // The left mirror's d alone: that is the only source, and only points the left mirror saw move.
  const CalibrationUncertainty d = EstimateCalibrationUncertainty(rig, {{"left.d_mm", 0.5}}, t);
  ASSERT_EQ(d.sources_mm.size(), 1u);
  EXPECT_EQ(d.sources_mm[0].first, "left.d_mm");
  EXPECT_GT(d.max_mm, 0.05);
}

TEST(RigStddev, ReadWithTheRigAndWrittenBack) {
  Rig rig = mirrorcap::testing::MakeRig();
  rig.stddev = {{"fx", 0.4}, {"left.d_mm", 0.12}, {"left.normal_deg", 0.01}};
  nlohmann::json j = RigToJson(rig);
  EXPECT_DOUBLE_EQ(j["stddev"]["left"]["d_mm"].get<double>(), 0.12);
  j["stddev"]["cy"] = "not a number";  // informative: left out, not refused
  j["stddev"]["right"] = {{"d_mm", -1.0}};
  const Rig back = RigFromJson(j, "test rig");
  EXPECT_EQ(back.stddev, rig.stddev);
  // Without stddev none is written.
  rig.stddev.clear();
  EXPECT_FALSE(RigToJson(rig).contains("stddev"));
}

// With the rig's joint covariance: correlated terms (a mirror's tilt against its offset, fx
// against cx) are followed, against a Monte Carlo drawing from that covariance; a correlation
// that makes two errors cancel gives less than the same deviations taken as independent.
TEST(CalibrationUncertainty, FollowsTheJointCovarianceWithItsCorrelations) {
  Rig rig = mirrorcap::testing::MakeRig();
  const Trajectories t = MeasuredFace(rig, 80);
  rig.covariance_parameters = {"fx", "cx", "left.nx", "left.d_mm"};
  // Deviations 1.5 px, 0.8 px, 0.003 (about 0.17 deg), 0.3 mm; fx-cx +0.5, nx-d -0.9.
  const double sd[4] = {1.5, 0.8, 0.003, 0.3};
  const double corr[4][4] = {{1, 0.5, 0, 0}, {0.5, 1, 0, 0}, {0, 0, 1, -0.9}, {0, 0, -0.9, 1}};
  Eigen::Matrix4d C;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) C(i, j) = corr[i][j] * sd[i] * sd[j];
  rig.covariance.assign(C.data(), C.data() + 16);  // symmetric: row- and column-major agree
  const CalibrationUncertainty u = EstimateCalibrationUncertainty(rig, {}, t);
  ASSERT_TRUE(u.available());
  EXPECT_TRUE(u.from_covariance);
  EXPECT_NE(DescribeCalibrationUncertainty(u).find("covariance"), std::string::npos);

  // Monte Carlo: rigs drawn from C (Cholesky), the points re-triangulated from their pixels.
  const Eigen::Matrix4d L = C.llt().matrixL();
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> sum2(t.points.size(), 0.0);
  std::vector<int> count(t.points.size(), 0);
  const int draws = 600;
  for (int d = 0; d < draws; ++d) {
    const Eigen::Vector4d z(g(rng), g(rng), g(rng), g(rng));
    const Eigen::Vector4d dp = L * z;
    Rig r = rig;
    r.camera.fx += dp[0];
    r.camera.cx += dp[1];
    auto& plane = *r.views[1].plane;
    plane.normal.x() += dp[2];
    plane.normal.normalize();
    plane.d_mm += dp[3];
    AddDisplacements(rig, r, t, &sum2, &count);
  }
  const double mc = MedianRms(sum2, count);
  EXPECT_NEAR(u.median_mm, mc, 0.15 * mc) << "estimate " << u.median_mm << " mm, Monte Carlo " << mc;

  // The correlations matter, both ways: a point's variance is linear in them, so the same
  // deviations with the correlations' signs flipped lie on the other side of the independent
  // answer (here the tilt and the offset add up; flipped, they cancel).
  Rig independent = rig, flipped = rig;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      independent.covariance[i * 4 + j] = i == j ? C(i, i) : 0.0;
      flipped.covariance[i * 4 + j] = i == j ? C(i, i) : -C(i, j);
    }
  const double ind = EstimateCalibrationUncertainty(independent, {}, t).median_mm;
  const double flip = EstimateCalibrationUncertainty(flipped, {}, t).median_mm;
  EXPECT_GT(std::abs(u.median_mm - ind), 0.05 * ind);
  EXPECT_LT(std::min(u.median_mm, flip), ind);
  EXPECT_GT(std::max(u.median_mm, flip), ind);
}
