// Tracking against exact synthetic truth: three views with the rig (identities, recall,
// accuracy, flagged cases), without a rig, and the paper's 2D case (front view only).

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include <gtest/gtest.h>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/association.h"
#include "mirrorcap/tracking/tracker.h"
#include "tracking_memory_source.h"
#include "tracking_synth.h"

using namespace mirrorcap;

namespace {

struct Score {
  int visible = 0, tracked_ok = 0, switches = 0, wrong_unflagged = 0;
  int came_back = 0, came_back_tracked = 0;  // markers back in a view they had left; tracked
                                             // again within two frames
  std::vector<double> err;
  double Median() const {
    auto e = err;
    std::nth_element(e.begin(), e.begin() + e.size() / 2, e.end());
    return e.empty() ? 1e9 : e[e.size() / 2];
  }
  double Rms() const {
    double s = 0;
    for (double x : err) s += x * x;
    return err.empty() ? 1e9 : std::sqrt(s / err.size());
  }
};

// Maps each label to the truth marker nearest its neutral-frame position (in any view), then
// scores every frame: an observation accepted as tracked must be at its own marker (else an
// identity switch); a fully visible marker should be tracked.
Score ScoreTracks(const synth::SynthScene& scene, const synth::MemorySource& src,
                  const Tracks2D& tracks, int neutral) {
  Score s;
  std::map<std::string, int> id;
  const auto t0 = src.truth(neutral);
  for (const std::string& label : tracks.Markers()) {
    double best = 2.0;
    for (size_t v = 0; v < scene.layout.views.size(); ++v) {
      const Observation* o = tracks.Find(neutral, scene.layout.views[v].name, label);
      if (!o || !HasPosition(o->status)) continue;
      for (size_t k = 0; k < scene.dirs.size(); ++k) {
        const double d = std::hypot(o->u_px - t0.px[v][k].x, o->v_px - t0.px[v][k].y);
        if (d < best) {
          best = d;
          id[label] = static_cast<int>(k);
        }
      }
    }
  }
  // (view, marker) -> frame it came back into the view, while that is being judged.
  std::map<std::pair<size_t, size_t>, int> back_at;
  std::vector<std::vector<int>> state(scene.layout.views.size(),
                                      std::vector<int>(scene.dirs.size(), 0));  // 0 never, 1 in, 2 left
  for (int f = 0; f < src.FrameCount(); ++f) {
    const auto tr = src.truth(f);
    for (size_t v = 0; v < scene.layout.views.size(); ++v) {
      const std::string& vn = scene.layout.views[v].name;
      std::vector<bool> covered(scene.dirs.size(), false);
      for (const auto& [label, k] : id) {
        const Observation* o = tracks.Find(f, vn, label);
        if (!o || !HasPosition(o->status)) continue;
        const double d = std::hypot(o->u_px - tr.px[v][k].x, o->v_px - tr.px[v][k].y);
        if (o->status == TrackStatus::kTracked) {
          if (d > 1.5) {
            ++s.wrong_unflagged;
            // A switch: the observation sits at another marker.
            for (size_t j = 0; j < scene.dirs.size(); ++j)
              if (static_cast<int>(j) != k &&
                  std::hypot(o->u_px - tr.px[v][j].x, o->v_px - tr.px[v][j].y) < d) {
                ++s.switches;
                break;
              }
          } else if (tr.visible[v][k]) {
            covered[k] = true;
            s.err.push_back(d);
          }
        }
      }
      for (size_t k = 0; k < scene.dirs.size(); ++k) {
        auto it = back_at.find({v, k});
        if (it != back_at.end() && covered[k]) {
          ++s.came_back_tracked;
          back_at.erase(it);
        } else if (it != back_at.end() && f - it->second >= 2) {
          back_at.erase(it);
        }
        if (!tr.visible[v][k]) {
          if (state[v][k] == 1) state[v][k] = 2;
          continue;
        }
        if (state[v][k] == 2) {
          ++s.came_back;
          back_at[{v, k}] = f;
          if (covered[k]) {
            ++s.came_back_tracked;
            back_at.erase({v, k});
          }
        }
        state[v][k] = 1;
        ++s.visible;
        if (covered[k]) ++s.tracked_ok;
      }
    }
  }
  return s;
}

}  // namespace

