#pragma once
// Marker colours as HSV ranges, parsed from the --marker-color text (a plain name or an
// explicit range) or proposed from a marker the operator clicked.
//
// Units (docs/tracking.md): hue in degrees [0, 360) on the usual colour wheel (red 0, yellow
// 60, green 120, cyan 180, blue 240, magenta 300); saturation and value in percent [0, 100].
// A hue range with h_lo_deg > h_hi_deg wraps through 0 (reds). Text form:
//   hsv:H1-H2,S1-S2,V1-V2      e.g. hsv:90-150,35-100,12-100   or  hsv:340-20,40-100,15-100
// Thread-safety: value types and free functions, reentrant.

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

namespace mirrorcap {

struct HsvRange {
  // The defaults are the "green" preset (kDefaultMarkerColor), so that a default-built
  // detector and `--marker-color green` look for the same dots.
  double h_lo_deg = 80, h_hi_deg = 160;  // hue range, deg; lo > hi wraps through 0
  double s_lo_pct = 30, s_hi_pct = 100;  // saturation range, percent
  double v_lo_pct = 10, v_hi_pct = 100;  // value (max of R, G, B) range, percent

  bool Check(std::string* why) const;
  bool Contains(double h_deg, double s_pct, double v_pct) const;
  bool ContainsBgr(const cv::Vec3b& bgr) const;
  double HueCenterDeg() const;  // the middle of the hue range (respecting the wrap)
  std::string ToString() const;  // the "hsv:..." text form, parseable by ParseMarkerColor
};

// The default marker colour: green (skin holds almost no green, so it separates best).
constexpr const char* kDefaultMarkerColor = "green";

// Names accepted by ParseMarkerColor, in order: red, orange, yellow, green, cyan, blue,
// purple, magenta, pink.
std::vector<std::string> MarkerColorNames();

// A name (case-insensitive) or the "hsv:" form. Throws InputError("<context>: ...") naming the
// bad part and listing the accepted names.
HsvRange ParseMarkerColor(const std::string& text, const std::string& context);

// The "auto from a clicked marker" helper: looks at the blob of similar colour around the
// clicked pixel (full-image px of a BGR frame) and proposes a range that holds its core with
// a margin for shading and for oblique views in the mirrors. `ok` is false (with `message`)
// when the click is outside the image or on an unsaturated (skin, grey) pixel.
struct ColorProposal {
  bool ok = false;
  HsvRange range;
  int pixels = 0;           // pixels of the clicked blob the proposal was built from
  double hue_deg = 0;       // median hue of the blob
  std::string message;      // why not ok, or a one-line summary
};
ColorProposal ProposeMarkerColor(const cv::Mat& frame_bgr, cv::Point2d clicked_px,
                                 int search_radius_px = 12);

// Per-pixel HSV of an 8-bit BGR pixel in the units above.
void BgrToHsv(const cv::Vec3b& bgr, double* h_deg, double* s_pct, double* v_pct);

}  // namespace mirrorcap
