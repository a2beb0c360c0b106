// The rig adjustment's cost functors against numeric derivatives (Ceres GradientChecker).

#include <gtest/gtest.h>
#include <ceres/ceres.h>
#include <ceres/gradient_checker.h>

#include "corner_costs.h"

using namespace mirrorcap::internal;

TEST(CornerCosts, AutomaticDerivativesMatchNumeric) {
  double intrinsics[9] = {1000, 1005, 640, 360, -0.1, 0.03, 0.001, -0.0007, 0.01};
  double pose[6] = {0.2, -0.3, 0.1, -40, 25, 520};
  double normal[3] = {-0.9, 0.02, 0.43};
  const double len = std::sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
  for (double& n : normal) n /= len;
  double d[1] = {310};
  const Eigen::Vector3d board(36, 24, 0);
  const Eigen::Vector2d px(700, 300);
  ceres::NumericDiffOptions numeric;
  ceres::GradientChecker::ProbeResults results;

  ceres::AutoDiffCostFunction<FrontCornerCost, 2, 9, 6> front(new FrontCornerCost(board, px));
  ceres::GradientChecker front_checker(&front, static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), numeric);
  std::vector<double*> front_params{intrinsics, pose};
  EXPECT_TRUE(front_checker.Probe(front_params.data(), 1e-7, &results)) << results.error_log;

  ceres::AutoDiffCostFunction<MirrorCornerCost, 2, 9, 6, 3, 1> mirror(new MirrorCornerCost(board, px));
  ceres::GradientChecker mirror_checker(&mirror, static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), numeric);
  std::vector<double*> mirror_params{intrinsics, pose, normal, d};
  EXPECT_TRUE(mirror_checker.Probe(mirror_params.data(), 1e-7, &results)) << results.error_log;
}

TEST(CornerCosts, MirrorCostIsTheReflectedFrontCost) {
  double intrinsics[9] = {900, 900, 320, 240, 0, 0, 0, 0, 0};
  double pose[6] = {0, 0, 0, 0, 0, 500};
  const Eigen::Vector3d board(10, 5, 0);
  // A plane far to the side reflects the point to x' = 2d - x; project that directly.
  double normal[3] = {1, 0, 0}, d[1] = {200};
  double r_mirror[2], r_front[2];
  MirrorCornerCost(board, {0, 0})(intrinsics, pose, normal, d, r_mirror);
  double moved_pose[6] = {0, 0, 0, 2 * 200 - 2 * 10, 0, 500};  // board x=10 -> 390
  FrontCornerCost(board, {0, 0})(intrinsics, moved_pose, r_front);
  EXPECT_NEAR(r_mirror[0], r_front[0], 1e-9);
  EXPECT_NEAR(r_mirror[1], r_front[1], 1e-9);
  EXPECT_NEAR(r_mirror[0], (390.0 / 500.0) * 900 + 320, 1e-9);
}
