// The --plot picture: per view, a scatter of residual vectors (observed - projected) and a bar
// per frame with its RMS. Drawn with OpenCV; no plotting library is packaged for C++ here.

#include <algorithm>
#include <cmath>
#include <map>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/calib/calibration.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap {

void PlotResiduals(const CalibrationResult& result, const std::string& path) {
  const int num_views = static_cast<int>(result.rig.views.size());
  const int panel_w = 420, scatter_h = 420, bars_h = 180, margin = 40;
  cv::Mat img(scatter_h + bars_h + 3 * margin, num_views * panel_w, CV_8UC3, cv::Scalar(255, 255, 255));
  double max_abs = 0.5;
  int max_frame = 0;
  for (const auto& r : result.residuals) {
    max_abs = std::max({max_abs, std::abs(r.du_px), std::abs(r.dv_px)});
    max_frame = std::max(max_frame, r.frame);
  }
  max_abs = std::ceil(max_abs * 4) / 4;  // axis limit, px
  const cv::Scalar kAxis(80, 80, 80), kDot(200, 90, 20), kBar(40, 120, 220), kText(0, 0, 0);
  for (int v = 0; v < num_views; ++v) {
    const std::string& name = result.rig.views[v].name;
    const int x0 = v * panel_w;
    const cv::Rect scatter(x0 + margin, margin, panel_w - 2 * margin, scatter_h - margin);
    cv::rectangle(img, scatter, kAxis, 1);
    const cv::Point centre(scatter.x + scatter.width / 2, scatter.y + scatter.height / 2);
    cv::line(img, {scatter.x, centre.y}, {scatter.x + scatter.width, centre.y}, {200, 200, 200});
    cv::line(img, {centre.x, scatter.y}, {centre.x, scatter.y + scatter.height}, {200, 200, 200});
    const double scale = (scatter.width / 2.0) / max_abs;
    std::map<int, std::pair<double, int>> per_frame;
    for (const auto& r : result.residuals) {
      if (r.view != v) continue;
      cv::circle(img, {cvRound(centre.x + r.du_px * scale), cvRound(centre.y + r.dv_px * scale)}, 1, kDot, -1, cv::LINE_AA);
      auto& acc = per_frame[r.frame];
      acc.first += r.du_px * r.du_px + r.dv_px * r.dv_px;
      acc.second += 1;
    }
    char label[160];
    const auto rms_it = result.rms_px.find(name);
    std::snprintf(label, sizeof label, "%s: RMS %.3f px (axes +-%.2f px)", name.c_str(),
                  rms_it != result.rms_px.end() ? rms_it->second : NAN, max_abs);
    cv::putText(img, label, {x0 + margin, margin - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.5, kText, 1, cv::LINE_AA);
    // Per-frame RMS bars.
    const cv::Rect bars(x0 + margin, scatter_h + 2 * margin, panel_w - 2 * margin, bars_h);
    cv::rectangle(img, bars, kAxis, 1);
    double max_rms = 0.1;
    for (const auto& [f, acc] : per_frame) max_rms = std::max(max_rms, std::sqrt(acc.first / acc.second));
    const double bar_w = bars.width / double(max_frame + 1);
    for (const auto& [f, acc] : per_frame) {
      const double rms = std::sqrt(acc.first / acc.second);
      const int h = cvRound(rms / max_rms * (bars.height - 4));
      cv::rectangle(img, cv::Rect(cvRound(bars.x + f * bar_w), bars.y + bars.height - h,
                                  std::max(1, cvRound(bar_w) - 1), h), kBar, -1);
    }
    std::snprintf(label, sizeof label, "RMS per frame (0..%d), max %.3f px", max_frame, max_rms);
    cv::putText(img, label, {bars.x, bars.y - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.45, kText, 1, cv::LINE_AA);
  }
  WriteFileAtomicWith(path, [&](const std::filesystem::path& tmp) {
    if (!cv::imwrite(tmp.string(), img)) throw InputError(path + ": cannot write the plot");
  });
}

}  // namespace mirrorcap
