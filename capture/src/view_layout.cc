#include "mirrorcap/capture/view_layout.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <set>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"

namespace mirrorcap {
using nlohmann::json;

int ViewLayout::ViewIndex(const std::string& name) const {
  for (size_t i = 0; i < views.size(); ++i)
    if (views[i].name == name) return static_cast<int>(i);
  return -1;
}

namespace {

double Cross(cv::Point2d o, cv::Point2d a, cv::Point2d b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

// Proper crossing of segments ab and cd (touching at shared endpoints does not count).
bool SegmentsCross(cv::Point2d a, cv::Point2d b, cv::Point2d c, cv::Point2d d) {
  const double d1 = Cross(c, d, a), d2 = Cross(c, d, b);
  const double d3 = Cross(a, b, c), d4 = Cross(a, b, d);
  return ((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0));
}

bool IsSimplePolygon(const std::vector<cv::Point2d>& poly) {
  const size_t n = poly.size();
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i + 1; j < n; ++j) {
      // Adjacent edges share a vertex; skip them.
      if (j == i + 1 || (i == 0 && j == n - 1)) continue;
      if (SegmentsCross(poly[i], poly[(i + 1) % n], poly[j], poly[(j + 1) % n])) return false;
    }
  }
  double area = 0;
  for (size_t i = 0; i < n; ++i) area += Cross({0, 0}, poly[i], poly[(i + 1) % n]);
  return std::abs(area) > 1.0;  // at least half a pixel of area
}

std::vector<cv::Point> RasterPolygon(const std::vector<cv::Point2d>& poly) {
  std::vector<cv::Point> pts;
  pts.reserve(poly.size());
  for (const auto& p : poly) pts.emplace_back(cvRound(p.x), cvRound(p.y));
  return pts;
}

}  // namespace

cv::Mat ViewMask(const ViewLayout& layout, int view) {
  cv::Mat mask = cv::Mat::zeros(layout.image_size, CV_8U);
  std::vector<std::vector<cv::Point>> polys{RasterPolygon(layout.views.at(view).polygon)};
  cv::fillPoly(mask, polys, cv::Scalar(255), cv::LINE_8);
  return mask;
}

bool ValidateLayout(const ViewLayout& layout, std::string* why) {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (layout.image_size.width <= 0 || layout.image_size.height <= 0)
    return fail("image_size must be positive");
  if (layout.image_size.width > kMaxImageSide || layout.image_size.height > kMaxImageSide ||
      static_cast<std::uint64_t>(layout.image_size.width) * layout.image_size.height >
          kMaxImagePixels)
    return fail("image_size " + std::to_string(layout.image_size.width) + "x" +
                std::to_string(layout.image_size.height) + " is larger than the limit of " +
                std::to_string(kMaxImagePixels) + " pixels or " + std::to_string(kMaxImageSide) +
                " per side");
  if (layout.views.empty()) return fail("at least one view is needed");
  if (layout.views.size() > kMaxLayoutViews)
    return fail(std::to_string(layout.views.size()) + " views, more than " +
                std::to_string(kMaxLayoutViews));
  std::set<std::string> names;
  for (size_t i = 0; i < layout.views.size(); ++i) {
    const ViewRegion& v = layout.views[i];
    std::string name_why;
    if (!IsSafeName(v.name, &name_why))
      return fail("views[" + std::to_string(i) + "]: field 'name' " + QuoteInput(v.name) + " " +
                  name_why);
    const std::string where = "view '" + v.name + "'";
    if (!names.insert(v.name).second) return fail("duplicate view name '" + v.name + "'");
    if (v.polygon.size() < 3) return fail(where + ": polygon needs at least 3 vertices");
    if (v.polygon.size() > kMaxPolygonVertices)
      return fail(where + ": polygon has " + std::to_string(v.polygon.size()) +
                  " vertices, more than " + std::to_string(kMaxPolygonVertices));
    for (const auto& p : v.polygon) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || p.x < -0.5 || p.y < -0.5 ||
          p.x > layout.image_size.width - 0.5 || p.y > layout.image_size.height - 0.5) {
        char xy[64];
        std::snprintf(xy, sizeof xy, "(%.6g, %.6g)", p.x, p.y);
        return fail(where + ": polygon vertex " + xy + " is outside the " +
                    std::to_string(layout.image_size.width) + "x" +
                    std::to_string(layout.image_size.height) + " image");
      }
    }
    if (!IsSimplePolygon(v.polygon))
      return fail(where + ": polygon is self-intersecting or has no area");
  }
  // Overlap: views may share a border line, not area. Compare rasterised interiors.
  if (layout.views.size() > 1) {
    cv::Mat count = cv::Mat::zeros(layout.image_size, CV_8U);
    for (size_t i = 0; i < layout.views.size(); ++i) {
      cv::Mat m = ViewMask(layout, static_cast<int>(i));
      cv::erode(m, m, cv::Mat());  // tolerate a shared edge
      cv::Mat both;
      cv::bitwise_and(count, m, both);
      if (cv::countNonZero(both) > 0) {
        for (size_t j = 0; j < i; ++j) {
          cv::Mat mj = ViewMask(layout, static_cast<int>(j));
          cv::erode(mj, mj, cv::Mat());
          cv::bitwise_and(mj, m, both);
          if (cv::countNonZero(both) > 0)
            return fail("views '" + layout.views[j].name + "' and '" + layout.views[i].name +
                        "' overlap");
        }
      }
      cv::bitwise_or(count, m, count);
    }
  }
  return true;
}

