// The paper's RBF warp: exact interpolation, side conditions, affine reproduction, the dense
// map against exact evaluation, and refusal of singular systems.

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/details/rbf_warp.h"

using namespace mirrorcap;

namespace {

std::vector<cv::Point2d> RandomPoints(int n, cv::Size size, double min_sep, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(5, size.width - 6), uy(5, size.height - 6);
  std::vector<cv::Point2d> pts;
  int tries = 0;
  while (static_cast<int>(pts.size()) < n && tries++ < 100000) {
    cv::Point2d p(ux(rng), uy(rng));
    bool ok = true;
    for (const auto& q : pts) ok = ok && cv::norm(p - q) >= min_sep;
    if (ok) pts.push_back(p);
  }
  return pts;
}

cv::Point2d SmoothMotion(cv::Point2d p) {
  return {p.x + 6 * std::sin(p.y / 70.0) + 2.0 * std::cos(p.x / 25.0),
          p.y + 4 * std::cos(p.x / 90.0) - 3.0 * std::sin(p.y / 30.0 + 1)};
}

}  // namespace

TEST(RbfWarp, InterpolatesMarkersAndMeetsSideConditions) {
  const auto from = RandomPoints(60, {480, 360}, 20, 1);
  std::vector<cv::Point2d> to;
  for (const auto& p : from) to.push_back(SmoothMotion(p));
  RbfOptions o;
  RbfBasis basis;
  const RbfFitStatus st = basis.Factorize(from, o);
  ASSERT_TRUE(st.ok) << st.message;
  EXPECT_GT(st.condition, 1.0);
  const RbfWarp2D w = RbfWarp2D::Fit(basis, to);
  double max_err = 0;
  for (size_t i = 0; i < from.size(); ++i) max_err = std::max(max_err, cv::norm(w(from[i]) - to[i]));
  EXPECT_LT(max_err, 1e-8);
  cv::Point2d sum_c(0, 0), sum_cx(0, 0), sum_cy(0, 0);
  for (size_t i = 0; i < from.size(); ++i) {
    sum_c += w.weights()[i];
    sum_cx += w.weights()[i] * from[i].x;
    sum_cy += w.weights()[i] * from[i].y;
  }
  EXPECT_LT(cv::norm(sum_c), 1e-9);
  EXPECT_LT(cv::norm(sum_cx), 1e-6);
  EXPECT_LT(cv::norm(sum_cy), 1e-6);
}

TEST(RbfWarp, ReproducesAffineMapsAndIdentityExactly) {
  const auto from = RandomPoints(40, {400, 300}, 20, 2);
  std::vector<cv::Point2d> aff, same = from;
  for (const auto& p : from) aff.push_back({1.02 * p.x - 0.05 * p.y + 7.5, 0.03 * p.x + 0.98 * p.y - 4});
  const RbfWarp2D wa = FitRbfWarp(from, aff, {}, "t");
  for (const auto& c : wa.weights()) EXPECT_LT(cv::norm(c), 1e-9);
  const cv::Point2d q(123.4, 211.9);
  EXPECT_NEAR(wa(q).x, 1.02 * q.x - 0.05 * q.y + 7.5, 1e-8);
  EXPECT_NEAR(wa(q).y, 0.03 * q.x + 0.98 * q.y - 4, 1e-8);
  // Equal centres and values: zero displacement, bit-exact identity map.
  const RbfWarp2D wi = FitRbfWarp(from, same, {}, "t");
  const cv::Mat map = wi.EvalMap({400, 300});
  for (int y = 0; y < 300; y += 7)
    for (int x = 0; x < 400; x += 5) {
      ASSERT_EQ(map.at<cv::Vec2f>(y, x)[0], static_cast<float>(x));
      ASSERT_EQ(map.at<cv::Vec2f>(y, x)[1], static_cast<float>(y));
    }
}

