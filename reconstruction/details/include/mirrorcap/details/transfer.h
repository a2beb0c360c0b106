#pragma once
// Detail transfer (Tu et al. section 5.2.2, the 2D synthesis): a captured performance's ratio
// images applied to another face image B. The correspondence table T (B's pixels -> the
// neutral frame's pixels) is built once with the RBF warp through B's feature points and the
// neutral frame's markers of the same labels; then B'_i(u, v) = R_i(T(u, v)) * B(u, v).
// Thread-safety: value types and reentrant functions.

#include <filesystem>
#include <string>

#include <opencv2/core/mat.hpp>

#include "mirrorcap/details/ratio.h"
#include "mirrorcap/details/rbf_warp.h"

namespace mirrorcap {

struct TransferTable {
  cv::Mat map;        // CV_32FC2 over B: B pixel -> neutral-frame pixel (for cv::remap)
  int points_used = 0;
  std::vector<std::string> labels;  // the labels both sides share
};

// Builds T with the RBF warp through the labels present in both sets (>= 3). Throws
// InputError naming `context` when too few labels match or the system is refused.
TransferTable BuildTransferTable(cv::Size target_size, const MarkerSet& target_points,
                                 const MarkerSet& neutral_markers, const RbfOptions& options,
                                 const std::string& context);

// B' = R(T) * B per channel (ratio CV_32FC3 or CV_32F, sampled bilinearly, 1 outside the
// ratio image); `target` CV_8UC3 or CV_16UC3, the result has its type (saturated).
cv::Mat ApplyTransfer(const cv::Mat& target, const cv::Mat& ratio, const TransferTable& table);

// Target feature points: {"points": {"<label>": [u_px, v_px], ...}} (docs/details.md). Throws
// InputError naming the file and the field.
MarkerSet LoadTargetPoints(const std::filesystem::path& path);

}  // namespace mirrorcap
