#include "mirrorcap/details/rbf_warp.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include "mirrorcap/common/errors.h"
#include "cpu_features.h"

namespace mirrorcap {

namespace {

// exp(x) for x <= 0 in float, written so the compiler vectorises it: x = (n + f) ln 2 with n
// the nearest integer, 2^f by Cephes' exp2f polynomial on [-0.5, 0.5] (relative error ~1e-7),
// 2^n by building the exponent bits. (Hand-written: std::exp does not vectorise here and the
// dense map evaluates ~2 million kernels per 720x480 frame.)
#if defined(__GNUC__)
#define MIRRORCAP_INLINE inline __attribute__((always_inline))
#define MIRRORCAP_RESTRICT __restrict__
#else
#define MIRRORCAP_INLINE inline
#define MIRRORCAP_RESTRICT
#endif

MIRRORCAP_INLINE float ExpNeg(float x) {
  // Branch-free (selects on integers only), so it vectorises. |t| stays far inside int32 for
  // any image (k_px >= 0.5 px, see RbfOptions::Check); below 2^-126 the result is 0.
  const float t = x * 1.44269504088896341f;
  const int32_t ni = static_cast<int32_t>(t - 0.5f);  // round(t) for t <= 0
  const float f = t - static_cast<float>(ni);
  float p = 1.535336188319500e-4f;
  p = p * f + 1.339887440266574e-3f;
  p = p * f + 9.618437357674640e-3f;
  p = p * f + 5.550332471162809e-2f;
  p = p * f + 2.402264791363012e-1f;
  p = p * f + 6.931472028550421e-1f;
  p = p * f + 1.0f;
  const int32_t nc = ni < -126 ? -126 : ni;
  const int32_t keep = ni < -126 ? 0 : -1;
  const float scale = std::bit_cast<float>((nc + 127) << 23);
  return std::bit_cast<float>(std::bit_cast<int32_t>(p * scale) & keep);
}

// The kernel at t = r / scale: exp(-t) (the paper's, scale k) or the Matern 3/2 (1 + t) exp(-t)
// (scale k / sqrt 3).
template <int K>
MIRRORCAP_INLINE float Phi(float t) {
  if constexpr (K == 0) {
    return ExpNeg(-t);
  } else {
    return (1.0f + t) * ExpNeg(-t);
  }
}

// Kernel sums over all centres at m nodes of one row (node i at x[i], row offset dy2[j] =
// (cy_j - y)^2 per centre): sx[i] = sum_j wx_j phi(|p_i - c_j|), likewise sy.
// Vectorised across the nodes. On x86-64 with GCC an AVX2/FMA build (256-bit vectors) is
// chosen at run time when the CPU has it.
#define MIRRORCAP_KERNEL_ROW_SUMS_BODY(K)                                               \
  for (int i = 0; i < m; ++i) sx[i] = sy[i] = 0.0f;                                     \
  for (int j = 0; j < n; ++j) {                                                         \
    const float c = cx[j], d = dy2[j], a = wx[j], b = wy[j];                            \
    for (int i = 0; i < m; ++i) {                                                       \
      const float e = Phi<K>(std::sqrt((x[i] - c) * (x[i] - c) + d) * inv_k);           \
      sx[i] += a * e;                                                                   \
      sy[i] += b * e;                                                                   \
    }                                                                                   \
  }
#define MIRRORCAP_KERNEL_ROW_SUMS_ARGS                                                  \
  const float* MIRRORCAP_RESTRICT x, int m, const float* cx, const float* dy2,          \
      const float* wx, const float* wy, int n, float inv_k, float* MIRRORCAP_RESTRICT sx, \
      float* MIRRORCAP_RESTRICT sy
#define MIRRORCAP_KERNEL_ROW_SUMS_PASS x, m, cx, dy2, wx, wy, n, inv_k, sx, sy
#define MIRRORCAP_KERNEL_ROW_BODY(K) \
  for (int i = 0; i < m; ++i) out[i] = Phi<K>(std::sqrt(dx2[i] + d) * inv_k);
#define MIRRORCAP_KERNEL_ROW_ARGS \
  const float* MIRRORCAP_RESTRICT dx2, int m, float d, float inv_k, float* MIRRORCAP_RESTRICT out
#define MIRRORCAP_KERNEL_ROW_PASS dx2, m, d, inv_k, out

template <int K>
void KernelRowSumsBase(MIRRORCAP_KERNEL_ROW_SUMS_ARGS) { MIRRORCAP_KERNEL_ROW_SUMS_BODY(K) }
template <int K>
void KernelRowBase(MIRRORCAP_KERNEL_ROW_ARGS) { MIRRORCAP_KERNEL_ROW_BODY(K) }

#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#define MIRRORCAP_AVX2 __attribute__((target("avx2,fma,prefer-vector-width=256")))
template <int K>
MIRRORCAP_AVX2 void KernelRowSumsAvx2(MIRRORCAP_KERNEL_ROW_SUMS_ARGS) { MIRRORCAP_KERNEL_ROW_SUMS_BODY(K) }
template <int K>
MIRRORCAP_AVX2 void KernelRowAvx2(MIRRORCAP_KERNEL_ROW_ARGS) { MIRRORCAP_KERNEL_ROW_BODY(K) }
void KernelRowSums(int kernel, MIRRORCAP_KERNEL_ROW_SUMS_ARGS) {
  if (HasAvx2()) {
    kernel ? KernelRowSumsAvx2<1>(MIRRORCAP_KERNEL_ROW_SUMS_PASS) : KernelRowSumsAvx2<0>(MIRRORCAP_KERNEL_ROW_SUMS_PASS);
  } else {
    kernel ? KernelRowSumsBase<1>(MIRRORCAP_KERNEL_ROW_SUMS_PASS) : KernelRowSumsBase<0>(MIRRORCAP_KERNEL_ROW_SUMS_PASS);
  }
}
void KernelRow(int kernel, MIRRORCAP_KERNEL_ROW_ARGS) {
  if (HasAvx2()) {
    kernel ? KernelRowAvx2<1>(MIRRORCAP_KERNEL_ROW_PASS) : KernelRowAvx2<0>(MIRRORCAP_KERNEL_ROW_PASS);
  } else {
    kernel ? KernelRowBase<1>(MIRRORCAP_KERNEL_ROW_PASS) : KernelRowBase<0>(MIRRORCAP_KERNEL_ROW_PASS);
  }
}
#else
void KernelRowSums(int kernel, MIRRORCAP_KERNEL_ROW_SUMS_ARGS) {
  kernel ? KernelRowSumsBase<1>(MIRRORCAP_KERNEL_ROW_SUMS_PASS) : KernelRowSumsBase<0>(MIRRORCAP_KERNEL_ROW_SUMS_PASS);
}
void KernelRow(int kernel, MIRRORCAP_KERNEL_ROW_ARGS) {
  kernel ? KernelRowBase<1>(MIRRORCAP_KERNEL_ROW_PASS) : KernelRowBase<0>(MIRRORCAP_KERNEL_ROW_PASS);
}
#endif

// Kernel scale in px: phi(r) = Phi(r / scale).
double KernelScale(RbfKernel kernel, double k_px) {
  return kernel == RbfKernel::kMatern32 ? k_px / std::sqrt(3.0) : k_px;
}

double PhiD(RbfKernel kernel, double t) {
  return kernel == RbfKernel::kMatern32 ? (1.0 + t) * std::exp(-t) : std::exp(-t);
}

}  // namespace


// The saddle-point system [Phi P; P^T 0] [c; a] = [u; 0] is solved through its Schur complement:
// Phi (the kernel matrix, exponential or Matern 3/2) is strictly positive definite for distinct centres, so a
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
    return names && static_cast<int>(names->size()) == n ? (*names)[i] : std::string(1, '#').append(std::to_string(i));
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
  const double inv_k = 1.0 / KernelScale(options.kernel, options.k_px);
  for (int i = 0; i < n; ++i) {
    phi(i, i) = 1.0;
    for (int j = i + 1; j < n; ++j) {
      phi(i, j) = phi(j, i) = PhiD(options.kernel, cv::norm(centres[i] - centres[j]) * inv_k);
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
  w.kernel_ = m.options.kernel;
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
  const double inv_k = 1.0 / KernelScale(kernel_, k_px_);
  for (size_t i = 0; i < centres_.size(); ++i) {
    const double e = PhiD(kernel_, std::hypot(p.x - centres_[i].x, p.y - centres_[i].y) * inv_k);
    dx += weights_[i].x * e;
    dy += weights_[i].y * e;
  }
  return {p.x + dx, p.y + dy};
}

cv::Mat RbfWarp2D::EvalMap(cv::Size size) const { return EvalMap(cv::Rect({0, 0}, size)); }

cv::Mat RbfWarp2D::EvalMap(cv::Rect roi) const {
  cv::Mat map;
  EvalMap(roi, map);
  return map;
}

void RbfWarp2D::EvalMap(cv::Rect roi, cv::Mat& map) const {
  const int n = static_cast<int>(centres_.size());
  const int s = std::max(1, grid_step_);
  const cv::Size size = roi.size();
  if (size.width <= 0 || size.height <= 0) {
    map.create(std::max(0, size.height), std::max(0, size.width), CV_32FC2);
    return;
  }
  // Grid node (i, j) sits at roi-local (i * s, j * s); at least 2 x 2 nodes.
  const int gx = std::max(2, (size.width - 1 + s - 1) / s + 1),
            gy = std::max(2, (size.height - 1 + s - 1) / s + 1);
  const float inv_k = static_cast<float>(1.0 / KernelScale(kernel_, k_px_));
  const int kern = kernel_ == RbfKernel::kMatern32 ? 1 : 0;
  const double ox = roi.x, oy = roi.y;
  // Centres in roi-local coordinates, float: every map value is computed relative to the
  // roi's corner so float keeps ~1e-5 px resolution at any image size.
  Eigen::ArrayXf cx(n), cy(n), wx(n), wy(n);
  for (int i = 0; i < n; ++i) {
    cx[i] = static_cast<float>(centres_[i].x - ox);
    cy[i] = static_cast<float>(centres_[i].y - oy);
    wx[i] = static_cast<float>(weights_[i].x);
    wy[i] = static_cast<float>(weights_[i].y);
  }
  // Affine part relative to the roi corner: d(p) = A (o + q) + t = A q + (A o + t).
  const float a0 = static_cast<float>(affine_[0]), a1 = static_cast<float>(affine_[1]),
              a3 = static_cast<float>(affine_[3]), a4 = static_cast<float>(affine_[4]);
  const double t0 = affine_[0] * ox + affine_[1] * oy + affine_[2] + ox,
               t1 = affine_[3] * ox + affine_[4] * oy + affine_[5] + oy;
  if (kern == 1 && s > 1) {
    // The Matern field is twice differentiable everywhere: Catmull-Rom (cubic) interpolation
    // between the nodes, one extra node on each side. Measured on 300 markers at 720x480:
    // step 8 within 0.010 px of the exact field (bilinear at step 4: 0.014 px), a quarter of
    // the nodes.
    const int cells_x = (size.width - 1) / s + 1, cells_y = (size.height - 1) / s + 1;
    const int nx = cells_x + 3, ny = cells_y + 3;  // node i at roi-local (i - 1) * s
    // Catmull-Rom weights of the four nodes around each offset k / s inside a cell.
    auto weights = [](float t, float* o) {
      const float t2 = t * t, t3 = t2 * t;
      o[0] = 0.5f * (-t3 + 2 * t2 - t);
      o[1] = 0.5f * (3 * t3 - 5 * t2 + 2);
      o[2] = 0.5f * (-3 * t3 + 4 * t2 + t);
      o[3] = 0.5f * (t3 - t2);
    };
    std::vector<float> w[4];
    for (auto& v : w) v.resize(s);
    for (int k = 0; k < s; ++k) {
      float o[4];
      weights(static_cast<float>(k) / s, o);
      for (int a = 0; a < 4; ++a) w[a][k] = o[a];
    }
    // Kernel sums at the nodes, each node row then interpolated along x to every pixel column
    // (planar rows hx, hy: ny x width); pixel rows below are then 4-tap sums of those rows.
    const int W = size.width;
    std::vector<float> nodes_x(nx), dyy(n), kx(nx), ky(nx);
    std::vector<float> hx(static_cast<size_t>(ny) * W), hy(static_cast<size_t>(ny) * W);
    for (int i = 0; i < nx; ++i) nodes_x[i] = static_cast<float>((i - 1) * s);
    for (int j = 0; j < ny; ++j) {
      const float y = static_cast<float>((j - 1) * s);
      for (int c = 0; c < n; ++c) dyy[c] = (cy[c] - y) * (cy[c] - y);
      KernelRowSums(kern, nodes_x.data(), nx, cx.data(), dyy.data(), wx.data(), wy.data(), n, inv_k, kx.data(), ky.data());
      float* ox_row = &hx[static_cast<size_t>(j) * W];
      float* oy_row = &hy[static_cast<size_t>(j) * W];
      for (int c = 0; c < cells_x; ++c) {
        const int xs = c * s, len = std::min(s, W - xs);
        const float *px = &kx[c], *py = &ky[c];
        for (int k = 0; k < len; ++k) {
          ox_row[xs + k] = w[0][k] * px[0] + w[1][k] * px[1] + w[2][k] * px[2] + w[3][k] * px[3];
          oy_row[xs + k] = w[0][k] * py[0] + w[1][k] * py[1] + w[2][k] * py[2] + w[3][k] * py[3];
        }
      }
    }
    map.create(size, CV_32FC2);
    std::vector<float> base_x(W), base_y(W);
    for (int x = 0; x < W; ++x) {
      base_x[x] = (1 + a0) * static_cast<float>(x);
      base_y[x] = a3 * static_cast<float>(x);
    }
    for (int y = 0; y < size.height; ++y) {
      const int cell = y / s;
      float wy4[4];
      weights(static_cast<float>(y - cell * s) / s, wy4);
      const float* rx[4];
      const float* ry[4];
      for (int b = 0; b < 4; ++b) {
        rx[b] = &hx[static_cast<size_t>(cell + b) * W];
        ry[b] = &hy[static_cast<size_t>(cell + b) * W];
      }
      float* out = map.ptr<float>(y);
      const float yf = static_cast<float>(y);
      const float bx = static_cast<float>(t0) + a1 * yf, by = static_cast<float>(t1) + (1 + a4) * yf;
      for (int x = 0; x < W; ++x) {
        out[2 * x] = wy4[0] * rx[0][x] + wy4[1] * rx[1][x] + wy4[2] * rx[2][x] + wy4[3] * rx[3][x] + base_x[x] + bx;
        out[2 * x + 1] = wy4[0] * ry[0][x] + wy4[1] * ry[1][x] + wy4[2] * ry[2][x] + wy4[3] * ry[3][x] + base_y[x] + by;
      }
    }
    return;
  }
  // Kernel part of the displacement at the grid nodes, one row of nodes at a time.
  cv::Mat grid(gy, gx, CV_32FC2);
  std::vector<float> node_x(gx), dy2(n), sx(gx), sy(gx);
  for (int i = 0; i < gx; ++i) node_x[i] = static_cast<float>(i * s);
  for (int j = 0; j < gy; ++j) {
    const float y = static_cast<float>(j * s);
    for (int c = 0; c < n; ++c) dy2[c] = (cy[c] - y) * (cy[c] - y);
    KernelRowSums(kern, node_x.data(), gx, cx.data(), dy2.data(), wx.data(), wy.data(), n, inv_k, sx.data(), sy.data());
    cv::Vec2f* row = grid.ptr<cv::Vec2f>(j);
    for (int i = 0; i < gx; ++i) row[i] = {sx[i], sy[i]};
  }
  // Bilinear interpolation of the grid plus the exact affine part, row by row in planar
  // buffers so the compiler vectorises the inner loops.
  map.create(size, CV_32FC2);
  const float inv_s = 1.0f / s;
  std::vector<int> x0(size.width);
  std::vector<float> fx(size.width);
  for (int x = 0; x < size.width; ++x) {
    x0[x] = std::min(x / s, gx - 2);
    fx[x] = (x - x0[x] * s) * inv_s;
  }
  std::vector<float> top_x(gx), top_y(gx);
  for (int y = 0; y < size.height; ++y) {
    const int y0 = std::min(y / s, gy - 2);
    const float fy = (y - y0 * s) * inv_s;
    const cv::Vec2f* r0 = grid.ptr<cv::Vec2f>(y0);
    const cv::Vec2f* r1 = grid.ptr<cv::Vec2f>(y0 + 1);
    for (int i = 0; i < gx; ++i) {
      top_x[i] = r0[i][0] + (r1[i][0] - r0[i][0]) * fy;
      top_y[i] = r0[i][1] + (r1[i][1] - r0[i][1]) * fy;
    }
    float* out = map.ptr<float>(y);
    const float yf = static_cast<float>(y);
    // Values are stored in full-image px: o + q + d(o + q).
    const float bx = static_cast<float>(t0) + a1 * yf, by = static_cast<float>(t1) + (1 + a4) * yf;
    // Cell by cell the map is linear in x: value at the cell's first pixel plus a slope.
    for (int i = 0; i + 1 < gx; ++i) {
      const int xs = i * s, xe = i + 2 == gx ? size.width : std::min(xs + s, size.width);
      if (xs >= xe) break;
      const float xsf = static_cast<float>(xs);
      const float ax = top_x[i] + (1 + a0) * xsf + bx, ay = top_y[i] + a3 * xsf + by;
      const float sx = (top_x[i + 1] - top_x[i]) * inv_s + (1 + a0), sy = (top_y[i + 1] - top_y[i]) * inv_s + a3;
      float* o = out + 2 * xs;
      for (int k = 0; k < xe - xs; ++k) {
        const float kf = static_cast<float>(k);
        o[2 * k] = ax + sx * kf;
        o[2 * k + 1] = ay + sy * kf;
      }
    }
  }
  if (s == 1) return;
  // Cusp correction: the field minus its interpolant is sum_i w_i (phi_i - interp phi_i), and
  // only a centre's own kernel is far from linear between nodes near it. Adding that term
  // exactly within 2 steps of each centre removes the interpolation error where it is largest.
  // (Hand-written: no library evaluates an RBF field this way.)
  const int R = 2 * s;
  std::vector<float> node_phi, q;
  Eigen::ArrayXf rowdx2, rowe, rowint;
  for (int i = 0; i < n; ++i) {
    const float px = cx[i], py = cy[i];
    const int xa = std::max(0, static_cast<int>(std::floor(px)) - R),
              xb = std::min(size.width - 1, static_cast<int>(std::ceil(px)) + R);
    const int ya = std::max(0, static_cast<int>(std::floor(py)) - R),
              yb = std::min(size.height - 1, static_cast<int>(std::ceil(py)) + R);
    if (xa > xb || ya > yb) continue;
    const int ia = x0[xa], ib = x0[xb] + 1;
    const int ja = std::min(ya / s, gy - 2), jb = std::min(yb / s, gy - 2) + 1;
    const int nw = ib - ia + 1, len = xb - xa + 1;
    node_phi.assign(static_cast<size_t>(nw) * (jb - ja + 1), 0.f);
    q.resize(nw);
    for (int j = ja; j <= jb; ++j)
      for (int ii = ia; ii <= ib; ++ii)
        node_phi[(j - ja) * nw + (ii - ia)] =
            kern ? Phi<1>(std::sqrt((ii * s - px) * (ii * s - px) + (j * s - py) * (j * s - py)) * inv_k)
                 : Phi<0>(std::sqrt((ii * s - px) * (ii * s - px) + (j * s - py) * (j * s - py)) * inv_k);
    rowdx2.resize(len);
    rowint.resize(len);
    rowe.resize(len);
    for (int x = xa; x <= xb; ++x) rowdx2[x - xa] = (x - px) * (x - px);
    const float wxi = wx[i], wyi = wy[i];
    for (int y = ya; y <= yb; ++y) {
      const int y0 = std::min(y / s, gy - 2);
      const float fy = (y - y0 * s) * inv_s;
      const float* p0 = &node_phi[(y0 - ja) * nw];
      const float* p1 = &node_phi[(y0 + 1 - ja) * nw];
      // Interpolated between the node rows first, then linear in x cell by cell.
      for (int c = 0; c < nw; ++c) q[c] = p0[c] + (p1[c] - p0[c]) * fy;
      for (int x = xa; x <= xb;) {
        const int ci = x0[x], c0 = ci - ia;
        const int xe = ci + 2 == gx ? xb : std::min(xb, (ci + 1) * s - 1);
        const float slope = (q[c0 + 1] - q[c0]) * inv_s;
        const float v0 = q[c0] + slope * static_cast<float>(x - ci * s);
        float* ri = &rowint[x - xa];
        for (int k = 0; k <= xe - x; ++k) ri[k] = v0 + slope * static_cast<float>(k);
        x = xe + 1;
      }
      const float dy2y = (y - py) * (y - py);
      KernelRow(kern, rowdx2.data(), len, dy2y, inv_k, rowe.data());
      rowe -= rowint;
      float* out = map.ptr<float>(y) + 2 * xa;
      for (int x = 0; x < len; ++x) {
        out[2 * x] += wxi * rowe[x];
        out[2 * x + 1] += wyi * rowe[x];
      }
    }
  }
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