TEST(Association, EpipolarCurveHoldsTheMirrorImage) {
  synth::SynthScene scene(10, true);
  scene.rig.camera.dist = {-0.08, 0.03, 0.0006, -0.0004, 0};
  const int front = scene.rig.ViewIndex("front"), left = scene.rig.ViewIndex("left");
  for (int k = 0; k < 10; ++k) {
    const Eigen::Vector3d X = scene.MarkerPoint(k, 0);
    auto pf = scene.rig.Project(front, X);
    auto pl = scene.rig.Project(left, X);
    ASSERT_TRUE(pf && pl);
    const auto curve = EpipolarCurve(scene.rig, front, {pf->x(), pf->y()}, left);
    EXPECT_LT(DistanceToCurve(curve, {pl->x(), pl->y()}), 0.05);
    auto t = TriangulatePixels(scene.rig, {front, left}, {{pf->x(), pf->y()}, {pl->x(), pl->y()}});
    ASSERT_TRUE(t);
    EXPECT_LT((t->point_mm - X).norm(), 1e-3);
  }
}

TEST(Tracking, ThreeViewsWithRigNoIdentitySwitches) {
  synth::SynthScene scene(60, true);
  synth::MemorySource src(scene, 40, 1.0);
  Tracks2D tracks;
  TrackRunSummary sum =
      RunAutomaticPass(src, scene.layout, &scene.rig, TrackerOptions{}, 0, 0, 39, &tracks);
  EXPECT_EQ(sum.termination, TrackRunSummary::Termination::kCompleted) << sum.message;
  EXPECT_EQ(sum.frames, 40);
  EXPECT_TRUE(sum.init.used_rig);
  // Every front marker paired with a mirror view has the same label there.
  const Score s = ScoreTracks(scene, src, tracks, 0);
  std::printf("[ figures ] 3 views + rig: recall %d/%d (%.2f %%), median %.3f px, RMS %.3f px, "
              "switches %d, flagged %zu (%s), came back %d, tracked again within 2 frames %d\n",
              s.tracked_ok, s.visible, 100.0 * s.tracked_ok / s.visible, s.Median(), s.Rms(),
              s.switches, sum.flagged.size(), sum.FlaggedFrameRanges().c_str(), s.came_back,
              s.came_back_tracked);
  EXPECT_EQ(s.switches, 0);
  EXPECT_LT(s.Median(), 0.15);
  EXPECT_LT(s.Rms(), 0.25);
  EXPECT_GT(sum.init.associated, 20);
  // Markers that leave a view with the yaw sweep and come back are tracked again (22 of 22).
  EXPECT_GT(s.came_back, 10);
  EXPECT_GE(s.came_back_tracked, 0.95 * s.came_back);
  // The recall goal (>= 99 % of fully visible markers tracked): 99.6 % on this scene.
  EXPECT_GE(s.tracked_ok, 0.99 * s.visible) << "recall goal not met";
}

TEST(Tracking, WithoutRigViewsTrackedIndependently) {
  synth::SynthScene scene(60, true);
  synth::MemorySource src(scene, 30, 1.0);
  Tracks2D tracks;
  TrackRunSummary sum = RunAutomaticPass(src, scene.layout, nullptr, TrackerOptions{}, 0, 0, 29, &tracks);
  EXPECT_FALSE(sum.init.used_rig);
  EXPECT_NE(sum.init.message.find("no rig"), std::string::npos);
  bool provisional = false;
  for (const std::string& m : tracks.Markers()) provisional |= m.rfind("left-", 0) == 0;
  EXPECT_TRUE(provisional);
  const Score s = ScoreTracks(scene, src, tracks, 0);
  std::printf("[ figures ] 3 views, no rig: recall %d/%d, median %.3f px, switches %d\n",
              s.tracked_ok, s.visible, s.Median(), s.switches);
  EXPECT_EQ(s.switches, 0);
}