ViewLayout LayoutFromJson(const json& j, const std::string& ctx) {
  Require(j.is_object(), ctx, "top level must be an object");
  for (auto it = j.begin(); it != j.end(); ++it)
    Require(it.key() == "image_size" || it.key() == "views", ctx,
            "unknown field " + QuoteInput(it.key()));
  ViewLayout layout;
  Require(j.contains("image_size") && j["image_size"].is_array() && j["image_size"].size() == 2 &&
              j["image_size"][0].is_number_integer() && j["image_size"][1].is_number_integer(),
          ctx, "field 'image_size' must be [W, H] integers");
  layout.image_size = {j["image_size"][0].get<int>(), j["image_size"][1].get<int>()};
  Require(j.contains("views") && j["views"].is_array(), ctx, "field 'views' must be an array");
  Require(j["views"].size() <= kMaxLayoutViews, ctx,
          "field 'views' has " + std::to_string(j["views"].size()) + " views, more than " +
              std::to_string(kMaxLayoutViews));
  for (size_t i = 0; i < j["views"].size(); ++i) {
    const json& v = j["views"][i];
    const std::string vctx = ctx + ": views[" + std::to_string(i) + "]";
    Require(v.is_object(), vctx, "must be an object");
    for (auto it = v.begin(); it != v.end(); ++it)
      Require(it.key() == "name" || it.key() == "mirror" || it.key() == "polygon", vctx,
              "unknown field " + QuoteInput(it.key()));
    Require(v.contains("name") && v["name"].is_string(), vctx, "field 'name' must be a string");
    Require(v.contains("mirror") && v["mirror"].is_boolean(), vctx,
            "field 'mirror' must be true or false");
    Require(v.contains("polygon") && v["polygon"].is_array(), vctx,
            "field 'polygon' must be an array of [x, y]");
    Require(v["polygon"].size() <= kMaxPolygonVertices, vctx,
            "field 'polygon' has " + std::to_string(v["polygon"].size()) +
                " vertices, more than " + std::to_string(kMaxPolygonVertices));
    ViewRegion region;
    region.name = v["name"].get<std::string>();
    std::string name_why;
    Require(IsSafeName(region.name, &name_why), vctx,
            "field 'name' " + QuoteInput(region.name) + " " + name_why);
    region.mirror = v["mirror"].get<bool>();
    for (const json& p : v["polygon"]) {
      Require(p.is_array() && p.size() == 2 && p[0].is_number() && p[1].is_number(), vctx,
              "field 'polygon' must hold [x, y] number pairs");
      region.polygon.emplace_back(p[0].get<double>(), p[1].get<double>());
    }
    layout.views.push_back(std::move(region));
  }
  std::string why;
  Require(ValidateLayout(layout, &why), ctx, why);
  return layout;
}

ViewLayout LoadLayout(const std::filesystem::path& path) {
  return LayoutFromJson(ReadJsonFile(path), path.string());
}

json LayoutToJson(const ViewLayout& layout) {
  json views = json::array();
  for (const ViewRegion& v : layout.views) {
    json poly = json::array();
    for (const auto& p : v.polygon) poly.push_back({p.x, p.y});
    views.push_back({{"name", v.name}, {"mirror", v.mirror}, {"polygon", poly}});
  }
  return {{"image_size", {layout.image_size.width, layout.image_size.height}}, {"views", views}};
}

void SaveLayout(const std::filesystem::path& path, const ViewLayout& layout) {
  std::string why;
  Require(ValidateLayout(layout, &why), path.string(), why);
  WriteJsonAtomic(path, LayoutToJson(layout));
}

ViewLayout WholeImageLayout(cv::Size size) {
  ViewLayout layout;
  layout.image_size = size;
  const double w = size.width - 0.5, h = size.height - 0.5;
  layout.views.push_back({"front", false, {{-0.5, -0.5}, {w, -0.5}, {w, h}, {-0.5, h}}});
  return layout;
}

void CheckLayoutMatchesFrame(const ViewLayout& layout, cv::Size frame_size,
                             const std::string& source) {
  Require(layout.image_size == frame_size, source,
          "frame size " + std::to_string(frame_size.width) + "x" +
              std::to_string(frame_size.height) + " differs from the layout's image_size " +
              std::to_string(layout.image_size.width) + "x" +
              std::to_string(layout.image_size.height));
}

cv::Point2d ViewCrop::ToFull(cv::Point2d p) const {
  const double x = unmirrored ? (roi.width - 1) - p.x : p.x;
  return {roi.x + x, roi.y + p.y};
}

cv::Point2d ViewCrop::ToCrop(cv::Point2d p) const {
  const double x = p.x - roi.x;
  return {unmirrored ? (roi.width - 1) - x : x, p.y - roi.y};
}

ViewCrop ExtractView(const cv::Mat& frame, const ViewLayout& layout, int view, bool unmirror) {
  CheckLayoutMatchesFrame(layout, frame.size(), "frame");
  const ViewRegion& region = layout.views.at(view);
  std::vector<cv::Point> pts = RasterPolygon(region.polygon);
  cv::Rect roi = cv::boundingRect(pts) & cv::Rect(0, 0, frame.cols, frame.rows);
  cv::Mat full_mask = ViewMask(layout, view);
  ViewCrop crop;
  crop.view = view;
  crop.roi = roi;
  crop.unmirrored = unmirror && region.mirror;
  if (crop.unmirrored) {
    cv::flip(frame(roi), crop.image, 1);
    cv::flip(full_mask(roi), crop.mask, 1);
  } else {
    crop.image = frame(roi).clone();
    crop.mask = full_mask(roi).clone();
  }
  return crop;
}

}  // namespace mirrorcap
