#include "mirrorcap/details/rbf_warp.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include "mirrorcap/common/errors.h"

namespace mirrorcap {

bool RbfOptions::Check(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(k_px > 0) || !std::isfinite(k_px)) return fail("k_px must be a positive number of pixels");
  if (!(min_separation_px >= 0)) return fail("min_separation_px must be >= 0");
  if (!(max_condition > 1)) return fail("max_condition must be > 1");
  if (grid_step_px < 1 || grid_step_px > 64) return fail("grid_step_px must be in [1, 64]");
  return true;
}

// The saddle-point system [Phi P; P^T 0] [c; a] = [u; 0] is solved through its Schur complement:
// Phi (the exponential kernel matrix) is strictly positive definite for distinct centres, so a
// Cholesky factorisation of Phi is stable, and S = P^T Phi^-1 P is a 3x3 SPD matrix unless the
// centres are collinear. The polynomial part uses centred, scaled coordinates so S stays well
// scaled at any image size.
struct RbfBasis::Impl {
  std::vector<cv::Point2d> centres;
  RbfOptions options;
  Eigen::LLT<Eigen::MatrixXd> phi_llt;
  Eigen::MatrixXd P;         // n x 3, normalised coordinates
  Eigen::MatrixXd Y;         // Phi^-1 P
  Eigen::LLT<Eigen::Matrix3d> s_llt;
  double mean_x = 0, mean_y = 0, scale = 1;
  bool ok = false;
};

RbfBasis::RbfBasis() : impl_(std::make_unique<Impl>()) {}
RbfBasis::~RbfBasis() = default;
RbfBasis::RbfBasis(RbfBasis&&) noexcept = default;
RbfBasis& RbfBasis::operator=(RbfBasis&&) noexcept = default;
bool RbfBasis::ok() const { return impl_->ok; }
const std::vector<cv::Point2d>& RbfBasis::centres() const { return impl_->centres; }
const RbfOptions& RbfBasis::options() const { return impl_->options; }

RbfFitStatus RbfBasis::Factorize(const std::vector<cv::Point2d>& centres,
                                 const RbfOptions& options,
                                 const std::vector<std::string>* names) {
  Impl& m = *impl_;
  m.ok = false;
  m.mean_x = m.mean_y = 0;
  m.scale = 1;
  m.centres = centres;
  m.options = options;
  RbfFitStatus status;
  std::string why;
  if (!options.Check(&why)) {
    status.message = "RBF options: " + why;
    return status;
  }
  const int n = static_cast<int>(centres.size());
  auto name = [&](int i) {
    return names && static_cast<int>(names->size()) == n ? (*names)[i] : "#" + std::to_string(i);
  };
  if (n < 3) {
    status.message = "RBF warp needs at least 3 markers, got " + std::to_string(n);
    return status;
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(centres[i].x) || !std::isfinite(centres[i].y)) {
      status.message = "marker " + name(i) + " has a non-finite position";
      return status;
    }
    for (int j = i + 1; j < n; ++j) {
      if (cv::norm(centres[i] - centres[j]) < std::max(options.min_separation_px, 1e-9)) {
        std::ostringstream s;
        s << "markers " << name(i) << " and " << name(j) << " coincide (" << centres[i].x << ", "
          << centres[i].y << "): the RBF system is singular";
        status.message = s.str();
        return status;
      }
    }
  }
  Eigen::MatrixXd phi(n, n);
  const double inv_k = 1.0 / options.k_px;
  for (int i = 0; i < n; ++i) {
    phi(i, i) = 1.0;
    for (int j = i + 1; j < n; ++j) {
      phi(i, j) = phi(j, i) = std::exp(-cv::norm(centres[i] - centres[j]) * inv_k);
    }
  }
  m.phi_llt.compute(phi);
  if (m.phi_llt.info() != Eigen::Success) {
    status.message = "the RBF kernel matrix is not positive definite (near-coincident markers)";
    return status;
  }
  const double rcond = m.phi_llt.rcond();
  status.condition = rcond > 0 ? 1.0 / rcond : INFINITY;
  if (!(status.condition < options.max_condition)) {
    std::ostringstream s;
    s << "the RBF system is ill-conditioned (condition ~" << status.condition
      << "): markers too close for k = " << options.k_px << " px";
    status.message = s.str();
    return status;
  }
  for (const auto& c : centres) {
    m.mean_x += c.x / n;
    m.mean_y += c.y / n;
  }
  double spread = 0;
  for (const auto& c : centres) spread += std::hypot(c.x - m.mean_x, c.y - m.mean_y) / n;
  m.scale = spread > 0 ? spread : 1.0;
  m.P.resize(n, 3);
  for (int i = 0; i < n; ++i) {
    m.P(i, 0) = (centres[i].x - m.mean_x) / m.scale;
    m.P(i, 1) = (centres[i].y - m.mean_y) / m.scale;
    m.P(i, 2) = 1.0;
  }
  m.Y = m.phi_llt.solve(m.P);
  const Eigen::Matrix3d S = m.P.transpose() * m.Y;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
  const double lo = eig.eigenvalues().minCoeff(), hi = eig.eigenvalues().maxCoeff();
  if (!(lo > 1e-10 * hi)) {
    status.message = "the markers are (nearly) collinear: the affine part of the RBF warp is undetermined";
    return status;
  }
  m.s_llt.compute(S);
  m.ok = true;
  status.ok = true;
  status.message = "ok";
  return status;
}

