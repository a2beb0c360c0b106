#include "mirrorcap/trajectories/trajectories.h"

#include <algorithm>
#include <cmath>

namespace mirrorcap {

const char* PointStatusName(PointStatus status) {
  switch (status) {
    case PointStatus::kMissing: return "missing";
    case PointStatus::kMeasured: return "measured";
    case PointStatus::kInterpolated: return "interpolated";
  }
  return "unknown";
}

const char* MissingReasonName(MissingReason reason) {
  switch (reason) {
    case MissingReason::kNone: return "none";
    case MissingReason::kNotSeen: return "not_seen";
    case MissingReason::kSingleView: return "single_view";
    case MissingReason::kInconsistent: return "inconsistent";
    case MissingReason::kPoorGeometry: return "poor_geometry";
    case MissingReason::kNoHeadFrame: return "no_head_frame";
  }
  return "unknown";
}

int Trajectories::MarkerIndex(const std::string& label) const {
  for (size_t i = 0; i < markers.size(); ++i)
    if (markers[i] == label) return static_cast<int>(i);
  return -1;
}

void Trajectories::Resize() {
  points.assign(static_cast<size_t>(std::max(frame_count, 0)) * markers.size(), Point3D());
}

std::vector<MarkerQuality> ComputeMarkerQuality(const Trajectories& t) {
  std::vector<MarkerQuality> out;
  for (int m = 0; m < t.marker_count(); ++m) {
    MarkerQuality q;
    q.marker = t.markers[m];
    q.frames = t.frame_count;
    std::vector<double> rms;
    for (int f = 0; f < t.frame_count; ++f) {
      const Point3D& p = t.at(f, m);
      if (p.status == PointStatus::kMeasured) {
        ++q.frames_measured;
        if (std::isfinite(p.rms_px)) rms.push_back(p.rms_px);
      } else if (p.status == PointStatus::kInterpolated) {
        ++q.frames_interpolated;
      }
      if (p.why_missing == MissingReason::kSingleView) ++q.frames_single_view;
      if (p.why_missing == MissingReason::kInconsistent) ++q.frames_inconsistent;
      for (int v = 0; v < kMaxTrajectoryViews; ++v) q.views_rejected += (p.views_rejected >> v) & 1;
    }
    q.share_measured = q.frames > 0 ? static_cast<double>(q.frames_measured) / q.frames : 0.0;
    if (!rms.empty()) {
      std::sort(rms.begin(), rms.end());
      q.median_rms_px = rms[rms.size() / 2];
      q.max_rms_px = rms.back();
    }
    out.push_back(q);
  }
  return out;
}

std::string ViewMaskToString(std::uint8_t mask, const std::vector<std::string>& views) {
  std::string s;
  for (size_t i = 0; i < views.size() && i < static_cast<size_t>(kMaxTrajectoryViews); ++i) {
    if (!((mask >> i) & 1)) continue;
    if (!s.empty()) s += '+';
    s += views[i];
  }
  return s;
}

}  // namespace mirrorcap