TEST(Tracking, FrontOnlyTwoDimensionalCase) {
  synth::SynthScene scene(40, false);
  synth::MemorySource src(scene, 20, 1.0);
  Tracks2D tracks;
  TrackRunSummary sum = RunAutomaticPass(src, scene.layout, nullptr, TrackerOptions{}, 0, 0, 19, &tracks);
  EXPECT_EQ(sum.termination, TrackRunSummary::Termination::kCompleted);
  EXPECT_EQ(tracks.Views(), std::vector<std::string>{"front"});
  const Score s = ScoreTracks(scene, src, tracks, 0);
  EXPECT_EQ(s.switches, 0);
  EXPECT_GE(s.tracked_ok, 0.99 * s.visible);
  // Difference vectors to the neutral frame match the truth's motion.
  const auto dv = DifferenceVectors(tracks, "front", 0);
  ASSERT_FALSE(dv.empty());
  const auto t0 = src.truth(0);
  int checked = 0;
  for (const DifferenceVector& d : dv) {
    const Observation* o0 = tracks.Find(0, "front", d.marker);
    // The truth marker at the neutral position.
    int k = -1;
    for (size_t i = 0; i < scene.dirs.size(); ++i)
      if (std::hypot(t0.px[0][i].x - o0->u_px, t0.px[0][i].y - o0->v_px) < 1) k = static_cast<int>(i);
    if (k < 0) continue;
    const auto tf = src.truth(d.frame);
    if (!tf.visible[0][k] || !t0.visible[0][k]) continue;
    EXPECT_NEAR(d.du_px, tf.px[0][k].x - t0.px[0][k].x, 0.3);
    EXPECT_NEAR(d.dv_px, tf.px[0][k].y - t0.px[0][k].y, 0.3);
    ++checked;
  }
  EXPECT_GT(checked, 300);
}

TEST(Tracking, FastMotionFlagsInsteadOfGuessing) {
  // A jump of 25 px between two frames (a dropped stretch of video): nothing may be accepted
  // silently at a wrong marker.
  synth::SynthScene scene(60, true);
  synth::MemorySource src(scene, 12, 1.0);
  src.SetTimeWarp(6, 20.0);  // from frame 6 on the scene jumps ahead
  Tracks2D tracks;
  TrackRunSummary sum = RunAutomaticPass(src, scene.layout, &scene.rig, TrackerOptions{}, 0, 0, 11, &tracks);
  const Score s = ScoreTracks(scene, src, tracks, 0);
  EXPECT_EQ(s.switches, 0);
  EXPECT_FALSE(sum.flagged.empty());
}

TEST(Tracking, RejectsBadRangesAndOptions) {
  synth::SynthScene scene(10, true);
  synth::MemorySource src(scene, 5, 1.0);
  Tracks2D tracks;
  EXPECT_THROW(RunAutomaticPass(src, scene.layout, nullptr, {}, 0, 0, 9, &tracks), InputError);
  EXPECT_THROW(RunAutomaticPass(src, scene.layout, nullptr, {}, 4, 0, 3, &tracks), InputError);
  TrackerOptions bad;
  bad.gate_px = -1;
  EXPECT_THROW(RunAutomaticPass(src, scene.layout, nullptr, bad, 0, 0, 4, &tracks), InputError);
  Rig wrong = scene.rig;
  wrong.views[1].name = "elsewhere";
  EXPECT_THROW(RunAutomaticPass(src, scene.layout, &wrong, {}, 0, 0, 4, &tracks), InputError);
}
