#include "mirrorcap/trajectories/reconstruct.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>

#include "mirrorcap/common/errors.h"

namespace mirrorcap {

bool ReconstructOptions::Check(std::string* why) const {
  auto fail = [why](const std::string& msg) {
    if (why) *why = msg;
    return false;
  };
  if (!triangulation.Check(why)) return false;
  if (!(smooth_hz >= 0) || !std::isfinite(smooth_hz))
    return fail("smoothing cut-off must be 0 (off) or a positive number of Hz");
  if (fill_gaps_max_frames < 0) return fail("gap filling limit must be 0 (off) or positive");
  if (!head_markers.empty()) {
    HeadFrameOptions head;
    head.markers = head_markers;
    head.max_fit_rms_mm = head_max_fit_rms_mm;
    if (!head.Check(why)) return false;
  }
  return true;
}

ReconstructResult Reconstruct(const ReconstructInput& input, const ReconstructOptions& options,
                              const std::function<void(int, int)>& progress) {
  std::string why;
  Require(options.Check(&why), "reconstruct options", why);
  Require(input.input_size == input.rig.image_size, input.context,
          "the rig is calibrated for " + std::to_string(input.rig.image_size.width) + "x" +
              std::to_string(input.rig.image_size.height) + " but the input frames are " +
              std::to_string(input.input_size.width) + "x" +
              std::to_string(input.input_size.height));
  if (options.smooth_hz > 0) {
    SmoothingOptions smoothing;
    smoothing.cutoff_hz = options.smooth_hz;
    Require(smoothing.Check(input.rate_hz, &why), input.context + ": smoothing", why);
  }

  ReconstructResult r;
  r.trajectories = TriangulateTracks(input.rig, input.observations, input.markers,
                                     input.frame_count, input.rate_hz, options.triangulation,
                                     &r.triangulation, progress);
  Trajectories& t = r.trajectories;
  bool any_two_views = false;
  for (const Point3D& p : t.points)
    if (std::popcount(static_cast<unsigned>(p.views_observed)) >= 2) any_two_views = true;
  Require(any_two_views, input.context,
          "no marker is seen in two views in any frame (check the tracks and the view names)");
  if (r.triangulation.points_measured == 0) {
    r.termination = ReconstructTermination::kNoValidPoints;
    r.message = "markers are seen in two or more views, but the views never agree within " +
                std::to_string(options.triangulation.max_residual_px) +
                " px: the rig does not fit this take";
    r.quality = ComputeMarkerQuality(t);
    return r;
  }
  // Before smoothing and the head frame: the points as measured, in the camera frame.
  r.calibration = EstimateCalibrationUncertainty(input.rig, input.rig.stddev, t);
  if (options.smooth_hz > 0) {
    SmoothingOptions smoothing;
    smoothing.cutoff_hz = options.smooth_hz;
    r.smoothing = SmoothTrajectories(&t, smoothing);
  }
  if (options.fill_gaps_max_frames > 0) r.gaps = FillGaps(&t, options.fill_gaps_max_frames);
  if (!options.head_markers.empty()) {
    HeadFrameOptions head;
    head.markers = options.head_markers;
    head.reference_frame = options.head_reference_frame;
    head.max_fit_rms_mm = options.head_max_fit_rms_mm;
    r.head = ToHeadFrame(&t, head);
  }
  r.quality = ComputeMarkerQuality(t);
  r.termination = ReconstructTermination::kSuccess;
  char buf[160];
  std::snprintf(buf, sizeof(buf), "%d points measured, median reprojection RMS %.3f px",
                r.triangulation.points_measured, r.triangulation.median_rms_px);
  r.message = buf;
  return r;
}

std::string DescribeReconstruction(const ReconstructResult& r) {
  const Trajectories& t = r.trajectories;
  const TriangulationSummary& s = r.triangulation;
  std::string out;
  char buf[256];
  std::snprintf(buf, sizeof(buf), "%s\nframes: %d  markers: %d  frame: %s\n", r.message.c_str(),
                t.frame_count, t.marker_count(), t.frame_name.c_str());
  out += buf;
  std::snprintf(buf, sizeof(buf),
                "measured: %d  single view (missing): %d  inconsistent (missing): %d  poor "
                "geometry (missing): %d  views rejected: %d\n",
                s.points_measured, s.points_single_view, s.points_inconsistent,
                s.points_poor_geometry, s.views_rejected);
  out += buf;
  if (r.smoothing.runs_smoothed + r.smoothing.runs_too_short > 0) {
    std::snprintf(buf, sizeof(buf), "smoothed: %d points in %d runs (%d runs too short)\n",
                  r.smoothing.points_smoothed, r.smoothing.runs_smoothed,
                  r.smoothing.runs_too_short);
    out += buf;
  }
  if (r.gaps.gaps_filled + r.gaps.gaps_left > 0) {
    std::snprintf(buf, sizeof(buf), "gaps filled: %d (%d points, interpolated); left: %d\n",
                  r.gaps.gaps_filled, r.gaps.points_filled, r.gaps.gaps_left);
    out += buf;
  }
  out += DescribeCalibrationUncertainty(r.calibration) + "\n";
  if (r.head.reference_frame >= 0) {
    std::snprintf(buf, sizeof(buf),
                  "head frame: reference frame %d, fit RMS median %.3f mm max %.3f mm, %d "
                  "frames without head\n",
                  r.head.reference_frame, r.head.median_fit_rms_mm, r.head.max_fit_rms_mm,
                  r.head.frames_without_head);
    out += buf;
  }
  std::vector<const MarkerQuality*> worst;
  for (const MarkerQuality& q : r.quality) worst.push_back(&q);
  std::sort(worst.begin(), worst.end(), [](const MarkerQuality* a, const MarkerQuality* b) {
    return a->share_measured < b->share_measured;
  });
  for (size_t i = 0; i < worst.size() && i < 5; ++i) {
    if (worst[i]->share_measured >= 0.999) break;
    if (worst[i]->frames_measured == 0 || !std::isfinite(worst[i]->median_rms_px)) {
      // Never measured: there is no RMS to give (seen in fewer than two views throughout).
      std::snprintf(buf, sizeof(buf), "marker %s: never measured (seen in fewer than two views)\n",
                    worst[i]->marker.c_str());
    } else {
      std::snprintf(buf, sizeof(buf),
                    "marker %s: %.1f%% of frames measured, median RMS %.3f px\n",
                    worst[i]->marker.c_str(), 100.0 * worst[i]->share_measured,
                    worst[i]->median_rms_px);
    }
    out += buf;
  }
  return out;
}

}  // namespace mirrorcap
