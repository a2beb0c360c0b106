#pragma once
// The view layout: which pixels of a frame belong to the front view and to each mirror view.
//
// layout.json (a contract, docs/formats.md):
//   {"image_size":[W,H],"views":[{"name":"front","mirror":false,"polygon":[[x,y],...]},...]}
// Polygons are in full-image pixels; a view's pixels are those inside its polygon. A mirror
// view shows a reflection. One view (front only) is valid: the paper's 2D case.
// Thread-safety: value types and free functions, reentrant.

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

namespace mirrorcap {

struct ViewRegion {
  std::string name;
  bool mirror = false;
  std::vector<cv::Point2d> polygon;  // full-image px, at least 3 vertices
};

struct ViewLayout {
  cv::Size image_size;
  std::vector<ViewRegion> views;

  int ViewIndex(const std::string& name) const;  // -1 if absent
};

// Bounds on a layout (docs/layout.md): views per layout and vertices per polygon.
inline constexpr size_t kMaxLayoutViews = 16;
inline constexpr size_t kMaxPolygonVertices = 4096;

// Checks a layout: positive size within the image limits (common/input_limits.h), 1 to
// kMaxLayoutViews views, unique safe names (IsSafeName: [A-Za-z0-9_.-], at most 64, no leading
// '.'; output file names are made from them), polygons of 3 to kMaxPolygonVertices vertices
// inside the image, simple (not self-intersecting) and not overlapping each other. Returns
// false and sets *why to a one-line reason.
bool ValidateLayout(const ViewLayout& layout, std::string* why);

// Parses and validates; throws InputError naming `context` (usually the file) and the field.
ViewLayout LayoutFromJson(const nlohmann::json& json, const std::string& context);
ViewLayout LoadLayout(const std::filesystem::path& path);
nlohmann::json LayoutToJson(const ViewLayout& layout);
void SaveLayout(const std::filesystem::path& path, const ViewLayout& layout);  // atomic

// A layout with a single front view covering the whole image (intrinsics-only, 2D case).
ViewLayout WholeImageLayout(cv::Size image_size);

// Throws InputError if a frame of `frame_size` (from `source`) does not match the layout.
void CheckLayoutMatchesFrame(const ViewLayout& layout, cv::Size frame_size,
                             const std::string& source);

// One view cut out of a frame. `image` and `mask` cover `roi` (the polygon's bounding box);
// `mask` is 255 inside the polygon. If `unmirrored`, both are flipped left-right so that a
// mirror view reads like an ordinary camera image (text reads forwards, boards keep their
// handedness). Use ToFull/ToCrop to move coordinates between the crop and the full image.
struct ViewCrop {
  int view = -1;
  cv::Rect roi;
  bool unmirrored = false;
  cv::Mat image;
  cv::Mat mask;  // CV_8U

  cv::Point2d ToFull(cv::Point2d crop_px) const;
  cv::Point2d ToCrop(cv::Point2d full_px) const;
};

// Full-image mask (CV_8U, 255 inside) of one view's polygon.
cv::Mat ViewMask(const ViewLayout& layout, int view);

// Cuts view `view` out of `frame`; flips mirror views if `unmirror` is set. Pixels outside
// the polygon are kept in `image` (masked by `mask`) so filters near the border behave.
ViewCrop ExtractView(const cv::Mat& frame, const ViewLayout& layout, int view, bool unmirror);

}  // namespace mirrorcap
