#pragma once
// Coloured-marker detection in every view of a frame: colour gate (HSV range), connected
// components, size / roundness / fill gates, and sub-pixel centres.
//
// Centres (CentroidMethod::kCoverage, the default) are coverage-weighted: each pixel near a
// blob gets its estimated marker coverage in [0, 1] from its colour, measured along the
// marker-minus-background colour axis with the background fitted as a plane (the face's
// shading) on a ring around the blob. Anti-aliased rims then count in proportion, and a shading
// gradient does not pull the centre. kIntensity is the plain intensity-weighted centroid of the
// thresholded blob (kept as the reference the accuracy tests compare with).
// Blobs that touch the view polygon's border are marked `partial` (their centres are biased).
//
// Lossy copies (4:2:0 chroma, compression): there small dots lose most of their saturation and
// their hue drifts toward the skin's, so the HSV gate misses them. On its first frame the
// detector runs both ways and settles on the "reduced chroma" one when the HSV gate finds
// clearly fewer of the dots the contrast score finds: each pixel is then scored by its
// colour's offset from the local background (a box mean at half resolution, the chroma's own
// grid) along the take's marker-minus-skin axis (learned from that frame's dots), with
// thresholds from the frame's own scatter; centres are coverage-weighted on luma, which 4:2:0
// keeps at full resolution (docs/tracking.md, "Detection").
// Thread-safety: a MarkerDetector is immutable after construction except for the auto scan
// step it settles on during its first Detect call; use one per thread.

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/tracking/marker_color.h"

namespace mirrorcap {

enum class CentroidMethod { kCoverage, kIntensity };

struct DetectorOptions {
  HsvRange color;               // marker colour (default: green)
  double min_area_px = 3;       // smallest blob core, px^2
  double max_area_px = 4000;    // largest blob core, px^2
  double min_roundness = 0.12;  // minor / major axis of the blob's moment ellipse (grazing
                                // mirror views flatten dots a lot), unitless
  double min_fill = 0.45;       // core area / moment-ellipse area, unitless (1 = solid ellipse)
  int scan_step_px = 0;         // coarse scan stride, px: 1 every pixel, 2 every other; 0 = auto
                                // (full resolution on the first frame, then 2 if every dot's
                                // core is at least 20 px^2)
  int border_margin_px = 1;     // blobs within this of a view's border are partial, px
  double trusted_roundness = 0.12; // flatter blobs are detected but marked partial, unitless;
                                   // at min_roundness (the default) no flattened dot is: dots
                                   // seen obliquely keep centres within 0.5 px on the simulator
  CentroidMethod centroid = CentroidMethod::kCoverage;
  double max_background_scatter = 0.1;  // kCoverage: where the skin around a dot scatters by
                                        // more than this (RMS, in units of the dot's colour
                                        // contrast) the dot gets the intensity centroid instead,
                                        // unitless (0.1 was best on three simulated rigs)
  double min_marker_contrast = 0.25;  // a blob of the colour gate whose colour stands out from
                                      // its ring by less than this share of the take's marker
                                      // contrast (learned from the first frame's dots) is no
                                      // dot: ruddy skin, lips, shading; unitless (0: off)

  bool Check(std::string* why) const;
};

struct Detection {
  double u_px = 0, v_px = 0;       // sub-pixel centre, full-image px
  double area_px = 0;              // coverage-weighted area, px^2
  double core_area_px = 0;         // pixels inside the colour range, px^2
  double major_px = 0, minor_px = 0;  // semi-axes of the moment ellipse, px
  double roundness = 0;            // minor / major, unitless
  bool partial = false;            // touches the view border or flatter than trusted_roundness:
                                   // centre biased
};

class MarkerDetector {
 public:
  // Throws InputError if `options` fail Check().
  MarkerDetector(const ViewLayout& layout, const DetectorOptions& options);

