#include "mirrorcap/trajectories/postprocess.h"

#include <algorithm>
#include <cmath>
#include <set>

#include <Eigen/Dense>
#include <Eigen/Geometry>

#include "mirrorcap/common/errors.h"

namespace mirrorcap {

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Biquad {
  double b0, b1, b2, a1, a2;
};

// 2nd-order Butterworth low-pass by the bilinear transform with pre-warping. The two passes of
// filtfilt square the magnitude response; dividing the analog cut-off by (sqrt(2) - 1)^(1/4)
// puts the -3 dB point of the combined filter at cutoff_hz (Winter, Biomechanics and Motor
// Control of Human Movement).
Biquad ButterworthLowPass(double cutoff_hz, double rate_hz) {
  const double two_pass_correction = std::pow(std::sqrt(2.0) - 1.0, 0.25);
  const double k = std::tan(kPi * cutoff_hz / rate_hz) / two_pass_correction;
  const double k2 = k * k;
  const double norm = 1.0 / (1.0 + std::sqrt(2.0) * k + k2);
  Biquad q;
  q.b0 = k2 * norm;
  q.b1 = 2.0 * q.b0;
  q.b2 = q.b0;
  q.a1 = 2.0 * (k2 - 1.0) * norm;
  q.a2 = (1.0 - std::sqrt(2.0) * k + k2) * norm;
  return q;
}

// Direct form II transposed, the state started at the steady state of a constant input
// equal to the first sample (unit DC gain), as scipy's lfilter_zi.
void FilterInPlace(const Biquad& q, std::vector<double>* x) {
  if (x->empty()) return;
  const double x0 = (*x)[0];
  double z2 = (q.b2 - q.a2) * x0;
  double z1 = (q.b1 - q.a1) * x0 + z2;
  for (double& v : *x) {
    const double in = v;
    const double out = q.b0 * in + z1;
    z1 = q.b1 * in - q.a1 * out + z2;
    z2 = q.b2 * in - q.a2 * out;
    v = out;
  }
}

// No packaged library in our dependencies provides filtfilt (OpenCV has no IIR filtering),
// so it is written here: odd-reflection padding, forward pass, backward pass.
std::vector<double> FiltFilt(const Biquad& q, const std::vector<double>& x, int pad) {
  const int n = static_cast<int>(x.size());
  pad = std::min(pad, n - 1);
  std::vector<double> ext;
  ext.reserve(n + 2 * pad);
  for (int i = pad; i >= 1; --i) ext.push_back(2.0 * x[0] - x[i]);
  ext.insert(ext.end(), x.begin(), x.end());
  for (int i = 1; i <= pad; ++i) ext.push_back(2.0 * x[n - 1] - x[n - 1 - i]);
  FilterInPlace(q, &ext);
  std::reverse(ext.begin(), ext.end());
  FilterInPlace(q, &ext);
  std::reverse(ext.begin(), ext.end());
  return std::vector<double>(ext.begin() + pad, ext.begin() + pad + n);
}

int PadLength(double cutoff_hz, double rate_hz) {
  return std::max(9, static_cast<int>(std::ceil(rate_hz / cutoff_hz)));
}

}  // namespace

bool SmoothingOptions::Check(double rate_hz, std::string* why) const {
  auto fail = [why](const std::string& msg) {
    if (why) *why = msg;
    return false;
  };
  if (!(rate_hz > 0) || !std::isfinite(rate_hz))
    return fail("the frame rate must be known (positive) to smooth");
  if (!(cutoff_hz > 0) || !std::isfinite(cutoff_hz)) return fail("cut-off must be positive (Hz)");
  if (!(cutoff_hz < 0.5 * rate_hz))
    return fail("cut-off " + std::to_string(cutoff_hz) + " Hz must be below half the frame rate (" +
                std::to_string(0.5 * rate_hz) + " Hz)");
  if (min_run_frames < 2) return fail("min_run_frames must be at least 2");
  return true;
}

std::vector<double> ZeroPhaseLowPass(const std::vector<double>& samples, double cutoff_hz,
                                     double rate_hz) {
  if (samples.size() < 2) return samples;
  return FiltFilt(ButterworthLowPass(cutoff_hz, rate_hz), samples,
                  PadLength(cutoff_hz, rate_hz));
}

