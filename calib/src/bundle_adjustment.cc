#include "bundle_adjustment.h"

#include <cmath>
#include <memory>

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "corner_costs.h"

namespace mirrorcap::internal {
namespace {

Eigen::Vector2d Residual(const BaProblem& p, const BaObservation& o) {
  double r[2] = {0, 0};
  const double* pose = p.poses[o.pose].data();
  if (p.view_is_mirror[o.view]) {
    const auto& plane = p.planes[o.view];
    MirrorCornerCost(o.board_mm, o.px)(p.intrinsics.data(), pose, plane.data(), &plane[3], r);
  } else {
    FrontCornerCost(o.board_mm, o.px)(p.intrinsics.data(), pose, r);
  }
  return {-r[0], -r[1]};  // observed - projected
}

}  // namespace

std::vector<Eigen::Vector2d> ComputeResiduals(const BaProblem& problem) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(problem.observations.size());
  for (const auto& o : problem.observations) out.push_back(Residual(problem, o));
  return out;
}

BaResult SolveBundleAdjustment(BaProblem& p, const BaOptions& options) {
  ceres::Problem::Options problem_options;
  ceres::Problem problem(problem_options);
  double* intrinsics = p.intrinsics.data();
  std::vector<bool> plane_used(p.planes.size(), false);
  for (const BaObservation& o : p.observations) {
    ceres::LossFunction* loss =
        options.huber_px > 0 ? new ceres::HuberLoss(options.huber_px) : nullptr;
    double* pose = p.poses[o.pose].data();
    if (p.view_is_mirror[o.view]) {
      auto* cost = new ceres::AutoDiffCostFunction<MirrorCornerCost, 2, 9, 6, 3, 1>(
          new MirrorCornerCost(o.board_mm, o.px));
      problem.AddResidualBlock(cost, loss, intrinsics, pose, p.planes[o.view].data(),
                               &p.planes[o.view][3]);
      plane_used[o.view] = true;
    } else {
      auto* cost = new ceres::AutoDiffCostFunction<FrontCornerCost, 2, 9, 6>(
          new FrontCornerCost(o.board_mm, o.px));
      problem.AddResidualBlock(cost, loss, intrinsics, pose);
    }
  }
  for (size_t v = 0; v < p.planes.size(); ++v)
    if (plane_used[v]) problem.SetManifold(p.planes[v].data(), new ceres::SphereManifold<3>());

  if (options.fix_intrinsics) {
    problem.SetParameterBlockConstant(intrinsics);
  } else {
    std::vector<int> fixed;
    if (options.fix_distortion) fixed = {4, 5, 6, 7, 8};
    else if (options.fix_k3) fixed = {8};
    if (!fixed.empty()) problem.SetManifold(intrinsics, new ceres::SubsetManifold(9, fixed));
  }

  // Schur ordering: eliminate the many small pose blocks first, keep the shared camera and
  // plane blocks in the reduced system.
  auto* ordering = new ceres::ParameterBlockOrdering;
  for (auto& pose : p.poses)
    if (problem.HasParameterBlock(pose.data())) ordering->AddElementToGroup(pose.data(), 0);
  ordering->AddElementToGroup(intrinsics, 1);
  for (size_t v = 0; v < p.planes.size(); ++v) {
    if (!plane_used[v]) continue;
    ordering->AddElementToGroup(p.planes[v].data(), 1);
    ordering->AddElementToGroup(&p.planes[v][3], 1);
  }

  ceres::Solver::Options solver_options;
  switch (options.linear_solver) {
    case BaOptions::LinearSolver::kDenseSchur:
      solver_options.linear_solver_type = ceres::DENSE_SCHUR;
      solver_options.linear_solver_ordering.reset(ordering);
      break;
    case BaOptions::LinearSolver::kSparseNormalCholesky:
      solver_options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
      delete ordering;
      break;
    case BaOptions::LinearSolver::kDenseQr:
      solver_options.linear_solver_type = ceres::DENSE_QR;
      delete ordering;
      break;
  }
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.num_threads = options.num_threads;
  solver_options.function_tolerance = 1e-10;
  solver_options.parameter_tolerance = 1e-10;
  solver_options.gradient_tolerance = 1e-12;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);

  BaResult result;
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  result.usable = summary.IsSolutionUsable();
  result.message = summary.message;
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  result.residuals_px = ComputeResiduals(p);

  if (options.compute_covariance && summary.IsSolutionUsable()) {
    // Sparse QR is fast at this shape; dense SVD copes with a rank-deficient Jacobian (a
    // degenerate take) where QR gives up.
    ceres::Covariance::Options cov_options;
    cov_options.algorithm_type = ceres::SPARSE_QR;
    auto covariance = std::make_unique<ceres::Covariance>(cov_options);
    std::vector<const double*> blocks;
    if (!options.fix_intrinsics) blocks.push_back(intrinsics);
    for (size_t v = 0; v < p.planes.size(); ++v) {
      if (!plane_used[v]) continue;
      blocks.push_back(p.planes[v].data());
      blocks.push_back(&p.planes[v][3]);
    }
    std::vector<std::pair<const double*, const double*>> pairs;
    for (size_t i = 0; i < blocks.size(); ++i)
      for (size_t j = i; j < blocks.size(); ++j) pairs.emplace_back(blocks[i], blocks[j]);
    bool computed = !blocks.empty() && covariance->Compute(pairs, &problem);
    if (!computed && !blocks.empty()) {
      cov_options.algorithm_type = ceres::DENSE_SVD;
      cov_options.null_space_rank = -1;
      covariance = std::make_unique<ceres::Covariance>(cov_options);
      computed = covariance->Compute(pairs, &problem);
    }
    if (computed) {
      // Residuals are in px; scale the covariance by the residual variance per degree of
      // freedom so the deviations reflect the measured noise, not unit noise.
      const double dof = std::max<double>(1, 2.0 * p.observations.size() - summary.num_effective_parameters);
      const double sigma2 = 2.0 * summary.final_cost / dof;
      result.has_stddev = true;
      if (!options.fix_intrinsics) {
        double cov[81];
        covariance->GetCovarianceBlock(intrinsics, intrinsics, cov);
        for (int i = 0; i < 9; ++i) result.intrinsics_stddev[i] = std::sqrt(std::max(0.0, cov[i * 10] * sigma2));
      }
      result.normal_stddev_deg.assign(p.planes.size(), 0.0);
      result.d_stddev_mm.assign(p.planes.size(), 0.0);
      for (size_t v = 0; v < p.planes.size(); ++v) {
        if (!plane_used[v]) continue;
        double cov_n[4], cov_d;
        covariance->GetCovarianceBlockInTangentSpace(p.planes[v].data(), p.planes[v].data(), cov_n);
        covariance->GetCovarianceBlock(&p.planes[v][3], &p.planes[v][3], &cov_d);
        // The sphere's tangent space is in radians of rotation of the normal.
        result.normal_stddev_deg[v] = std::sqrt(std::max(0.0, (cov_n[0] + cov_n[3]) * sigma2)) * 180.0 / M_PI;
        result.d_stddev_mm[v] = std::sqrt(std::max(0.0, cov_d * sigma2));
      }
      // The joint covariance over the blocks, for turning it into mm at the points with its
      // correlations (a mirror's tilt and offset partly cancel; the deviations alone err high).
      std::vector<int> size, offset;
      int n = 0;
      for (size_t b = 0; b < blocks.size(); ++b) {
        size.push_back(problem.ParameterBlockSize(blocks[b]));
        offset.push_back(n);
        n += size.back();
      }
      static const char* kNames[9] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
      if (!options.fix_intrinsics)
        for (const char* name : kNames) result.covariance_parameters.push_back(name);
      for (size_t v = 0; v < p.planes.size(); ++v) {
        if (!plane_used[v]) continue;
        for (const char* c : {".nx", ".ny", ".nz"})
          result.covariance_parameters.push_back("v" + std::to_string(v) + c);
        result.covariance_parameters.push_back("v" + std::to_string(v) + ".d_mm");
      }
      result.covariance.assign(size_t(n) * n, 0.0);
      std::vector<double> block;
      for (size_t i = 0; i < blocks.size(); ++i)
        for (size_t j = i; j < blocks.size(); ++j) {
          block.assign(size_t(size[i]) * size[j], 0.0);
          if (!covariance->GetCovarianceBlock(blocks[i], blocks[j], block.data())) continue;
          for (int r = 0; r < size[i]; ++r)
            for (int c = 0; c < size[j]; ++c) {
              const double x = block[size_t(r) * size[j] + c] * sigma2;
              result.covariance[size_t(offset[i] + r) * n + offset[j] + c] = x;
              result.covariance[size_t(offset[j] + c) * n + offset[i] + r] = x;
            }
        }
      if (int(result.covariance_parameters.size()) != n) {  // a layout this code does not know
        result.covariance_parameters.clear();
        result.covariance.clear();
      }
    }
  }
  return result;
}

}  // namespace mirrorcap::internal