  const ViewLayout& layout() const { return layout_; }
  const DetectorOptions& options() const { return options_; }
  int scan_step_px() const { return step_; }  // the stride in use (after auto settles)
  // True once the first frame showed chroma too weak for the HSV gate (a lossy copy): the
  // contrast-score path is in use.
  bool reduced_chroma() const { return reduced_; }
  // The first frame's share of the chroma's fine detail around the dots that a 4:2:0 round trip
  // removes (about 0.4 on decoded H.264 / MJPEG files, 0.55 and more on lossless frames); the
  // reduced-chroma path is taken only below 0.5.
  double chroma_fine_share() const { return chroma_fine_share_; }

  // Detections per view (index as in the layout), each list sorted by v then u.
  std::vector<std::vector<Detection>> Detect(const cv::Mat& frame_bgr);
  std::vector<Detection> DetectView(const cv::Mat& frame_bgr, int view);
  // The blob nearest `px` within `radius_px` in view `view` (full resolution), if any: the
  // GUI's "snap to marker" and the tracker's local re-search.
  std::optional<Detection> DetectNear(const cv::Mat& frame_bgr, int view, cv::Point2d px,
                                      double radius_px) const;

 private:
  struct ViewData {
    cv::Rect roi;
    cv::Mat mask;    // CV_8U over roi, 255 inside the polygon
    cv::Mat inner;   // mask eroded by border_margin_px
  };
  // The reduced-chroma path's local background: a masked box mean of the view at half
  // resolution over `rect` (full-image px, inside the view's roi), CV_32FC3; pixel (x, y) of the
  // frame reads it at ((x - origin.x) / 2, (y - origin.y) / 2).
  struct Background {
    cv::Mat half;
    cv::Point origin;
    double min_contrast = 0.3;  // a core pixel's least contrast along axis_, unitless
  };
  Background LocalBackground(const cv::Mat& frame, int view, const cv::Rect& rect) const;
  std::vector<Detection> DetectViewHsv(const cv::Mat& frame, int view,
                                       std::vector<cv::Vec3d>* axes);
  // `min_contrast` (if set) receives the view's candidate threshold of this frame.
  std::vector<Detection> DetectViewReduced(const cv::Mat& frame, int view,
                                           std::vector<cv::Vec3d>* axes,
                                           double* min_contrast) const;
  // Detects the blobs whose core lies in `win` (full-image px) of view `view`: the core from the
  // HSV gate, or with `bg` from the contrast score (and the centre from luma). `axes` (if set)
  // receives each kept blob's core-minus-ring colour.
  void DetectInWindow(const cv::Mat& frame, int view, const cv::Rect& win,
                      const cv::Rect& accept, const Background* bg,
                      std::vector<Detection>* out, std::vector<cv::Vec3d>* axes) const;
  // Contrast of `p` over background `b` along axis_ (1 = a full marker), and whether its offset
  // points along the axis (within 45 deg).
  double Along(const cv::Vec3d& d, bool* on_axis) const {
    const double al = d.dot(axis_) / axis2_;
    *on_axis = al > 0 && 2 * al * al * axis2_ >= d.dot(d);
    return al;
  }
  bool InColor(const cv::Vec3b& p) const {
    return lut_[((p[0] >> 2) << 12) | ((p[1] >> 2) << 6) | (p[2] >> 2)] != 0;
  }

  ViewLayout layout_;
  DetectorOptions options_;
  int step_ = 1;
  bool auto_step_ = false;
  std::vector<ViewData> views_;
  std::vector<unsigned char> lut_;  // 6 bits per channel, B G R order
  // Reduced-chroma path, settled on the first frame with dots.
  bool settled_ = false;
  bool reduced_ = false;
  bool hsv_gate_ = false;     // HSV path: min_marker_contrast applies (axis_ learned)
  bool blob_gate_ = true;     // reduced path: blobs off the take's axis are no dots (off while
                              // the first frame's decision counts)
  cv::Vec3d axis_{0, 0, 0};   // the take's marker-minus-skin colour, 8-bit BGR units
  double axis2_ = 1;
  double chroma_fine_share_ = 1;  // ChromaFineShare of the first frame (detector.cc)
  int box_half_px_ = 7;       // box mean's width at half resolution (odd), px
  std::vector<double> view_contrast_;  // per view: the last frame's candidate threshold along
                                       // axis_ (from its own scatter), unitless
};

}  // namespace mirrorcap