SmoothingSummary SmoothTrajectories(Trajectories* t, const SmoothingOptions& options) {
  std::string why;
  Require(options.Check(t->rate_hz, &why), "smoothing", why);
  const Biquad q = ButterworthLowPass(options.cutoff_hz, t->rate_hz);
  const int pad = PadLength(options.cutoff_hz, t->rate_hz);
  SmoothingSummary s;
  for (int m = 0; m < t->marker_count(); ++m) {
    int f = 0;
    while (f < t->frame_count) {
      if (!t->at(f, m).valid()) {
        ++f;
        continue;
      }
      int end = f;
      while (end < t->frame_count && t->at(end, m).valid()) ++end;
      const int n = end - f;
      if (n < options.min_run_frames) {
        ++s.runs_too_short;
      } else {
        for (int axis = 0; axis < 3; ++axis) {
          std::vector<double> x(n);
          for (int i = 0; i < n; ++i) x[i] = t->at(f + i, m).position_mm[axis];
          const std::vector<double> y = FiltFilt(q, x, pad);
          for (int i = 0; i < n; ++i) t->at(f + i, m).position_mm[axis] = y[i];
        }
        for (int i = 0; i < n; ++i) t->at(f + i, m).smoothed = true;
        ++s.runs_smoothed;
        s.points_smoothed += n;
      }
      f = end;
    }
  }
  return s;
}

GapFillSummary FillGaps(Trajectories* t, int max_gap_frames) {
  GapFillSummary s;
  if (max_gap_frames <= 0) return s;
  for (int m = 0; m < t->marker_count(); ++m) {
    int f = 0;
    while (f < t->frame_count && !t->at(f, m).valid()) ++f;  // leading gap: never filled
    while (f < t->frame_count) {
      if (t->at(f, m).valid()) {
        ++f;
        continue;
      }
      const int a = f - 1;  // last valid before the gap
      int b = f;
      while (b < t->frame_count && !t->at(b, m).valid()) ++b;
      if (b >= t->frame_count) break;  // trailing gap: never filled
      const int len = b - a - 1;
      if (len > max_gap_frames) {
        ++s.gaps_left;
        f = b;
        continue;
      }
      const Eigen::Vector3d p0 = t->at(a, m).position_mm;
      const Eigen::Vector3d p1 = t->at(b, m).position_mm;
      const double span = b - a;
      // Tangents per frame from the neighbouring points, the chord where there is none.
      const Eigen::Vector3d chord = (p1 - p0) / span;
      const Eigen::Vector3d m0 =
          (a > 0 && t->at(a - 1, m).valid()) ? Eigen::Vector3d(p0 - t->at(a - 1, m).position_mm)
                                             : chord;
      const Eigen::Vector3d m1 = (b + 1 < t->frame_count && t->at(b + 1, m).valid())
                                     ? Eigen::Vector3d(t->at(b + 1, m).position_mm - p1)
                                     : chord;
      for (int g = a + 1; g < b; ++g) {
        const double u = (g - a) / span;
        const double u2 = u * u, u3 = u2 * u;
        const double h00 = 2 * u3 - 3 * u2 + 1, h10 = u3 - 2 * u2 + u;
        const double h01 = -2 * u3 + 3 * u2, h11 = u3 - u2;
        Point3D& p = t->at(g, m);
        const std::uint8_t observed = p.views_observed;
        p = Point3D();
        p.views_observed = observed;
        p.position_mm = h00 * p0 + h10 * span * m0 + h01 * p1 + h11 * span * m1;
        p.status = PointStatus::kInterpolated;
        p.why_missing = MissingReason::kNone;
        ++s.points_filled;
      }
      ++s.gaps_filled;
      f = b;
    }
  }
  return s;
}

bool HeadFrameOptions::Check(std::string* why) const {
  auto fail = [why](const std::string& msg) {
    if (why) *why = msg;
    return false;
  };
  if (markers.size() < 3) return fail("the head frame needs at least 3 markers");
  std::set<std::string> unique(markers.begin(), markers.end());
  if (unique.size() != markers.size()) return fail("a head marker is named twice");
  if (!(max_fit_rms_mm > 0)) return fail("max_fit_rms_mm must be positive");
  return true;
}

