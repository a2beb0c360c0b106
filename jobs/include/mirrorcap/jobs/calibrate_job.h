#pragma once
// Calibration of the camera and the mirror planes from board frames (`mirrorcap calibrate`;
// docs/calibration.md).

#include <filesystem>
#include <string>
#include <vector>

#include "mirrorcap/calib/calibration.h"
#include "mirrorcap/jobs/job.h"

namespace mirrorcap {

struct CalibrateJobOptions {
  std::filesystem::path input;       // image folder or video of the board
  std::filesystem::path layout;      // layout.json; empty: intrinsics only (one whole view)
  std::string target = "chessboard:9x6:20";  // target spec (calib/target.h)
  std::filesystem::path out;         // rig.json to write
  std::filesystem::path intrinsics;  // camera model to start from (rig.json or camera json)
  bool fix_intrinsics = false;       // keep `intrinsics` fixed
  bool fix_distortion = false;       // keep the distortion terms fixed
  bool fix_k3 = false;               // keep k3 fixed
  std::filesystem::path plot;        // residual plot PNG; empty: none
  // Frames (0-based indices of the input) left out by the operator: their boards are
  // detected (and reported) but take no part in the calibration.
  std::vector<int> exclude_frames;
  bool Check(std::string* why) const;
};

struct CalibrateJobSummary : JobResult {
  CalibrationResult result;
  int frames_read = 0;
  // Every frame's board detections, the excluded frames' included (for drawing the corners).
  std::vector<FrameDetections> detections;
};

// Stages: the detection and calibration stages CalibrateRig reports ("detect", ...), then
// "write". rig.json (and the plot) are written only once everything succeeded: a failing
// plot leaves no rig.json.
CalibrateJobSummary RunCalibrateJob(const CalibrateJobOptions& options, JobContext& context);

}  // namespace mirrorcap
