#include "mirrorcap/calib/target_detection.h"

#include <algorithm>
#include <cmath>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/calib/aruco_dictionary.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"

namespace mirrorcap {
namespace {

// Grey crop with everything outside the view's polygon set to mid-grey, so a board seen in
// another view (inside this view's bounding box) cannot be detected here.
cv::Mat MaskedGrey(const ViewCrop& crop) {
  cv::Mat grey;
  if (crop.image.channels() == 3) cv::cvtColor(crop.image, grey, cv::COLOR_BGR2GRAY);
  else grey = crop.image.clone();
  if (grey.depth() == CV_16U) grey.convertTo(grey, CV_8U, 1.0 / 257);
  grey.setTo(cv::Scalar(128), crop.mask == 0);
  return grey;
}

bool AllInsideMask(const std::vector<cv::Point2f>& pts, const cv::Mat& mask, int margin) {
  cv::Mat inner;
  cv::erode(mask, inner, cv::getStructuringElement(cv::MORPH_RECT, {2 * margin + 1, 2 * margin + 1}));
  for (const auto& p : pts) {
    const int x = cvRound(p.x), y = cvRound(p.y);
    if (x < 0 || y < 0 || x >= inner.cols || y >= inner.rows || inner.at<uchar>(y, x) == 0)
      return false;
  }
  return true;
}

// Refinement window per corner, from the board's own squares around it. cv::cornerSubPix
// takes every gradient in its window to lie on a line through the corner, so the window must
// stay off every edge that does not: the far sides of the four squares around the corner and,
// beyond the outermost corners, the outer squares' outer edge. A square window of half size h
// reaches h·(|nx|+|ny|) towards a line of normal n. Printed boards often cut the outer squares
// short (OpenCV's sample photos: about half a square), so beyond the rim the edge is taken at
// kRimSquareFraction of a square. The window keeps to kWindowFraction of that clearance, the
// rest being room for blur and for a first guess a pixel or two off (on OpenCV's photos the
// corners break away at about 0.85). The former single window per board, from its smallest
// spacing, was too large at the rim of sheared or foreshortened boards (corners pulled 2-10 px
// by the board's edge) and smaller than it could be elsewhere.
constexpr double kWindowFraction = 0.6;
constexpr double kRimSquareFraction = 0.6;
constexpr int kMinHalfWindow = 2, kMaxHalfWindow = 15;

std::vector<int> SubPixHalfWindows(const std::vector<cv::Point2f>& corners, int cols, int rows) {
  // Grid point (r, k); one step beyond the rim is extrapolated from the inward neighbour.
  auto at = [&](int r, int k) {
    const int rc = std::clamp(r, 0, rows - 1), kc = std::clamp(k, 0, cols - 1);
    cv::Point2d p = corners[rc * cols + kc];
    if (r != rc) p += kRimSquareFraction * (p - cv::Point2d(corners[(rc + (r < rc ? 1 : -1)) * cols + kc]));
    if (k != kc) p += kRimSquareFraction * (p - cv::Point2d(corners[rc * cols + kc + (k < kc ? 1 : -1)]));
    return p;
  };
  std::vector<int> half(corners.size());
  for (int r = 0; r < rows; ++r) {
    for (int k = 0; k < cols; ++k) {
      const cv::Point2d p = corners[r * cols + k];
      double clearance_px = 1e9;
      for (int dr : {-1, 1}) {
        for (int dk : {-1, 1}) {
          const cv::Point2d u = at(r, k + dk) - p, v = at(r + dr, k) - p;
          const double area = std::abs(u.x * v.y - u.y * v.x);
          for (const cv::Point2d& side : {u, v}) {
            const double len = std::hypot(side.x, side.y);
            if (len < 1e-6) continue;
            // The far side parallel to `side` lies area/len away; the window's reach toward it.
            const double reach = (std::abs(side.x) + std::abs(side.y)) / len;
            clearance_px = std::min(clearance_px, area / len / reach);
          }
        }
      }
      half[r * cols + k] = std::clamp(static_cast<int>(kWindowFraction * clearance_px), kMinHalfWindow, kMaxHalfWindow);
    }
  }
  return half;
}

std::optional<TargetDetection> DetectChessboard(const ViewCrop& crop, const cv::Mat& grey,
                                                const TargetSpec& target) {
  const cv::Size pattern(target.CornersPerRow(), target.CornersPerColumn());
  std::vector<cv::Point2f> corners;
  const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK;
  // The classic detector is the more accurate after refinement; the sector-based one finds
  // strongly foreshortened boards (grazing mirror views) that the classic one misses.
  if (!cv::findChessboardCorners(grey, pattern, corners, flags) &&
      !cv::findChessboardCornersSB(grey, pattern, corners,
                                   cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE)) {
    return std::nullopt;
  }
  if (!AllInsideMask(corners, crop.mask, 3)) return std::nullopt;
  const std::vector<int> half = SubPixHalfWindows(corners, pattern.width, pattern.height);
  // One call per window size (cornerSubPix takes one window for all its points).
  for (int h = kMinHalfWindow; h <= kMaxHalfWindow; ++h) {
    std::vector<cv::Point2f> group;
    for (size_t i = 0; i < corners.size(); ++i)
      if (half[i] == h) group.push_back(corners[i]);
    if (group.empty()) continue;
    cv::cornerSubPix(grey, group, {h, h}, {-1, -1},
                     cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 1e-4));
    for (size_t i = 0, g = 0; i < corners.size(); ++i)
      if (half[i] == h) corners[i] = group[g++];
  }
  TargetDetection det;
  det.view = crop.view;
  for (size_t i = 0; i < corners.size(); ++i) {
    det.ids.push_back(static_cast<int>(i));
    det.px.push_back(crop.ToFull({corners[i].x, corners[i].y}));
  }
  return det;
}

cv::Ptr<cv::aruco::Dictionary> DictionaryByName(const std::string& name) {
  const int id = ArucoDictionaryId(name);
  if (id < 0) throw InputError("--target: unknown ArUco dictionary " + QuoteInput(name) + " (e.g. DICT_5X5_100)");
  return cv::aruco::getPredefinedDictionary(static_cast<cv::aruco::PREDEFINED_DICTIONARY_NAME>(id));
}

std::optional<TargetDetection> DetectCharuco(const ViewCrop& crop, const cv::Mat& grey,
                                             const TargetSpec& target) {
  auto dictionary = DictionaryByName(target.dictionary);
  auto board = cv::aruco::CharucoBoard::create(target.cols, target.rows,
                                               static_cast<float>(target.square_mm),
                                               static_cast<float>(target.marker_mm), dictionary);
  std::vector<int> marker_ids;
  std::vector<std::vector<cv::Point2f>> marker_corners, rejected;
  auto params = cv::aruco::DetectorParameters::create();
  cv::aruco::detectMarkers(grey, dictionary, marker_corners, marker_ids, params, rejected);
  if (marker_ids.size() < 2) return std::nullopt;
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
  cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, grey, board, corners, ids);
  if (ids.size() < 6) return std::nullopt;
  // interpolateCornersCharuco starts from the marker outlines, which sit about half a pixel
  // off on a real edge; refine on the chessboard corners themselves, with a window small
  // enough to stay off the neighbouring markers.
  double spacing = 1e9;
  for (size_t i = 0; i < corners.size(); ++i)
    for (size_t j = i + 1; j < corners.size(); ++j)
      if (std::abs(ids[i] - ids[j]) == 1) spacing = std::min(spacing, cv::norm(corners[i] - corners[j]));
  if (spacing < 1e9) {
    const int half = std::clamp(static_cast<int>(spacing * 0.15), 2, 8);
    cv::cornerSubPix(grey, corners, {half, half}, {-1, -1},
                     cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 1e-4));
  }
  TargetDetection det;
  det.view = crop.view;
  det.ids_are_exact = true;
  cv::Mat inner;
  cv::erode(crop.mask, inner, cv::getStructuringElement(cv::MORPH_RECT, {7, 7}));
  for (size_t i = 0; i < ids.size(); ++i) {
    const int x = cvRound(corners[i].x), y = cvRound(corners[i].y);
    if (x < 0 || y < 0 || x >= inner.cols || y >= inner.rows || !inner.at<uchar>(y, x)) continue;
    det.ids.push_back(ids[i]);
    det.px.push_back(crop.ToFull({corners[i].x, corners[i].y}));
  }
  if (det.ids.size() < 6) return std::nullopt;
  return det;
}

}  // namespace

std::optional<TargetDetection> DetectTargetInView(const cv::Mat& frame, const ViewLayout& layout,
                                                  int view, const TargetSpec& target) {
  ViewCrop crop = ExtractView(frame, layout, view, /*unmirror=*/true);
  cv::Mat grey = MaskedGrey(crop);
  return target.kind == TargetSpec::Kind::kChessboard ? DetectChessboard(crop, grey, target)
                                                      : DetectCharuco(crop, grey, target);
}

}  // namespace mirrorcap
