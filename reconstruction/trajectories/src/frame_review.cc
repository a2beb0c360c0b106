#include "mirrorcap/trajectories/frame_review.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <utility>

#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/trajectories/triangulation.h"

namespace mirrorcap {

std::vector<MarkerResidual> FrameResiduals(const Rig& rig, const std::vector<Observation>& frame_rows,
                                           const std::vector<std::string>& markers) {
  std::map<std::string, std::vector<ViewObservation>> by_marker;
  for (const Observation& o : frame_rows) {
    if (!HasPosition(o.status)) continue;
    const int v = rig.ViewIndex(o.view);
    if (v < 0 || v >= kMaxTrajectoryViews) continue;
    by_marker[o.marker].push_back({v, Eigen::Vector2d(o.u_px, o.v_px)});
  }
  TriangulationOptions options;
  options.reject_outlier_views = false;  // show the disagreement, do not hide it
  options.max_residual_px = std::numeric_limits<double>::infinity();
  options.min_ray_angle_deg = 0;
  options.use_interpolated_2d = true;
  options.use_jumped_2d = true;
  std::vector<MarkerResidual> out;
  out.reserve(markers.size());
  for (const std::string& m : markers) {
    MarkerResidual r;
    r.marker = m;
    const auto it = by_marker.find(m);
    if (it != by_marker.end()) {
      r.views = int(it->second.size());
      if (r.views >= 2) {
        const Point3D p = TriangulatePoint(rig, it->second, options);
        if (p.valid())
          for (float e : p.residual_px)
            if (std::isfinite(e))
              r.worst_px = std::isnan(r.worst_px) ? double(e) : std::max(r.worst_px, double(e));
      }
    }
    out.push_back(std::move(r));
  }
  return out;
}

double WorstResidualPx(const std::vector<MarkerResidual>& residuals) {
  double worst = MarkerResidual::kNaN;
  for (const MarkerResidual& r : residuals)
    if (std::isfinite(r.worst_px)) worst = std::isnan(worst) ? r.worst_px : std::max(worst, r.worst_px);
  return worst;
}

namespace {
// Twice the signed area of (a, b, c), and |sin| of the triangle's smallest angle.
double Cross(cv::Point2d a, cv::Point2d b, cv::Point2d c) {
  return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}
double MinSine(cv::Point2d a, cv::Point2d b, cv::Point2d c) {
  const double ab = std::hypot(b.x - a.x, b.y - a.y), bc = std::hypot(c.x - b.x, c.y - b.y),
               ca = std::hypot(a.x - c.x, a.y - c.y);
  const double area2 = std::abs(Cross(a, b, c));
  // sin(angle at a) = area2 / (ab * ca), and so on; the smallest angle faces the shortest side.
  const double longest_pair = std::max({ab * ca, ab * bc, bc * ca});
  return longest_pair > 0 ? area2 / longest_pair : 0.0;
}
}  // namespace

std::vector<WindingSuspect> WindingSuspects(const std::vector<LabeledPoint>& front,
                                            const std::vector<LabeledPoint>& mirror,
                                            const WindingCheckOptions& options) {
  std::map<std::string, cv::Point2d> in_mirror;
  for (const LabeledPoint& p : mirror) in_mirror[p.marker] = p.px;
  std::vector<const LabeledPoint*> both;
  for (const LabeledPoint& p : front)
    if (in_mirror.count(p.marker)) both.push_back(&p);
  const int n = int(both.size());
  std::vector<int> kept(n, 0), triples(n, 0);
  std::set<std::array<int, 3>> seen;  // each triple counted once
  for (int i = 0; i < n; ++i) {
    std::vector<std::pair<double, int>> near;
    for (int j = 0; j < n; ++j)
      if (j != i)
        near.emplace_back(std::hypot(both[j]->px.x - both[i]->px.x, both[j]->px.y - both[i]->px.y), j);
    const int k = std::min<int>(options.neighbours, int(near.size()));
    std::partial_sort(near.begin(), near.begin() + k, near.end());
    for (int a = 0; a < k; ++a)
      for (int b = a + 1; b < k; ++b) {
        std::array<int, 3> t = {i, near[a].second, near[b].second};
        std::sort(t.begin(), t.end());
        if (!seen.insert(t).second) continue;
        const cv::Point2d f0 = both[t[0]]->px, f1 = both[t[1]]->px, f2 = both[t[2]]->px;
        const cv::Point2d m0 = in_mirror[both[t[0]]->marker], m1 = in_mirror[both[t[1]]->marker],
                          m2 = in_mirror[both[t[2]]->marker];
        if (MinSine(f0, f1, f2) < options.min_sine || MinSine(m0, m1, m2) < options.min_sine)
          continue;
        const bool same = (Cross(f0, f1, f2) > 0) == (Cross(m0, m1, m2) > 0);
        for (int v : t) {
          ++triples[v];
          if (same) ++kept[v];
        }
      }
  }
  std::vector<WindingSuspect> out;
  for (int i = 0; i < n; ++i)
    if (kept[i] >= options.min_kept && kept[i] >= options.suspect_share * triples[i])
      out.push_back({both[i]->marker, kept[i], triples[i]});
  std::sort(out.begin(), out.end(),
            [](const WindingSuspect& a, const WindingSuspect& b) { return a.marker < b.marker; });
  return out;
}

std::vector<std::vector<WindingSuspect>> FrameWindingSuspects(
    const std::vector<Observation>& frame_rows, const std::string& front_view,
    const std::vector<std::string>& mirror_views, const WindingCheckOptions& options) {
  std::map<std::string, std::vector<LabeledPoint>> by_view;
  for (const Observation& o : frame_rows)
    if (HasPosition(o.status)) by_view[o.view].push_back({o.marker, {o.u_px, o.v_px}});
  std::vector<std::vector<WindingSuspect>> out;
  for (const std::string& m : mirror_views)
    out.push_back(WindingSuspects(by_view[front_view], by_view[m], options));
  return out;
}

std::vector<std::vector<WindingSuspect>> LayoutWindingSuspects(
    const std::vector<Observation>& frame_rows, const ViewLayout& layout,
    const WindingCheckOptions& options) {
  std::vector<std::vector<WindingSuspect>> out(layout.views.size());
  int front = -1;
  std::vector<std::string> mirrors;
  std::vector<size_t> mirror_index;
  for (size_t v = 0; v < layout.views.size(); ++v) {
    if (!layout.views[v].mirror && front < 0) front = int(v);
    if (layout.views[v].mirror) mirrors.push_back(layout.views[v].name), mirror_index.push_back(v);
  }
  if (front < 0 || mirrors.empty()) return out;
  auto found = FrameWindingSuspects(frame_rows, layout.views[front].name, mirrors, options);
  for (size_t i = 0; i < found.size(); ++i) out[mirror_index[i]] = std::move(found[i]);
  return out;
}

}  // namespace mirrorcap