RbfWarp2D RbfWarp2D::Fit(const RbfBasis& basis, const std::vector<cv::Point2d>& values) {
  const RbfBasis::Impl& m = *basis.impl_;
  const int n = static_cast<int>(m.centres.size());
  if (!m.ok || static_cast<int>(values.size()) != n) {
    throw std::logic_error("RbfWarp2D::Fit: basis not factorised or value count mismatch");
  }
  Eigen::MatrixXd u(n, 2);
  for (int i = 0; i < n; ++i) {
    u(i, 0) = values[i].x - m.centres[i].x;
    u(i, 1) = values[i].y - m.centres[i].y;
  }
  const Eigen::MatrixXd z = m.phi_llt.solve(u);
  const Eigen::Matrix<double, 3, 2> a = m.s_llt.solve(m.P.transpose() * z);
  const Eigen::MatrixXd c = z - m.Y * a;
  RbfWarp2D w;
  w.centres_ = m.centres;
  w.k_px_ = m.options.k_px;
  w.grid_step_ = m.options.grid_step_px;
  w.weights_.resize(n);
  for (int i = 0; i < n; ++i) w.weights_[i] = {c(i, 0), c(i, 1)};
  // Back to pixel coordinates: a0 (x - mx)/s + a1 (y - my)/s + a2.
  for (int d = 0; d < 2; ++d) {
    const double ax = a(0, d) / m.scale, ay = a(1, d) / m.scale;
    w.affine_[3 * d + 0] = ax;
    w.affine_[3 * d + 1] = ay;
    w.affine_[3 * d + 2] = a(2, d) - ax * m.mean_x - ay * m.mean_y;
  }
  return w;
}

cv::Point2d RbfWarp2D::operator()(cv::Point2d p) const {
  double dx = affine_[0] * p.x + affine_[1] * p.y + affine_[2];
  double dy = affine_[3] * p.x + affine_[4] * p.y + affine_[5];
  const double inv_k = 1.0 / k_px_;
  for (size_t i = 0; i < centres_.size(); ++i) {
    const double e = std::exp(-std::hypot(p.x - centres_[i].x, p.y - centres_[i].y) * inv_k);
    dx += weights_[i].x * e;
    dy += weights_[i].y * e;
  }
  return {p.x + dx, p.y + dy};
}

