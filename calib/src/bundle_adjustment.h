#pragma once
// Joint bundle adjustment of the mirror rig (private to the calib library).
//
// Unknowns: the shared intrinsics [fx, fy, cx, cy, k1, k2, p1, p2, k3], one plane per mirror
// view (unit normal on Ceres' sphere manifold, plus d_mm) and one board pose per frame
// (angle-axis + translation, board to real camera). Each corner seen in the front view is
// project(K, dist, R X + t); seen in mirror m, project(K, dist, reflect_m(R X + t)).

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace mirrorcap::internal {

struct BaObservation {
  int pose = 0;          // index into BaProblem::poses
  int view = 0;          // rig view index
  Eigen::Vector3d board_mm;  // corner on the board
  Eigen::Vector2d px;        // observed full-image pixel
};

struct BaProblem {
  std::array<double, 9> intrinsics{};
  std::vector<bool> view_is_mirror;            // per rig view
  std::vector<std::array<double, 4>> planes;   // per rig view: nx, ny, nz, d (unused for front)
  std::vector<std::array<double, 6>> poses;    // angle-axis, t_mm
  std::vector<BaObservation> observations;
};

struct BaOptions {
  // DENSE_SCHUR suits this shape (many 6-parameter poses, one small shared block); the others
  // are kept for the benchmark's comparison.
  enum class LinearSolver { kDenseSchur, kSparseNormalCholesky, kDenseQr };
  LinearSolver linear_solver = LinearSolver::kDenseSchur;
  bool fix_intrinsics = false;
  bool fix_distortion = false;
  bool fix_k3 = false;
  double huber_px = 1.0;       // robust loss scale, px
  int max_iterations = 100;
  int num_threads = 1;
  bool compute_covariance = true;
};

struct BaResult {
  bool converged = false;
  bool usable = false;  // the solver's IsSolutionUsable()
  std::string message;
  double initial_cost = 0, final_cost = 0;
  std::vector<Eigen::Vector2d> residuals_px;  // per observation (observed - projected)
  // Standard deviations (1 sigma), empty if covariance was not computed or failed.
  std::array<double, 9> intrinsics_stddev{};
  std::vector<double> normal_stddev_deg;  // per view (0 for the front)
  std::vector<double> d_stddev_mm;        // per view
  bool has_stddev = false;
  // The joint covariance (scaled like the deviations) of the camera's 9 terms (when adjusted)
  // and, per adjusted mirror v, its normal's 3 ambient components and d: parameter names
  // "fx".."k3", "v<index>.nx", "v<index>.ny", "v<index>.nz", "v<index>.d_mm"; row-major.
  std::vector<std::string> covariance_parameters;
  std::vector<double> covariance;
};

BaResult SolveBundleAdjustment(BaProblem& problem, const BaOptions& options);

// Residuals of every observation with the current parameters (no solve).
std::vector<Eigen::Vector2d> ComputeResiduals(const BaProblem& problem);

}  // namespace mirrorcap::internal
