// One label per physical marker (issue 15): the automatic pass's merge of a mirror-only label
// into the front label whose track it reprojects with (tracking/src/label_stitch.h).

#include <algorithm>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "label_stitch.h"
#include "mirrorcap/tracking/tracks.h"
#include "tracking_synth.h"

using namespace mirrorcap;

namespace {

std::string FrontLabel(int k) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "M%02d", k);
  return buf;
}

}  // namespace

TEST(LabelStitch, MergesAMirrorOnlyLabelIntoItsFrontTrackAndNothingElse) {
  const synth::SynthScene scene(90, true);
  constexpr int kFrames = 8;
  const int left = scene.layout.ViewIndex("left"), front = scene.layout.ViewIndex("front");
  // Markers fully visible in the front and the left mirror on every frame.
  std::vector<int> both;
  for (size_t k = 0; k < scene.dirs.size(); ++k) {
    bool all = true;
    for (int f = 0; f < kFrames; ++f) {
      const auto tr = scene.Truth(0.3 * f);
      all = all && tr.visible[front][k] && tr.visible[left][k];
    }
    if (all) both.push_back(static_cast<int>(k));
  }
  ASSERT_GE(both.size(), 4u);
  const int a = both[0], b = both[1], c = both[2], e = both[3];
  // a: its left image under a mirror-only label all take long (the neutral frame left its
  // pairing out). b: also under a second label while its front label keeps it (a duplicate
  // detection: the front label is trusted there, so nothing may move). c: a mirror-only label
  // for two frames only (too few to prove anything). e: like a, but its second label also has
  // flagged front rows (a front label a person must look at: merging it would drop them).
  Tracks2D tracks;
  for (int f = 0; f < kFrames; ++f) {
    const auto tr = scene.Truth(0.3 * f);
    for (size_t lv = 0; lv < scene.layout.views.size(); ++lv) {
      const std::string& vn = scene.layout.views[lv].name;
      for (size_t k = 0; k < scene.dirs.size(); ++k) {
        if (!tr.visible[lv][k]) continue;
        Observation o{f, vn, FrontLabel(static_cast<int>(k)), tr.px[lv][k].x, tr.px[lv][k].y,
                      TrackStatus::kTracked};
        const bool mirror_only = static_cast<int>(lv) == left &&
                                 (static_cast<int>(k) == a || static_cast<int>(k) == e ||
                                  (static_cast<int>(k) == c && f < 2));
        if (mirror_only) {
          tracks.Set({f, vn, FrontLabel(static_cast<int>(k)), -1, -1, TrackStatus::kOccluded});
          o.marker = static_cast<int>(k) == a ? "left-00" : static_cast<int>(k) == e ? "left-03" : "left-02";
        }
        if (static_cast<int>(lv) == front && static_cast<int>(k) == e)
          tracks.Set({f, vn, "left-03", o.u_px + 0.3, o.v_px, TrackStatus::kAmbiguous});
        tracks.Set(o);
        if (static_cast<int>(lv) == left && static_cast<int>(k) == b) {
          o.marker = "left-01";
          tracks.Set(o);
        }
      }
    }
  }
  const auto rep = internal::StitchMirrorOnlyLabels(scene.rig, TrackerOptions{}, 0, kFrames - 1, &tracks);
  EXPECT_EQ(rep.merged_labels, 1);
  EXPECT_EQ(rep.moved_rows, kFrames);
  const auto labels = tracks.Markers();
  auto has = [&](const std::string& l) { return std::find(labels.begin(), labels.end(), l) != labels.end(); };
  EXPECT_FALSE(has("left-00"));
  EXPECT_TRUE(has("left-01"));
  EXPECT_TRUE(has("left-02"));
  EXPECT_TRUE(has("left-03"));
  EXPECT_EQ(tracks.Find(0, "front", "left-03")->status, TrackStatus::kAmbiguous);
  EXPECT_EQ(tracks.Find(0, "left", FrontLabel(e))->status, TrackStatus::kOccluded);
  for (int f = 0; f < kFrames; ++f) {
    const auto tr = scene.Truth(0.3 * f);
    const Observation* o = tracks.Find(f, "left", FrontLabel(a));
    ASSERT_NE(o, nullptr) << "frame " << f;
    EXPECT_EQ(o->status, TrackStatus::kTracked);
    EXPECT_NEAR(o->u_px, tr.px[left][a].x, 1e-9);
    EXPECT_NEAR(o->v_px, tr.px[left][a].y, 1e-9);
    const Observation* ob = tracks.Find(f, "left", FrontLabel(b));
    ASSERT_NE(ob, nullptr);
    EXPECT_EQ(ob->status, TrackStatus::kTracked);
  }
  EXPECT_EQ(tracks.Find(0, "left", FrontLabel(c))->status, TrackStatus::kOccluded);
}
