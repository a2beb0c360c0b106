#include "mirrorcap/details/transfer.h"

#include <cmath>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap {

TransferTable BuildTransferTable(cv::Size target_size, const MarkerSet& target_points,
                                 const MarkerSet& neutral_markers, const RbfOptions& options,
                                 const std::string& context) {
  Require(target_size.width > 0 && target_size.height > 0, context, "empty target image");
  TransferTable t;
  std::vector<cv::Point2d> from, to;
  for (const auto& [label, p] : target_points) {
    auto it = neutral_markers.find(label);
    if (it == neutral_markers.end()) continue;
    t.labels.push_back(label);
    from.push_back(p);
    to.push_back(it->second);
  }
  Require(from.size() >= 3, context,
          std::to_string(from.size()) + " target points match the session's marker labels; need >= 3");
  const RbfWarp2D warp = FitRbfWarp(from, to, options, context, &t.labels);
  t.map = warp.EvalMap(target_size);
  t.points_used = static_cast<int>(from.size());
  return t;
}

cv::Mat ApplyTransfer(const cv::Mat& target, const cv::Mat& ratio, const TransferTable& table) {
  Require(target.size() == table.map.size(), "transfer", "target image and table sizes differ");
  cv::Mat r;
  cv::remap(ratio, r, table.map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar::all(1.0));
  if (r.channels() == 1 && target.channels() == 3) cv::cvtColor(r, r, cv::COLOR_GRAY2BGR);
  cv::Mat b, out;
  target.convertTo(b, CV_32F);
  cv::multiply(b, r, b);
  b.convertTo(out, target.type());
  return out;
}

MarkerSet LoadTargetPoints(const std::filesystem::path& path) {
  const nlohmann::json j = ReadJsonFile(path);
  const std::string ctx = path.string();
  Require(j.is_object() && j.contains("points") && j["points"].is_object(), ctx,
          "expected an object with a \"points\" object ({\"points\": {\"M00\": [u, v], ...}})");
  MarkerSet points;
  for (const auto& [label, v] : j["points"].items()) {
    Require(v.is_array() && v.size() == 2 && v[0].is_number() && v[1].is_number(), ctx,
            "points." + label + ": expected [u_px, v_px]");
    const double u = v[0].get<double>(), w = v[1].get<double>();
    Require(std::isfinite(u) && std::isfinite(w), ctx, "points." + label + ": not finite");
    points[label] = {u, w};
  }
  Require(points.size() >= 3, ctx, "needs at least 3 points, has " + std::to_string(points.size()));
  return points;
}

}  // namespace mirrorcap