cv::Mat RbfWarp2D::EvalMap(cv::Size size) const {
  const int n = static_cast<int>(centres_.size());
  const int s = std::max(1, grid_step_);
  const int gx = (size.width - 1 + s - 1) / s + 1, gy = (size.height - 1 + s - 1) / s + 1;
  const float inv_k = static_cast<float>(1.0 / k_px_);
  Eigen::ArrayXf cx(n), cy(n), wx(n), wy(n);
  for (int i = 0; i < n; ++i) {
    cx[i] = static_cast<float>(centres_[i].x);
    cy[i] = static_cast<float>(centres_[i].y);
    wx[i] = static_cast<float>(weights_[i].x);
    wy[i] = static_cast<float>(weights_[i].y);
  }
  // Kernel part of the displacement at the grid nodes (the affine part is added exactly per
  // pixel below). Vectorised over the centres.
  cv::Mat grid(gy, gx, CV_32FC2);
  Eigen::ArrayXf e(n);
  for (int j = 0; j < gy; ++j) {
    const float y = static_cast<float>(j * s);
    const Eigen::ArrayXf dy2 = (cy - y).square();
    cv::Vec2f* row = grid.ptr<cv::Vec2f>(j);
    for (int i = 0; i < gx; ++i) {
      const float x = static_cast<float>(i * s);
      e = (-((cx - x).square() + dy2).sqrt() * inv_k).exp();
      row[i] = {(e * wx).sum(), (e * wy).sum()};
    }
  }
  cv::Mat map(size, CV_32FC2);
  const float inv_s = 1.0f / s;
  std::vector<int> x0(size.width);
  std::vector<float> fx(size.width);
  for (int x = 0; x < size.width; ++x) {
    x0[x] = std::min(x / s, gx - 2 < 0 ? 0 : gx - 2);
    fx[x] = (x - x0[x] * s) * inv_s;
  }
  const float a0 = static_cast<float>(affine_[0]), a1 = static_cast<float>(affine_[1]),
              a2 = static_cast<float>(affine_[2]), a3 = static_cast<float>(affine_[3]),
              a4 = static_cast<float>(affine_[4]), a5 = static_cast<float>(affine_[5]);
  for (int y = 0; y < size.height; ++y) {
    const int y0 = std::min(y / s, gy - 2 < 0 ? 0 : gy - 2);
    const float fy = (y - y0 * s) * inv_s;
    const cv::Vec2f* r0 = grid.ptr<cv::Vec2f>(y0);
    const cv::Vec2f* r1 = grid.ptr<cv::Vec2f>(std::min(y0 + 1, gy - 1));
    cv::Vec2f* out = map.ptr<cv::Vec2f>(y);
    for (int x = 0; x < size.width; ++x) {
      const int i0 = x0[x], i1 = std::min(i0 + 1, gx - 1);
      const float f = fx[x];
      const cv::Vec2f top = r0[i0] * (1 - f) + r0[i1] * f;
      const cv::Vec2f bot = r1[i0] * (1 - f) + r1[i1] * f;
      const cv::Vec2f k = top * (1 - fy) + bot * fy;
      const float xf = static_cast<float>(x), yf = static_cast<float>(y);
      out[x] = {xf + k[0] + a0 * xf + a1 * yf + a2, yf + k[1] + a3 * xf + a4 * yf + a5};
    }
  }
  if (s == 1) return map;
  // Cusp correction: the field minus its interpolant is sum_i w_i (phi_i - interp phi_i), and
  // only a centre's own kernel is far from linear between nodes near it. Adding that term
  // exactly within 2 steps of each centre removes the interpolation error where it is largest.
  // (Hand-written: no library evaluates an RBF field this way.)
  const int R = 2 * s;
  std::vector<float> node_phi;
  for (int i = 0; i < n; ++i) {
    const double px = centres_[i].x, py = centres_[i].y;
    const int xa = std::max(0, static_cast<int>(std::floor(px)) - R),
              xb = std::min(size.width - 1, static_cast<int>(std::ceil(px)) + R);
    const int ya = std::max(0, static_cast<int>(std::floor(py)) - R),
              yb = std::min(size.height - 1, static_cast<int>(std::ceil(py)) + R);
    if (xa > xb || ya > yb) continue;
    const int ia = std::min(xa / s, std::max(gx - 2, 0)), ib = std::min(xb / s + 1, gx - 1);
    const int ja = std::min(ya / s, std::max(gy - 2, 0)), jb = std::min(yb / s + 1, gy - 1);
    const int nw = ib - ia + 1;
    node_phi.assign(static_cast<size_t>(nw) * (jb - ja + 1), 0.f);
    for (int j = ja; j <= jb; ++j)
      for (int ii = ia; ii <= ib; ++ii)
        node_phi[(j - ja) * nw + (ii - ia)] =
            static_cast<float>(std::exp(-std::hypot(ii * s - px, j * s - py) / k_px_));
    const float wxi = wx[i], wyi = wy[i];
    for (int y = ya; y <= yb; ++y) {
      const int y0 = std::min(y / s, std::max(gy - 2, 0));
      const int y1 = std::min(y0 + 1, gy - 1);
      const float fy = (y - y0 * s) * inv_s;
      const float* p0 = &node_phi[(y0 - ja) * nw];
      const float* p1 = &node_phi[(y1 - ja) * nw];
      cv::Vec2f* out = map.ptr<cv::Vec2f>(y);
      const double dy2 = (y - py) * (y - py);
      for (int x = xa; x <= xb; ++x) {
        const int i0 = x0[x] - ia, i1 = std::min(x0[x] + 1, gx - 1) - ia;
        const float f = fx[x];
        const float interp = (p0[i0] * (1 - f) + p0[i1] * f) * (1 - fy) +
                             (p1[i0] * (1 - f) + p1[i1] * f) * fy;
        const float exact = static_cast<float>(std::exp(-std::sqrt((x - px) * (x - px) + dy2) / k_px_));
        const float d = exact - interp;
        out[x][0] += wxi * d;
        out[x][1] += wyi * d;
      }
    }
  }
  return map;
}

RbfWarp2D FitRbfWarp(const std::vector<cv::Point2d>& from_px, const std::vector<cv::Point2d>& to_px,
                     const RbfOptions& options, const std::string& context,
                     const std::vector<std::string>* names) {
  Require(from_px.size() == to_px.size(), context, "marker counts differ between the two images");
  RbfBasis basis;
  const RbfFitStatus st = basis.Factorize(from_px, options, names);
  Require(st.ok, context, st.message);
  return RbfWarp2D::Fit(basis, to_px);
}

}  // namespace mirrorcap
