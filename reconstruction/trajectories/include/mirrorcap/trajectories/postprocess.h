#pragma once
// After triangulation: zero-phase low-pass smoothing, gap filling on request, and the
// head-fixed frame. None of them invents data silently: smoothing runs inside each unbroken
// run of valid points and never bridges a gap; filled points are kPointStatus::kInterpolated
// (no views, no residual); frames where the head frame cannot be fixed become missing.
// Thread-safety: the functions are reentrant.

#include <string>
#include <vector>

#include "mirrorcap/trajectories/trajectories.h"

namespace mirrorcap {

struct SmoothingOptions {
  double cutoff_hz = 6.0;  // -3 dB cut-off of the whole (two-pass) filter, Hz; < rate / 2
  int min_run_frames = 4;  // shorter runs of valid points are left unsmoothed, frames
  bool Check(double rate_hz, std::string* why) const;
};

struct SmoothingSummary {
  int runs_smoothed = 0;
  int runs_too_short = 0;  // left as they were
  int points_smoothed = 0;
};

// A 2nd-order Butterworth low-pass run forward and backward (zero phase, 4th order overall),
// the cut-off corrected for the two passes (Winter) so the result is -3 dB at cutoff_hz. The
// ends are padded by odd reflection and the filter state starts at steady state, as
// scipy.signal.filtfilt does. Smooths measured and interpolated points in place, per marker
// and per run of consecutive valid frames. Throws InputError if the options do not fit
// `trajectories.rate_hz`.
SmoothingSummary SmoothTrajectories(Trajectories* trajectories, const SmoothingOptions& options);

// The filter itself on one sequence (exposed for tests): zero-phase Butterworth low-pass.
std::vector<double> ZeroPhaseLowPass(const std::vector<double>& samples, double cutoff_hz,
                                     double rate_hz);

struct GapFillSummary {
  int gaps_filled = 0;
  int points_filled = 0;
  int gaps_left = 0;  // inner gaps longer than the limit (ends of the take are never filled)
};

// Fills every gap of at most `max_gap_frames` missing frames that has valid points on both
// sides, by cubic Hermite interpolation (tangents from the neighbouring points); the filled
// points are kInterpolated with no views and no residual. Gaps at the start or end of the
// take are never filled (no extrapolation). max_gap_frames <= 0 does nothing.
GapFillSummary FillGaps(Trajectories* trajectories, int max_gap_frames);

struct HeadFrameOptions {
  std::vector<std::string> markers;  // 3+ stable markers that move with the head (labels)
  int reference_frame = -1;          // frame fixing the axes; -1: first frame with all markers
  double max_fit_rms_mm = 2.0;       // a frame whose rigid fit is worse is marked missing, mm
  bool Check(std::string* why) const;
};

struct HeadFrameSummary {
  int reference_frame = -1;
  int frames_without_head = 0;  // fewer than 3 head markers valid, or fit worse than the limit
  double median_fit_rms_mm = Point3D::kNaN;
  double max_fit_rms_mm = Point3D::kNaN;  // over the frames kept
};

// Expresses every point in the head-fixed frame: its origin is the centroid of the head
// markers at the reference frame and its axes are the camera's axes at that frame. For each
// frame the rigid motion (rotation + translation, no scale; Umeyama) that maps the head
// markers valid in that frame onto their reference positions is applied to all points.
// Sets frame_name to "head:<m1,m2,...>". Throws InputError naming a marker that is not in
// `trajectories` or if no frame has all head markers.
HeadFrameSummary ToHeadFrame(Trajectories* trajectories, const HeadFrameOptions& options);

// Parses the --frame value: "camera" (empty result) or "head:m1,m2,m3[,...]" (the labels).
// Throws InputError naming `field` on anything else.
std::vector<std::string> ParseFrameSpec(const std::string& text, const std::string& field);

}  // namespace mirrorcap