HeadFrameSummary ToHeadFrame(Trajectories* t, const HeadFrameOptions& options) {
  std::string why;
  Require(options.Check(&why), "head frame", why);
  std::vector<int> idx;
  for (const std::string& label : options.markers) {
    const int i = t->MarkerIndex(label);
    Require(i >= 0, "head frame", "marker '" + label + "' is not in the trajectories");
    idx.push_back(i);
  }
  const int k = static_cast<int>(idx.size());
  HeadFrameSummary s;
  int ref = options.reference_frame;
  auto all_valid = [&](int f) {
    for (int i : idx)
      if (!t->at(f, i).valid()) return false;
    return true;
  };
  if (ref < 0) {
    for (int f = 0; f < t->frame_count && ref < 0; ++f)
      if (all_valid(f)) ref = f;
    Require(ref >= 0, "head frame", "no frame has all head markers reconstructed");
  } else {
    Require(ref < t->frame_count, "head frame",
            "reference frame " + std::to_string(ref) + " is past the last frame");
    Require(all_valid(ref), "head frame",
            "not every head marker is reconstructed in reference frame " + std::to_string(ref));
  }
  s.reference_frame = ref;
  Eigen::Matrix3Xd reference(3, k);
  for (int j = 0; j < k; ++j) reference.col(j) = t->at(ref, idx[j]).position_mm;
  const Eigen::Vector3d origin = reference.rowwise().mean();
  reference.colwise() -= origin;
  {
    Eigen::JacobiSVD<Eigen::Matrix3Xd> svd(reference);
    Require(svd.singularValues()(1) / std::sqrt(double(k)) > 1.0, "head frame",
            "the head markers are (nearly) collinear in the reference frame");
  }

  std::vector<double> fits;
  for (int f = 0; f < t->frame_count; ++f) {
    std::vector<int> cols;
    for (int j = 0; j < k; ++j)
      if (t->at(f, idx[j]).valid()) cols.push_back(j);
    bool ok = cols.size() >= 3;
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    if (ok) {
      Eigen::Matrix3Xd src(3, cols.size()), dst(3, cols.size());
      for (size_t c = 0; c < cols.size(); ++c) {
        src.col(c) = t->at(f, idx[cols[c]]).position_mm;
        dst.col(c) = reference.col(cols[c]);
      }
      Eigen::Matrix3Xd centered = src.colwise() - src.rowwise().mean();
      Eigen::JacobiSVD<Eigen::Matrix3Xd> svd(centered);
      ok = svd.singularValues()(1) / std::sqrt(double(cols.size())) > 1.0;
      if (ok) {
        T = Eigen::umeyama(src, dst, false);
        const Eigen::Matrix3Xd moved =
            (T.topLeftCorner<3, 3>() * src).colwise() + T.topRightCorner<3, 1>();
        const double rms = std::sqrt((moved - dst).colwise().squaredNorm().mean());
        ok = rms <= options.max_fit_rms_mm;
        if (ok) fits.push_back(rms);
      }
    }
    for (int m = 0; m < t->marker_count(); ++m) {
      Point3D& p = t->at(f, m);
      if (!p.valid()) continue;
      if (ok) {
        p.position_mm = T.topLeftCorner<3, 3>() * p.position_mm + T.topRightCorner<3, 1>();
      } else {
        p.status = PointStatus::kMissing;
        p.why_missing = MissingReason::kNoHeadFrame;
        p.position_mm.setConstant(Point3D::kNaN);
      }
    }
    if (!ok) ++s.frames_without_head;
  }
  if (!fits.empty()) {
    std::sort(fits.begin(), fits.end());
    s.median_fit_rms_mm = fits[fits.size() / 2];
    s.max_fit_rms_mm = fits.back();
  }
  t->frame_name = "head:";
  for (int j = 0; j < k; ++j) t->frame_name += (j ? "," : "") + options.markers[j];
  return s;
}

std::vector<std::string> ParseFrameSpec(const std::string& text, const std::string& field) {
  if (text == "camera") return {};
  Require(text.rfind("head:", 0) == 0, field,
          "must be 'camera' or 'head:<m1,m2,m3>', got '" + text + "'");
  std::vector<std::string> labels;
  std::string rest = text.substr(5);
  size_t start = 0;
  while (true) {
    const size_t comma = rest.find(',', start);
    const std::string label = rest.substr(start, comma == std::string::npos ? std::string::npos
                                                                             : comma - start);
    Require(!label.empty(), field, "empty marker label in '" + text + "'");
    labels.push_back(label);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  HeadFrameOptions check;
  check.markers = labels;
  std::string why;
  Require(check.Check(&why), field, why);
  return labels;
}

}  // namespace mirrorcap
