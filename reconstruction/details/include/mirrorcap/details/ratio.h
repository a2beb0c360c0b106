#pragma once
// Expression ratio images (Tu et al. section 4.1, after Liu et al.): every frame's front view is
// warped onto the neutral frame's geometry and divided by the neutral frame, per colour channel
// and as luminance: R_i(p) = F_i(W_i(p)) / F_0(p).
//
// The warp is the paper's RBF warp through the tracked markers (rbf_warp.h), optionally
// refined densely (an optical flow on log-intensity high-passes between the RBF-warped frame
// and the neutral frame, smoothed so it cannot absorb wrinkles), and every pixel gets a
// registration confidence: pixels where the remaining alignment uncertainty times the neutral
// image's relative gradient would make a false crease larger than `max_false_ratio` are
// dropped and refilled from their trusted neighbours. Markers are masked and filled in both
// images before the division. All coordinates are full-image px; outputs are full-image size
// in the neutral frame's pixel coordinates.
// Thread-safety: option structs and free functions are reentrant; RatioExtractor is
// thread-bound (it caches the factorised RBF system).

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "mirrorcap/details/rbf_warp.h"

namespace mirrorcap {

// Marker positions of one frame in full-image px, keyed by marker label. Absent = not usable.
using MarkerSet = std::map<std::string, cv::Point2d>;

struct RatioOptions {
  double dark_level = 10.0;        // neutral luminance below this is not divided, 8-bit levels
  double marker_radius_px = 0;     // disc masked and filled per marker, px (0 = estimate)
  double marker_margin_px = 0.5;   // added to an estimated (half-contrast) radius: its
                                   // anti-aliased edge, px
  bool dot_footprint = true;       // with an estimated radius: each dot's own footprint in the
                                   // neutral (colour toward the dot's beyond 3 noise sd,
                                   // connected to its centre) is masked too (dots on a curved
                                   // face are ellipses: a circle leaves their long ends)
  double footprint_margin = 0.25;  // that footprint grown by this fraction of the radius (whole
                                   // px only: < 1 px grows nothing): the frame's dot differs
                                   // from the neutral's by the skin's strain, unitless
  double noise_sigma = -1;         // sensor noise sd of the luminance, 8-bit levels (-1:
                                   // estimated from the neutral frame inside the mask)
  double mask_margin_px = -1;      // face mask = marker hull grown by this, px (-1: half the
                                   // median marker spacing; the face extends past its markers)
  double smooth_sigma_px = 0.5;    // Gaussian smoothing of the ratio (Liu et al.), px (0 = off)
  double denoise_sigma_px = 0;     // then Lee's local-statistics filter over this Gaussian
                                   // window: where the ratio's local variance is no more than
                                   // the noise's (2 sigma^2 / F_0^2) it takes the local mean,
                                   // where detail stands out it is kept, px (0 = off; 2 halves
                                   // the ratio error on noisy faces but erases wrinkles near
                                   // the noise level: docs/details.md)
  double max_ratio = 8.0;          // ratios are clamped to [0, max_ratio], unitless
  bool Check(std::string* why) const;
};

enum class RefineMode { kNone, kFlow };  // kNone: the paper's plain RBF warp

struct RefineOptions {
  RefineMode mode = RefineMode::kFlow;
  bool smooth_kernel = true;        // with kFlow: the RBF uses the Matern 3/2 kernel
                                    // (RbfKernel::kMatern32, same k and map grid step)
                                    // instead of the paper's exp(-r/k)
  double highpass_sigma_px = 6.0;   // log-intensity high-pass before the flow, px
  double smooth_sigma_px = 8.0;     // regularisation: weighted Gaussian of the raw flow, px
  double max_residual_px = 10.0;    // refined residual is clamped to this length, px
  double prior_weight = 0.3;        // pull of the residual toward 0, relative to mean texture
  double robust_px = 0.75;          // IRLS scale: raw flow this far off the smooth field, px
  bool reject_new_structure = true; // downweight where the frame has detail the neutral lacks
  double evidence_sigma_px = 4.0;   // raw flow weighted by the share of the local high-pass
                                    // residual it explains, over this Gaussian, px (0 = off)
  double evidence_noise = 0.01;     // high-pass noise level in that share, ln units
  bool validate_flow = true;        // the smoothed field, too, is scaled by the share it explains
  bool confidence = true;           // drop and refill untrusted pixels
  double base_uncertainty_px = 0.3; // alignment uncertainty assumed everywhere, px (only
                                    // without measured_uncertainty)
  bool measured_uncertainty = true; // estimate the misregistration per pixel from the local
                                    // residual of the warped frame against the neutral one
  double residual_sigma_px = 2.0;   // window of that estimate (Gaussian), px
  double residual_highpass_px = 4.0;  // the residual is the log ratio minus its Gaussian
                                    // low-pass of this sigma (shading), px
  double edge_floor = 0.1;          // |grad ln F_0| below this (1/px) explains no residual
  bool shift_projection = true;     // the misregistration is the local least-squares shift d
                                    // with r ~ grad ln F_0 . d (Lucas-Kanade on the residual):
                                    // only residual that the neutral's own gradients explain
                                    // counts (noise, JPEG blocks and wrinkles mostly do not);
                                    // false: all residual energy is blamed on a shift
  double residual_noise_margin = 1.5;  // the residual energy the sensor noise alone explains
                                    // (2 sigma^2 / F_0^2) times this is not misregistration
                                    // (0: off); 1.5 ~ 3 sd of its mean over the window
  double max_false_ratio = 0.03;    // drop where |grad ln F_0| * uncertainty exceeds this
  double fill_sigma_px = 6.0;       // refill of dropped pixels: Gaussian of trusted ratios, px
  int flow_scale = 2;               // the flow is computed at 1 / flow_scale resolution (1 or 2)
  int flow_preset = 0;              // DIS preset: 0 ultrafast, 1 fast, 2 medium (OpenCV's);
                                    // the robust smoothing dominates the result: on the face
                                    // sweep 0 and 2 give the same figures, 0 at a third of
                                    // the cost (docs/details.md "Speed")
  bool Check(std::string* why) const;
};

struct DetailOptions {
  RbfOptions rbf;
  RatioOptions ratio;
  RefineOptions refine;
  bool Check(std::string* why) const;
};

// --- building blocks (exposed for tests and the GUI) ------------------------------------

// Face mask (CV_8U, 255 inside): `polygon` if it has >= 3 vertices, else the convex hull of
// `markers` grown by margin_px; intersected with `view_mask` when that is not empty.
cv::Mat FaceMask(cv::Size size, const std::vector<cv::Point2d>& markers, double margin_px,
                 const std::vector<cv::Point2d>& polygon, const cv::Mat& view_mask);

// Estimates the dot radius (px) from the neutral image: where the colour along rings around
// each marker settles to the surrounding skin. Returns the median over markers (>= 1 px).
double EstimateMarkerRadius(const cv::Mat& image_bgr, const std::vector<cv::Point2d>& markers);

// Replaces every disc (centre, radius_px) in `image` (any type, 1-4 channels) by a smooth fill
// from the pixels just outside it (normalised convolution over a local window).
void FillDiscs(cv::Mat& image, const std::vector<cv::Point2d>& centres, double radius_px);

// Luminance (Rec. 601 weights) of a BGR float image.
cv::Mat Luminance(const cv::Mat& bgr32f);

// Cosine interpolation between keyframes a (t = 0) and b (t = 1): w = (1 - cos(pi t)) / 2.
cv::Mat CosineBlend(const cv::Mat& a, const cv::Mat& b, double t);

// --- per-frame extraction ------------------------------------------------------------------

// What Process keeps besides the ratios (each costs a full-size copy per frame).
enum ProcessKeep : unsigned {
  kKeepNothing = 0,
  kKeepConfidence = 1,  // FrameDetails::confidence
  kKeepWarp = 2,        // FrameDetails::warp_map and warped
  kKeepAll = 3,
};

struct FrameDetails {
  bool ok = false;
  std::string message;   // why the frame failed (e.g. too few markers), or "ok"
  cv::Mat ratio;         // CV_32FC3 B,G,R ratios; 1 outside the mask
  cv::Mat ratio_luma;    // CV_32F luminance ratio; 1 outside the mask
  cv::Mat confidence;    // CV_32F full image, [0, 1] registration confidence (the mask if
                         // off); only with kKeepConfidence
  cv::Rect roi;          // the mask's bounding box: warp_map and warped cover only it
  cv::Mat warp_map;      // CV_32FC2 over roi: neutral px (roi.x + x, roi.y + y) -> this
                         // frame's full-image px (the warp actually used); kKeepWarp
  cv::Mat warped;        // CV_32FC3 over roi: the frame in neutral coordinates (discs
                         // filled); kKeepWarp
  int markers_used = 0;
  double refine_rms_px = 0;   // RMS of the dense correction inside the mask, px
  double dropped_fraction = 0;  // fraction of mask pixels with confidence < 0.5
  // Where the time went (this thread's CPU time, ms): Process's stages in order.
  struct StageMs {
    double match = 0, warp = 0, refine = 0, ratio = 0, confidence = 0, fill = 0, write = 0, summarise = 0;
  } stage_ms;
};

class RatioExtractor {
 public:
  // `neutral_bgr`: the neutral frame (CV_8UC3 or CV_16UC3); `neutral_markers`: its front-view
  // markers; `view_mask`: the front view's polygon mask (empty = whole image); `face_polygon`:
  // an edited face mask (empty = marker hull). Throws InputError (naming `context`) when the
  // options are invalid or the neutral markers cannot carry an RBF warp.
  RatioExtractor(const cv::Mat& neutral_bgr, const MarkerSet& neutral_markers,
                 const cv::Mat& view_mask, const std::vector<cv::Point2d>& face_polygon,
                 const DetailOptions& options, const std::string& context);
  ~RatioExtractor();

  // Ratio of one frame against the neutral one. Markers absent from either set are ignored;
  // a frame whose markers cannot carry a warp returns ok = false with the reason.
  // `keep`: ProcessKeep bits. Work buffers are reused between calls; returned images are
  // always fresh (safe to keep).
  FrameDetails Process(const cv::Mat& frame_bgr, const MarkerSet& markers, unsigned keep = kKeepNothing);

  const cv::Mat& mask() const;     // CV_8U 255 where ratios are valid (face, not dark)
  double marker_radius_px() const;
  double noise_sigma() const;      // the luminance noise sd used, 8-bit levels
  const cv::Mat& marker_holes() const;  // CV_8U full image, 255 where marker discs are filled
  const cv::Mat& neutral() const;  // CV_32FC3, markers filled (inside roi)
  cv::Rect roi() const;            // bounding box of mask(): the only pixels processed

  struct Impl;  // (public only for the implementation's helpers)

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace mirrorcap
