#pragma once
// Finding a calibration target in one view of a frame.
//
// Mirror views are flipped before detection (detectors expect a non-mirrored board) and the
// corners are mapped back to full-image pixels. Chessboard corner ids come out in the
// detector's order, which is only defined up to the board's grid symmetries
// (TargetSpec::GridSymmetries); ChArUco ids are the board's true ids. A board that is cut off
// by the view's polygon is not reported (ChArUco partial boards are). Thread-safety:
// reentrant.

#include <optional>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "mirrorcap/calib/target.h"

namespace mirrorcap {

struct ViewLayout;

struct TargetDetection {
  int view = -1;
  std::vector<int> ids;            // corner ids (see header comment)
  std::vector<cv::Point2d> px;     // full-image pixels, sub-pixel refined
  bool ids_are_exact = false;      // true for ChArUco
};

// Detects `target` in view `view` of `frame`; nullopt if not found (or cut off).
std::optional<TargetDetection> DetectTargetInView(const cv::Mat& frame, const ViewLayout& layout,
                                                  int view, const TargetSpec& target);

}  // namespace mirrorcap
