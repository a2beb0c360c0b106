#pragma once
// The reconstruction job: 2D tracks + rig -> checked 3D trajectories, optionally smoothed,
// gap-filled and expressed in a head-fixed frame. An options struct and a runner, so the CLI
// (`mirrorcap reconstruct`, `mirrorcap process`) and the GUI call the same code.
// Thread-safety: Reconstruct is reentrant; the progress callback runs on the calling thread.

#include <functional>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/tracking/tracks.h"
#include "mirrorcap/trajectories/calibration_uncertainty.h"
#include "mirrorcap/trajectories/postprocess.h"
#include "mirrorcap/trajectories/triangulation.h"
#include "mirrorcap/trajectories/trajectories.h"

namespace mirrorcap {

struct ReconstructOptions {
  TriangulationOptions triangulation;
  double smooth_hz = 0;           // zero-phase low-pass cut-off, Hz; 0 = no smoothing
  int fill_gaps_max_frames = 0;   // fill inner gaps up to this many frames; 0 = never fill
  std::vector<std::string> head_markers;  // 3+ labels: head-fixed output; empty: camera frame
  int head_reference_frame = -1;  // frame fixing the head axes; -1: first with all markers
  double head_max_fit_rms_mm = 2.0;  // frames whose head fit is worse become missing, mm
  bool Check(std::string* why) const;
};

struct ReconstructInput {
  Rig rig;
  cv::Size input_size;               // frame size of the take; must equal rig.image_size
  std::vector<Observation> observations;  // e.g. Tracks2D::All()
  std::vector<std::string> markers;  // output order; empty: the labels in `observations`
  int frame_count = 0;               // frames of the take; <= 0: from the observations
  double rate_hz = 0;                // frames per second of the take
  std::string context = "session";   // names the input in error messages
};

enum class ReconstructTermination {
  kSuccess,        // at least one point measured
  kNoValidPoints,  // markers were seen in two views, but no views agreed anywhere
};

struct ReconstructResult {
  ReconstructTermination termination = ReconstructTermination::kNoValidPoints;
  std::string message;  // one line: why it ended
  Trajectories trajectories;
  std::vector<MarkerQuality> quality;
  TriangulationSummary triangulation;
  SmoothingSummary smoothing;
  GapFillSummary gaps;
  HeadFrameSummary head;
  // What the rig's own uncertainty does to the measured points (camera frame; from the rig's
  // stddev; not available without it).
  CalibrationUncertainty calibration;
  bool IsUsable() const { return termination == ReconstructTermination::kSuccess; }
};

// Runs triangulation, then (as asked) smoothing, gap filling and the head frame, in that
// order. Throws InputError for bad input: options that fail Check, a rig whose image size
// differs from the input's, a rig with too many views, no marker seen in two views in any
// frame. `progress(done, total)` reports triangulated frames.
ReconstructResult Reconstruct(const ReconstructInput& input, const ReconstructOptions& options,
                              const std::function<void(int, int)>& progress = {});

// A few lines for a terminal: counts, shares, RMS, the worst markers.
std::string DescribeReconstruction(const ReconstructResult& result);

}  // namespace mirrorcap
