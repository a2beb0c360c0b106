#pragma once
// Mirror-rig calibration: boards waved in front of the rig become one camera model and one
// plane per mirror, adjusted jointly over every frame and view.
//
// Steps: detect the target in every view of every frame (mirror views flipped first); initial
// intrinsics from the front views (cv::calibrateCamera) unless given; each mirror plane from
// pairs of poses of the same board seen directly and mirrored, robustly over frames, with
// chessboard corner identities in mirror views chosen by geometry; joint Ceres adjustment
// with a robust loss; frames whose RMS stands out are dropped and the adjustment repeated.
// Intrinsics-only mode is the same with a single whole-image view.
// Thread-safety: reentrant (one call per thread).

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/calib/target.h"
#include "mirrorcap/calib/target_detection.h"
#include "mirrorcap/capture/view_layout.h"

namespace mirrorcap {

class FrameSource;

struct CalibrationOptions {
  TargetSpec target;
  std::optional<CameraIntrinsics> known_intrinsics;  // starting (or fixed) camera model
  // The image size known_intrinsics were calibrated at (IntrinsicsFile::image_size), if known:
  // CalibrateRig refuses intrinsics of another size than the layout's.
  std::optional<cv::Size> known_intrinsics_image_size;
  bool fix_intrinsics = false;   // keep known_intrinsics exactly (needs known_intrinsics)
  bool fix_distortion = false;   // keep distortion at known_intrinsics' values (or zero)
  bool fix_k3 = false;           // keep k3 at its start value (0 without known_intrinsics)
  double huber_px = 1.0;         // robust loss scale, px
  double outlier_factor = 4.0;   // drop frames with RMS above factor x median frame RMS...
  double outlier_min_rms_px = 1.0;  // ...and above this absolute floor, px
  int min_front_frames = 4;      // frames with the board in the front view, at least
  double min_tilt_spread_deg = 5.0;  // boards must differ in orientation at least this much
  int num_threads = 2;           // detection threads

  bool Check(std::string* why) const;
};

// One frame's detections, by view index (absent = not seen).
struct FrameDetections {
  int frame = 0;
  std::map<int, TargetDetection> views;
};

struct FrameReport {
  int frame = 0;
  std::map<std::string, double> rms_px;  // per view where the board was used
  bool dropped = false;
  std::string why_dropped;
};

struct CalibrationResult {
  Rig rig;
  std::map<std::string, double> rms_px;  // per view name, and "all"
  int frames_used = 0;
  std::vector<FrameReport> frames;       // every frame with a detection
  std::vector<int> frames_without_board; // frames where no view saw the board
  std::map<std::string, int> frames_seen;  // per view name: frames used in the adjustment
  // 1-sigma deviations: fx, fy, cx, cy, k1..k3 (px / unitless) and per mirror normal_deg, d_mm.
  std::map<std::string, double> stddev;
  std::string termination;  // the solver's message
  // For plots: per used observation, the view, frame and residual (observed - projected).
  struct Residual { int frame; int view; double du_px, dv_px; };
  std::vector<Residual> residuals;
  // For drawing the rig: the board's pose in each frame of the final adjustment (board to
  // real camera, mm; the corners are the target's CornerPosition).
  struct BoardPose { int frame; Eigen::Matrix3d R; Eigen::Vector3d t_mm; };
  std::vector<BoardPose> board_poses;

  // rig.json contents (the contract fields plus rms_px, frames_used, stddev, and extras).
  nlohmann::json ToJson() const;
};

using CalibrationProgress = std::function<void(const std::string& stage, int done, int total)>;

// Detects the target in every frame of `source` (views from `layout`).
std::vector<FrameDetections> DetectTargets(FrameSource& source, const ViewLayout& layout,
                                           const TargetSpec& target, int num_threads,
                                           const CalibrationProgress& progress = {});

// Calibrates from detections. Throws InputError for unusable input (no board in a view, too
// few frames, degenerate poses, known intrinsics of another image size, a view left with no
// frame in the final adjustment), naming the views and frames.
CalibrationResult CalibrateRig(const std::vector<FrameDetections>& detections,
                               const ViewLayout& layout, const CalibrationOptions& options,
                               const CalibrationProgress& progress = {});

// Writes a picture of the reprojection residuals per view and frame.
void PlotResiduals(const CalibrationResult& result, const std::string& path);

}  // namespace mirrorcap
