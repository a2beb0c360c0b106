// The per-frame review checks (reconstruction/trajectories frame_review.h): reprojection
// residuals through the bundled rig, and label-swap suspects by triangle winding.

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/trajectories/frame_review.h"

namespace mirrorcap {
namespace {

Rig FixtureRig() { return LoadRig(std::string(MIRRORCAP_SOURCE_DIR) + "/fixtures/data/face/rig_truth.json"); }

// Rows of one frame: `point_mm` projected into every rig view, view `shifted` moved by `du_px`.
std::vector<Observation> Project(const Rig& rig, const std::string& marker,
                                 const Eigen::Vector3d& point_mm, int shifted, double du_px) {
  std::vector<Observation> rows;
  for (int v = 0; v < int(rig.views.size()); ++v) {
    const auto p = rig.Project(v, point_mm);
    if (!p) continue;
    Observation o;
    o.frame = 0;
    o.view = rig.views[v].name;
    o.marker = marker;
    o.u_px = (*p)(0) + (v == shifted ? du_px : 0.0);
    o.v_px = (*p)(1);
    o.status = TrackStatus::kTracked;
    rows.push_back(o);
  }
  return rows;
}

TEST(FrameReview, ResidualIsZeroForConsistentViewsAndGrowsWithAnOffset) {
  const Rig rig = FixtureRig();
  ASSERT_GE(rig.views.size(), 3u);
  const Eigen::Vector3d point(5, -10, 480);
  std::vector<Observation> rows = Project(rig, "M01", point, -1, 0);
  ASSERT_EQ(rows.size(), rig.views.size()) << "the test point must be seen in every view";
  const std::vector<Observation> off = Project(rig, "M02", point + Eigen::Vector3d(8, 4, 0), 1, 3.0);
  rows.insert(rows.end(), off.begin(), off.end());
  Observation single;  // one view only: no residual
  single.view = rig.views[0].name, single.marker = "M03", single.u_px = 100, single.v_px = 100;
  rows.push_back(single);
  Observation lost = rows.front();  // a lost row takes no part
  lost.marker = "M03", lost.view = rig.views[1].name, lost.status = TrackStatus::kLost;
  rows.push_back(lost);

  const auto r = FrameResiduals(rig, rows, {"M01", "M02", "M03", "M04"});
  ASSERT_EQ(r.size(), 4u);
  EXPECT_EQ(r[0].marker, "M01");
  EXPECT_EQ(r[0].views, 3);
  EXPECT_LT(r[0].worst_px, 1e-3);
  // 3 px of disagreement in one of three views: the least-squares point spreads it, so the
  // worst view keeps most of it, never more.
  EXPECT_GT(r[1].worst_px, 1.0);
  EXPECT_LE(r[1].worst_px, 3.0 + 1e-6);
  EXPECT_EQ(r[2].views, 1);
  EXPECT_TRUE(std::isnan(r[2].worst_px));
  EXPECT_EQ(r[3].views, 0);
  EXPECT_TRUE(std::isnan(r[3].worst_px));
  EXPECT_DOUBLE_EQ(WorstResidualPx(r), r[1].worst_px);
  EXPECT_TRUE(std::isnan(WorstResidualPx({})));
}

// A 5x4 grid of markers in front; the mirror view is its reflection (u -> 1000 - u) with a
// foreshortening, as a mirror at the side sees a face.
std::vector<LabeledPoint> Grid() {
  std::vector<LabeledPoint> g;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 5; ++c)
      g.push_back({"M" + std::to_string(10 + r * 5 + c), {300.0 + 40 * c + 3 * r, 200.0 + 38 * r + 2 * c}});
  return g;
}
std::vector<LabeledPoint> Reflect(const std::vector<LabeledPoint>& front) {
  std::vector<LabeledPoint> m;
  for (const LabeledPoint& p : front) m.push_back({p.marker, {1000 - 0.55 * p.px.x, 20 + 1.02 * p.px.y}});
  return m;
}

TEST(FrameReview, WindingFlagsBothLabelsOfASwapInTheMirrorAndNothingElse) {
  const std::vector<LabeledPoint> front = Grid();
  std::vector<LabeledPoint> mirror = Reflect(front);
  EXPECT_TRUE(WindingSuspects(front, mirror).empty());
  // The same picture as captured without reflection (an impossible mirror): every triple keeps
  // its winding, so every marker is suspect.
  std::vector<LabeledPoint> unreflected;
  for (const LabeledPoint& p : front) unreflected.push_back({p.marker, {0.55 * p.px.x, p.px.y}});
  EXPECT_EQ(WindingSuspects(front, unreflected).size(), front.size());

  // Swap two horizontal neighbours in the mirror (the left/right label swap).
  std::swap(mirror[7].px, mirror[8].px);
  const auto s = WindingSuspects(front, mirror);
  std::vector<std::string> labels;
  for (const WindingSuspect& w : s) labels.push_back(w.marker);
  EXPECT_EQ(labels, (std::vector<std::string>{front[7].marker, front[8].marker}));
  for (const WindingSuspect& w : s) {
    EXPECT_GE(w.kept, 2);
    EXPECT_GE(4 * w.kept, w.triples);
  }
}

TEST(FrameReview, WindingSkipsFlatTriplesAndMarkersMissingInAView) {
  // Collinear markers: every triple is flat, nothing can be judged.
  std::vector<LabeledPoint> line;
  for (int i = 0; i < 6; ++i) line.push_back({"L" + std::to_string(i), {100.0 + 20 * i, 50}});
  std::vector<LabeledPoint> line_m = line;
  std::swap(line_m[1].px, line_m[2].px);
  EXPECT_TRUE(WindingSuspects(line, line_m).empty());

  // Frame rows: a swap in the left mirror only; the right mirror lacks one marker.
  const std::vector<LabeledPoint> front = Grid();
  std::vector<LabeledPoint> left = Reflect(front), right = Reflect(front);
  std::swap(left[12].px, left[13].px);
  right.erase(right.begin() + 3);
  std::vector<Observation> rows;
  auto add = [&](const std::string& view, const std::vector<LabeledPoint>& pts) {
    for (const LabeledPoint& p : pts) {
      Observation o;
      o.view = view, o.marker = p.marker, o.u_px = p.px.x, o.v_px = p.px.y;
      o.status = TrackStatus::kTracked;
      rows.push_back(o);
    }
  };
  add("front", front);
  add("left", left);
  add("right", right);
  rows.back().status = TrackStatus::kLost;  // a row without a position takes no part
  const auto per_view = FrameWindingSuspects(rows, "front", {"left", "right"});
  ASSERT_EQ(per_view.size(), 2u);
  ASSERT_EQ(per_view[0].size(), 2u);
  EXPECT_EQ(per_view[0][0].marker, front[12].marker);
  EXPECT_EQ(per_view[0][1].marker, front[13].marker);
  EXPECT_TRUE(per_view[1].empty());
}

}  // namespace
}  // namespace mirrorcap