TEST(RbfWarp, MaternKernelInterpolatesAndItsCoarseMapIsAccurate) {
  // The smooth kernel the refined pipeline uses: it interpolates the markers exactly, keeps the
  // side conditions, and its dense map needs no cusp correction (cubic between nodes).
  const cv::Size size(720, 480);
  const auto from = RandomPoints(300, size, 18, 3);
  std::vector<cv::Point2d> to;
  for (const auto& p : from) to.push_back(SmoothMotion(p));
  RbfOptions o;
  o.kernel = RbfKernel::kMatern32;
  const RbfWarp2D w = FitRbfWarp(from, to, o, "t");
  double at_markers = 0;
  cv::Point2d sum_c(0, 0);
  for (size_t i = 0; i < from.size(); ++i) {
    at_markers = std::max(at_markers, cv::norm(w(from[i]) - to[i]));
    sum_c += w.weights()[i];
  }
  EXPECT_LT(at_markers, 1e-6);
  EXPECT_LT(cv::norm(sum_c), 1e-6);
  for (int step : {4, 8}) {
    o.grid_step_px = step;
    const cv::Mat map = FitRbfWarp(from, to, o, "t").EvalMap(size);
    double max_err = 0;
    for (int y = 0; y < size.height; y += 3)
      for (int x = 0; x < size.width; x += 3) {
        const cv::Point2d e = w({double(x), double(y)});
        const cv::Vec2f m = map.at<cv::Vec2f>(y, x);
        max_err = std::max(max_err, std::hypot(m[0] - e.x, m[1] - e.y));
      }
    std::printf("Matern grid step %d: max |map - exact| %.4f px\n", step, max_err);
    // Cubic between the nodes: measured 0.001 / 0.010 px (bilinear was 0.023 / 0.081 px); the
    // refined pipeline evaluates this kernel at step 8.
    EXPECT_LT(max_err, step <= 4 ? 0.003 : 0.02) << "step " << step;
  }
}

TEST(RbfWarp, CoarseGridMapMatchesExactEvaluation) {
  const cv::Size size(720, 480);
  const auto from = RandomPoints(300, size, 18, 3);
  ASSERT_EQ(from.size(), 300u);
  std::vector<cv::Point2d> to;
  for (const auto& p : from) to.push_back(SmoothMotion(p));
  for (int step : {4, 8, 16}) {
    RbfOptions o;
    o.grid_step_px = step;
    const RbfWarp2D w = FitRbfWarp(from, to, o, "t");
    const cv::Mat map = w.EvalMap(size);
    double max_err = 0, near_err = 0;
    for (int y = 0; y < size.height; y += 3)
      for (int x = 0; x < size.width; x += 3) {
        const cv::Point2d e = w({double(x), double(y)});
        const cv::Vec2f m = map.at<cv::Vec2f>(y, x);
        max_err = std::max(max_err, std::hypot(m[0] - e.x, m[1] - e.y));
      }
    // Right at the markers, where the cusp of exp(-r/k) lives.
    for (const auto& p : from) {
      const int x = cvRound(p.x), y = cvRound(p.y);
      const cv::Point2d e = w({double(x), double(y)});
      const cv::Vec2f m = map.at<cv::Vec2f>(y, x);
      near_err = std::max(near_err, std::hypot(m[0] - e.x, m[1] - e.y));
    }
    std::printf("grid step %2d: max |map - exact| %.4f px (at markers %.4f px)\n", step, max_err, near_err);
    EXPECT_LT(max_err, step <= 8 ? 0.05 : 0.15) << "step " << step;
    EXPECT_LT(near_err, step <= 8 ? 0.03 : 0.1) << "step " << step;
  }
}

TEST(RbfWarp, RefusesCoincidentAndCollinearMarkers) {
  std::vector<cv::Point2d> pts = {{10, 10}, {100, 20}, {50, 80}, {100, 20.1}};
  std::vector<std::string> names = {"A", "B", "C", "D"};
  RbfBasis b;
  RbfFitStatus st = b.Factorize(pts, {}, &names);
  EXPECT_FALSE(st.ok);
  EXPECT_NE(st.message.find("B and D"), std::string::npos) << st.message;
  EXPECT_FALSE(b.ok());
  st = b.Factorize({{0, 0}, {10, 10}, {20, 20}, {30, 30}}, {});
  EXPECT_FALSE(st.ok);
  EXPECT_NE(st.message.find("collinear"), std::string::npos) << st.message;
  st = b.Factorize({{0, 0}, {10, 10}}, {});
  EXPECT_FALSE(st.ok);
  // Very close (but separated) markers with a huge kernel: ill-conditioned, refused.
  RbfOptions wide;
  wide.k_px = 1e7;
  wide.min_separation_px = 0.0;
  st = b.Factorize({{0, 0}, {100, 0}, {0, 100}, {100, 100}, {50, 50}, {50.001, 50}}, wide);
  EXPECT_FALSE(st.ok);
  EXPECT_NE(st.message.find("ill-conditioned"), std::string::npos) << st.message;
  EXPECT_THROW(FitRbfWarp(pts, pts, {}, "frame 3", &names), InputError);
  try {
    FitRbfWarp(pts, pts, {}, "frame 3", &names);
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("frame 3"), std::string::npos);
  }
}

TEST(RbfWarp, OptionsCheck) {
  std::string why;
  RbfOptions o;
  EXPECT_TRUE(o.Check(&why));
  o.k_px = 0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("k_px"), std::string::npos);
  o = {};
  o.grid_step_px = 0;
  EXPECT_FALSE(o.Check(&why));
  RbfBasis b;
  o.k_px = -1;
  EXPECT_FALSE(b.Factorize({{0, 0}, {10, 0}, {0, 10}}, o).ok);
}
