#pragma once
// The paper's RBF warp (Tu et al., section 4.1): a 2D scattered-data interpolant
//   f(p) = sum_i c_i phi(|p - p_i|) + M p + t,   phi(r) = exp(-r / k),
// with the side conditions sum_i c_i = 0 and sum_i c_i p_i = 0, i.e. the (n+3) x (n+3) system
// of the paper, solved per output coordinate. Centres p_i and values f(p_i) are full-image px.
//
// RbfBasis factorises the system for one set of centres once (the neutral frame's markers);
// RbfWarp2D is one fitted field (the markers of one frame). A dense field over an image is
// evaluated on a coarse grid and interpolated: the exp kernel's bilinearly and corrected exactly
// around every centre for its cusp at r = 0, the Matern kernel's cubically (see EvalMap).
// Thread-safety: value types; const methods are reentrant.

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

namespace mirrorcap {

// The radial kernel phi. kExp is the paper's exp(-r/k): its interpolant has a cusp at every
// centre (the derivative jumps), which misregisters the skin between sparse markers.
// kMatern32 is the Matern 3/2 kernel (1 + q) exp(-q), q = sqrt(3) r / k: also strictly
// positive definite, but twice differentiable at the centres, so a smooth skin motion is
// interpolated smoothly (measured on the simulator's takes: about half the correspondence
// error of kExp at the same k; docs/details.md).
enum class RbfKernel { kExp, kMatern32 };

struct RbfOptions {
  double k_px = 64.0;               // kernel scale k of phi(r) = exp(-r/k), px
  RbfKernel kernel = RbfKernel::kExp;  // the paper's kernel unless told otherwise
  double min_separation_px = 0.5;   // two centres closer than this are refused, px
  double max_condition = 1e10;      // refuse a system whose condition estimate exceeds this
  int grid_step_px = 8;             // dense maps: coarse grid spacing, px (1 = exact everywhere)
  bool Check(std::string* why) const;
};

struct RbfFitStatus {
  bool ok = false;
  std::string message;     // why it was refused (names the centres), or "ok"
  double condition = 0;    // estimated 1-norm condition number of the kernel block
};

// The factorised system for one set of centres.
class RbfBasis {
 public:
  RbfBasis();
  ~RbfBasis();
  RbfBasis(RbfBasis&&) noexcept;
  RbfBasis& operator=(RbfBasis&&) noexcept;

  // Factorises the system. Refuses (ok = false, message says why) fewer than 3 centres,
  // coincident centres (closer than min_separation_px; message names them by index or by
  // `names` when given), collinear centres, or an ill-conditioned kernel matrix.
  RbfFitStatus Factorize(const std::vector<cv::Point2d>& centres_px, const RbfOptions& options,
                         const std::vector<std::string>* names = nullptr);
  bool ok() const;
  const std::vector<cv::Point2d>& centres() const;
  const RbfOptions& options() const;

 private:
  friend class RbfWarp2D;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A fitted field f: centres -> values (a displacement field d(p) = f(p) - p is stored, so equal
// centres and values give exactly the identity).
class RbfWarp2D {
 public:
  RbfWarp2D() = default;
  // Solves for the coefficients with f(centre_i) = values_px[i]. `basis` must be ok().
  static RbfWarp2D Fit(const RbfBasis& basis, const std::vector<cv::Point2d>& values_px);

  cv::Point2d operator()(cv::Point2d p) const;  // exact evaluation, px

  // Dense map of f over an image of `size`: CV_32FC2, map(y, x) = f(x, y) (for cv::remap).
  // Evaluated exactly at grid nodes every grid_step_px. kExp: bilinear in between, and
  // corrected exactly for each centre's own kernel within 2 grid steps of it (where the cusp
  // lives). kMatern32 (twice differentiable, no cusp): Catmull-Rom cubic between the nodes
  // (300 markers at 720x480, step 8: within 0.010 px of the exact field, mean 0.0007 px).
  cv::Mat EvalMap(cv::Size size) const;
  // The same over the rectangle `roi` only: CV_32FC2 of roi.size(), map(y, x) = f(roi.x + x,
  // roi.y + y) (full-image px). Cost grows with roi.area() and the number of centres.
  cv::Mat EvalMap(cv::Rect roi) const;
  // The same into `map` (reallocated only if its size or type differ).
  void EvalMap(cv::Rect roi, cv::Mat& map) const;

  double k_px() const { return k_px_; }
  RbfKernel kernel() const { return kernel_; }
  int grid_step_px() const { return grid_step_; }
  const std::vector<cv::Point2d>& centres() const { return centres_; }
  // c_i (x, y) and the affine part [a_x b_x t_x; a_y b_y t_y] of the displacement.
  const std::vector<cv::Point2d>& weights() const { return weights_; }
  const double* affine() const { return affine_; }

 private:
  std::vector<cv::Point2d> centres_, weights_;
  double affine_[6] = {0, 0, 0, 0, 0, 0};
  double k_px_ = 64;
  RbfKernel kernel_ = RbfKernel::kExp;
  int grid_step_ = 8;
};

// One-shot convenience: factorise and fit. Throws InputError("<context>: <message>") when the
// system is refused.
RbfWarp2D FitRbfWarp(const std::vector<cv::Point2d>& from_px, const std::vector<cv::Point2d>& to_px,
                     const RbfOptions& options, const std::string& context,
                     const std::vector<std::string>* names = nullptr);

}  // namespace mirrorcap
