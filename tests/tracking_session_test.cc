// The correction model (edits, undo/redo, notifications, gap filling, re-track from a
// correction) and the session folder (atomic autosave, reopen with history, crash recovery,
// error paths).

#include <algorithm>
#include <unistd.h>
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/corrections.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/tracking/tracker.h"
#include "tracking_memory_source.h"
#include "test_util.h"
#include "tracking_synth.h"

using namespace mirrorcap;
namespace fs = std::filesystem;

namespace {

Observation Obs(int f, const std::string& v, const std::string& m, double u, double vv,
                TrackStatus s = TrackStatus::kTracked) {
  return Observation{f, v, m, u, vv, s};
}

// Two markers moving linearly in two views over 10 frames.
Tracks2D SmallTracks() {
  Tracks2D t;
  for (int f = 0; f < 10; ++f)
    for (const char* v : {"front", "left"}) {
      t.Set(Obs(f, v, "a", 100 + 2.0 * f, 50 + 0.5 * f));
      t.Set(Obs(f, v, "b", 200 - 1.0 * f, 80 + 0.25 * f));
    }
  return t;
}

fs::path TempDir(const std::string& name) { return test_util::ScratchDir("tracking_session_" + name); }

ViewLayout TwoViewLayout() {
  ViewLayout l;
  l.image_size = {640, 360};
  l.views.push_back({"left", true, {{10, 10}, {300, 10}, {300, 350}, {10, 350}}});
  l.views.push_back({"front", false, {{320, 10}, {630, 10}, {630, 350}, {320, 350}}});
  return l;
}

SessionConfig Config() {
  SessionConfig c;
  c.input = "/nonexistent/frames";
  c.to_frame = 9;
  c.marker_color = "blue";
  c.tracker.gate_px = 9.5;
  return c;
}

}  // namespace

TEST(Corrections, EditsUndoRedoRestoreExactState) {
  CorrectionModel m(SmallTracks(), {"a", "b"});
  const Tracks2D t0 = m.tracks();
  int heard = 0;
  const int id = m.Subscribe([&](const TracksChange&) { ++heard; });

  m.Move(3, "front", "a", {107.25, 51.5});
  const Observation* o = m.tracks().Find(3, "front", "a");
  ASSERT_NE(o, nullptr);
  EXPECT_EQ(o->status, TrackStatus::kManual);
  EXPECT_DOUBLE_EQ(o->u_px, 107.25);
  const Tracks2D t1 = m.tracks();

  m.Add(4, "front", "c", {300, 40});
  EXPECT_EQ(m.labels().back(), "c");
  m.Delete(5, "left", "b");
  EXPECT_EQ(m.tracks().Find(5, "left", "b"), nullptr);
  m.MarkOccluded(6, "left", "a");
  EXPECT_EQ(m.tracks().Find(6, "left", "a")->status, TrackStatus::kOccluded);
  m.Swap("front", "a", "b", 7, 9);
  EXPECT_DOUBLE_EQ(m.tracks().Find(8, "front", "a")->u_px, 192);
  EXPECT_DOUBLE_EQ(m.tracks().Find(8, "front", "b")->u_px, 116);
  EXPECT_DOUBLE_EQ(m.tracks().Find(6, "front", "a")->u_px, 112);  // outside the range
  m.Relabel("b", "nose");
  EXPECT_EQ(m.tracks().Find(0, "front", "b"), nullptr);
  EXPECT_NE(m.tracks().Find(0, "front", "nose"), nullptr);
  EXPECT_EQ(m.labels(), (std::vector<std::string>{"a", "nose", "c"}));
  m.Merge("a", "c");
  EXPECT_EQ(m.labels(), (std::vector<std::string>{"a", "nose"}));
  EXPECT_DOUBLE_EQ(m.tracks().Find(4, "front", "a")->u_px, 300);  // manual beats tracked
  EXPECT_EQ(heard, 7);
  EXPECT_EQ(m.undo_stack().size(), 7u);

  // No-op edits record nothing.
  EXPECT_TRUE(m.MarkOccluded(6, "left", "a").empty());
  EXPECT_EQ(m.undo_stack().size(), 7u);

  const Tracks2D t7 = m.tracks();
  for (int i = 0; i < 6; ++i) m.Undo();
  EXPECT_TRUE(m.tracks() == t1);
  EXPECT_EQ(m.labels(), (std::vector<std::string>{"a", "b"}));
  m.Undo();
  EXPECT_TRUE(m.tracks() == t0);
  EXPECT_FALSE(m.CanUndo());
  EXPECT_THROW(m.Undo(), InputError);
  for (int i = 0; i < 7; ++i) m.Redo();
  EXPECT_TRUE(m.tracks() == t7);
  EXPECT_FALSE(m.CanRedo());
  EXPECT_THROW(m.Redo(), InputError);
  EXPECT_EQ(heard, 7 + 7 + 7);
  // A new edit clears the redo stack.
  m.Undo();
  m.Move(0, "left", "a", {1, 2});
  EXPECT_FALSE(m.CanRedo());
  m.Unsubscribe(id);
  m.Undo();
  EXPECT_EQ(heard, 7 + 7 + 7 + 2);
}

TEST(Corrections, RejectsBadEdits) {
  CorrectionModel m(SmallTracks(), {"a", "b"});
  EXPECT_THROW(m.Move(1, "front", "zz", {1, 1}), InputError);
  EXPECT_THROW(m.Move(-1, "front", "a", {1, 1}), InputError);
  EXPECT_THROW(m.Move(1, "front", "a", {NAN, 1}), InputError);
  EXPECT_THROW(m.Add(1, "front", "a", {1, 1}), InputError);  // already has a position
  EXPECT_THROW(m.Add(1, "front", "bad label", {1, 1}), InputError);
  EXPECT_THROW(m.Delete(20, "front", "a"), InputError);
  EXPECT_THROW(m.Relabel("a", "b"), InputError);
  EXPECT_THROW(m.Relabel("a", "x,y"), InputError);
  EXPECT_THROW(m.Merge("a", "a"), InputError);
  EXPECT_THROW(m.Swap("front", "a", "b", 5, 2), InputError);
  EXPECT_THROW(m.FillGaps(GapFill::kLinear, 0), InputError);
  Edit stale;
  stale.kind = EditKind::kMove;
  stale.changes.push_back({1, "front", "a", Obs(1, "front", "a", 0, 0), Obs(1, "front", "a", 5, 5)});
  EXPECT_THROW(m.Apply(stale), InputError);
  EXPECT_FALSE(m.CanUndo());
  EXPECT_TRUE(m.tracks() == SmallTracks());
}

TEST(Corrections, FillGapsLinearAndSpline) {
  // Linear motion: a linear fill is exact. Quadratic motion: the spline is far closer.
  Tracks2D t;
  auto quad = [](int f) { return cv::Point2d(10 + 3.0 * f + 0.4 * f * f, 20 - 0.3 * f * f); };
  for (int f = 0; f < 20; ++f) {
    t.Set(Obs(f, "front", "lin", 5 + 1.5 * f, 7 - 0.5 * f));
    t.Set(Obs(f, "front", "quad", quad(f).x, quad(f).y));
  }
  for (int f = 8; f <= 11; ++f) {
    t.Set(Obs(f, "front", "lin", -1, -1, TrackStatus::kLost));
    t.Erase(f, "front", "quad");
  }
  t.Erase(15, "front", "lin");  // a one-frame gap
  for (int f = 1; f <= 6; ++f) t.Erase(f, "front", "quad");  // a gap longer than max_gap
  CorrectionModel lin(t, {});
  lin.FillGaps(GapFill::kLinear, 4);
  for (int f : {8, 9, 10, 11, 15}) {
    const Observation* o = lin.tracks().Find(f, "front", "lin");
    ASSERT_NE(o, nullptr) << f;
    EXPECT_EQ(o->status, TrackStatus::kInterpolated);
    EXPECT_NEAR(o->u_px, 5 + 1.5 * f, 1e-4);
    EXPECT_NEAR(o->v_px, 7 - 0.5 * f, 1e-4);
  }
  EXPECT_EQ(lin.tracks().Find(3, "front", "quad"), nullptr);  // gap of 6 > 4: left alone

  CorrectionModel spl(t, {});
  spl.FillGaps(GapFill::kSpline, 4, "", "quad");
  EXPECT_EQ(spl.tracks().Find(15, "front", "lin"), nullptr);  // not asked for
  double lin_err = 0, spl_err = 0;
  for (int f = 8; f <= 11; ++f) {
    const Observation* a = lin.tracks().Find(f, "front", "quad");
    const Observation* b = spl.tracks().Find(f, "front", "quad");
    ASSERT_TRUE(a && b);
    EXPECT_EQ(b->status, TrackStatus::kInterpolated);
    lin_err = std::max(lin_err, std::hypot(a->u_px - quad(f).x, a->v_px - quad(f).y));
    spl_err = std::max(spl_err, std::hypot(b->u_px - quad(f).x, b->v_px - quad(f).y));
  }
  EXPECT_GT(lin_err, 3.0);
  EXPECT_LT(spl_err, 1e-3);  // exact for quadratic motion, whatever the spacing
  // Only "quad" was filled by the spline call.
  EXPECT_EQ(spl.tracks().Find(9, "front", "lin")->status, TrackStatus::kLost);
  spl.Undo();
  EXPECT_TRUE(spl.tracks() == CorrectionModel(t, {}).tracks());
}

TEST(Corrections, EditHistoryJsonRoundTripAndErrors) {
  CorrectionModel m(SmallTracks(), {"a", "b"});
  m.Relabel("a", "x");
  const Edit& e = m.undo_stack().back();
  const Edit back = EditFromJson(EditToJson(e), "test");
  EXPECT_EQ(back.kind, EditKind::kRelabel);
  EXPECT_EQ(back.changes.size(), e.changes.size());
  ASSERT_TRUE(back.labels_after);
  EXPECT_EQ(*back.labels_after, *e.labels_after);
  nlohmann::json j = EditToJson(e);
  j["kind"] = "teleport";
  EXPECT_THROW(EditFromJson(j, "test"), InputError);
  j = EditToJson(e);
  j["changes"][0]["after"] = {{"u_px", 1}, {"v_px", 2}, {"status", "wobbly"}};
  EXPECT_THROW(EditFromJson(j, "test"), InputError);
  j = EditToJson(e);
  j["changes"][0].erase("frame");
  EXPECT_THROW(EditFromJson(j, "test"), InputError);
  EXPECT_THROW(EditFromJson(nlohmann::json::array(), "test"), InputError);
}

TEST(Session, ReopenRestoresTracksLabelsAndUndoHistory) {
  const fs::path dir = TempDir("reopen");
  const ViewLayout layout = TwoViewLayout();
  Tracks2D state_before_last;
  {
    auto s = Session::Create(dir, Config(), layout, nullptr);
    s->SetAutomaticResult(SmallTracks(), {"a", "b"});
    s->model().Move(2, "front", "a", {104.123456, 51.0});
    s->model().Relabel("b", "chin");
    state_before_last = s->model().tracks();
    s->model().Delete(3, "left", "a");
    s->model().Undo();  // one redo waiting
    s->model().Redo();
    s->model().Undo();
    // No explicit save: every edit autosaved.
  }
  for (const char* f : {"session.json", "layout.json", "tracks2d.csv", "tracks2d.base.csv",
                        "history.json"})
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  EXPECT_FALSE(fs::exists(dir / "rig.json"));
  // Nothing half-written left behind.
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();

  const SessionData d = LoadSession(dir);
  EXPECT_FALSE(d.recovered);
  EXPECT_TRUE(d.tracks == state_before_last);
  EXPECT_EQ(d.labels, (std::vector<std::string>{"a", "chin"}));
  EXPECT_EQ(d.undo.size(), 2u);
  EXPECT_EQ(d.redo.size(), 1u);
  EXPECT_EQ(d.config.marker_color, "blue");
  EXPECT_DOUBLE_EQ(d.config.tracker.gate_px, 9.5);
  EXPECT_EQ(d.config.to_frame, 9);
  EXPECT_FALSE(d.rig);
  EXPECT_EQ(d.layout.views.size(), 2u);
  EXPECT_DOUBLE_EQ(d.tracks.Find(2, "front", "a")->u_px, 104.1235);  // csv resolution
  // tracks2d.csv is the contract: it reads back to the same state.
  EXPECT_TRUE(LoadTracks2D(dir / "tracks2d.csv") == d.tracks);

  auto s = Session::Open(dir);
  EXPECT_TRUE(s->model().tracks() == state_before_last);
  s->model().Redo();
  EXPECT_EQ(s->model().tracks().Find(3, "left", "a"), nullptr);
  s->model().Undo();
  s->model().Undo();
  s->model().Undo();
  EXPECT_TRUE(s->model().tracks() == SmallTracks());
  EXPECT_EQ(s->model().labels(), (std::vector<std::string>{"a", "b"}));
  s.reset();
  EXPECT_TRUE(LoadSession(dir).tracks == SmallTracks());
}

TEST(Session, KilledBetweenWritesLosesAtMostTheLastEdit) {
  const fs::path dir = TempDir("crash");
  Tracks2D after_two;
  {
    auto s = Session::Create(dir, Config(), TwoViewLayout(), nullptr);
    s->SetAutomaticResult(SmallTracks(), {"a", "b"});
    s->model().Move(2, "front", "a", {1, 2});
    s->model().Move(3, "front", "a", {3, 4});
    after_two = s->model().tracks();
  }
  // The process died after history.json but before tracks2d.csv: the csv is stale.
  const std::string stale = Tracks2DToCsv(SmallTracks());
  WriteFileAtomic(dir / "tracks2d.csv", stale);
  SessionData d = LoadSession(dir);
  EXPECT_TRUE(d.recovered);
  EXPECT_TRUE(d.tracks == after_two);
  {
    auto s = Session::Open(dir);  // rewrites the csv
    EXPECT_TRUE(s->model().tracks() == after_two);
  }
  EXPECT_TRUE(LoadTracks2D(dir / "tracks2d.csv") == after_two);

  // Died after writing a new base but before its history: the new base stands alone.
  Tracks2D fresh;
  fresh.Set(Obs(0, "front", "q", 1, 1));
  WriteFileAtomic(dir / "tracks2d.base.csv", Tracks2DToCsv(fresh));
  d = LoadSession(dir);
  EXPECT_TRUE(d.tracks == fresh);
  EXPECT_TRUE(d.undo.empty());
}

TEST(Session, RejectsBadFolders) {
  EXPECT_THROW(LoadSession("/nonexistent/session"), InputError);
  const fs::path dir = TempDir("bad");
  EXPECT_THROW(LoadSession(dir), InputError);  // no session.json
  {
    auto s = Session::Create(dir, Config(), TwoViewLayout(), nullptr);
    s->SetAutomaticResult(SmallTracks(), {"a", "b"});
    s->model().Move(2, "front", "a", {1, 2});
  }
  const nlohmann::json good = ReadJsonFile(dir / "session.json");
  auto expect_bad = [&](nlohmann::json j, const std::string& needle) {
    WriteJsonAtomic(dir / "session.json", j);
    try {
      LoadSession(dir);
      ADD_FAILURE() << "accepted: " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  auto j = good;
  j["format"] = "other";
  expect_bad(j, "format");
  j = good;
  j.erase("input");
  expect_bad(j, "input");
  j = good;
  j["neutral_frame"] = "zero";
  expect_bad(j, "neutral_frame");
  j = good;
  j["marker_color"] = "octarine";
  expect_bad(j, "marker_color");
  j = good;
  j["settings"]["gate_px"] = -3;
  expect_bad(j, "gate_px");
  j = good;
  j["rig"] = "rig.json";  // names a file that is not there
  expect_bad(j, "rig.json");
  WriteJsonAtomic(dir / "session.json", good);
  EXPECT_NO_THROW(LoadSession(dir));

  nlohmann::json h = ReadJsonFile(dir / "history.json");
  h["undo"][0]["kind"] = "teleport";
  WriteJsonAtomic(dir / "history.json", h);
  EXPECT_THROW(LoadSession(dir), InputError);
  h.erase("undo");
  WriteJsonAtomic(dir / "history.json", h);
  EXPECT_THROW(LoadSession(dir), InputError);

  SessionConfig c = Config();
  c.neutral_frame = 12;  // outside 0..9
  EXPECT_THROW(Session::Create(TempDir("bad2"), c, TwoViewLayout(), nullptr), InputError);
  c = Config();
  c.input.clear();
  EXPECT_THROW(Session::Create(TempDir("bad3"), c, TwoViewLayout(), nullptr), InputError);
}

// The scripted correction: a marker's track is wrong from frame k on; the operator moves it
// to the right place at frame k and re-tracks forward. The marker's track in that view is
// repaired, and nothing else changes: no other marker, no other view, no frame before k, and
// the operator's later keyframe stays where it was put.
TEST(Corrections, MoveOneMarkerAndRetrackChangesOnlyWhatItMust) {
  synth::SynthScene scene(30, true);
  synth::MemorySource src(scene, 24, 1.0);
  Tracks2D auto_tracks;
  RunAutomaticPass(src, scene.layout, &scene.rig, TrackerOptions{}, 0, 0, 23, &auto_tracks);
  // A front marker that is tracked in every frame.
  const std::string view = "front";
  const int vi = scene.layout.ViewIndex(view);
  std::string label;
  int truth_k = -1;
  const auto t0 = src.truth(0);
  for (const std::string& m : auto_tracks.Markers()) {
    bool all = true;
    for (int f = 0; f < 24 && all; ++f) {
      const Observation* o = auto_tracks.Find(f, view, m);
      all = o && o->status == TrackStatus::kTracked;
    }
    if (!all) continue;
    const Observation* o = auto_tracks.Find(0, view, m);
    for (size_t k = 0; k < scene.dirs.size(); ++k)
      if (std::hypot(o->u_px - t0.px[vi][k].x, o->v_px - t0.px[vi][k].y) < 1)
        truth_k = static_cast<int>(k);
    if (truth_k >= 0) {
      label = m;
      break;
    }
  }
  ASSERT_FALSE(label.empty());

  // Damage: from frame 10 on, the marker is lost.
  const int k = 10, keyframe = 20;
  Tracks2D damaged = auto_tracks;
  for (int f = k; f < 24; ++f) damaged.Set(Obs(f, view, label, -1, -1, TrackStatus::kLost));
  CorrectionModel model(damaged, auto_tracks.Markers());
  const auto truth_at = [&](int f) { return src.truth(f).px[vi][truth_k]; };
  // The operator's keyframe later on, half a pixel off the truth (an operator's click).
  const cv::Point2d key_px = truth_at(keyframe) + cv::Point2d(0.5, -0.5);
  model.Move(keyframe, view, label, key_px);
  const Tracks2D before = model.tracks();
  model.Move(k, view, label, truth_at(k));
  TrackRunSummary sum;
  model.Retrack(src, scene.layout, &scene.rig, TrackerOptions{}, k, +1, 23, {}, &sum);
  const Edit& e = model.undo_stack().back();
  EXPECT_EQ(e.kind, EditKind::kRetrack);
  int repaired = 0;
  for (const ObservationChange& c : e.changes) {
    EXPECT_EQ(c.view, view) << c.frame << " " << c.marker;
    EXPECT_EQ(c.marker, label) << c.frame << " " << c.view;
    EXPECT_GT(c.frame, k);
    EXPECT_NE(c.frame, keyframe);
    ++repaired;
  }
  EXPECT_GE(repaired, 23 - k - 1);
  for (int f = k + 1; f < 24; ++f) {
    const Observation* o = model.tracks().Find(f, view, label);
    ASSERT_NE(o, nullptr);
    if (f == keyframe) {
      EXPECT_EQ(o->status, TrackStatus::kManual);
      EXPECT_NEAR(o->u_px, key_px.x, 1e-4);
      continue;
    }
    EXPECT_EQ(o->status, TrackStatus::kTracked) << f;
    EXPECT_LT(std::hypot(o->u_px - truth_at(f).x, o->v_px - truth_at(f).y), 0.3) << f;
  }
  // Undo brings back the state before the re-track exactly.
  model.Undo();
  model.Undo();
  EXPECT_TRUE(model.tracks() == before);
}

// Tracks2D copies share their rows until one side changes (tracks.h): a snapshot is not
// touched by later edits, untouched frames stay shared, emptied frames disappear.
TEST(Tracks2DStorage, CopiesAreSnapshotsThatShareUntouchedFrames) {
  Tracks2D t;
  for (int f = 0; f < 600; f += 3)
    for (const char* m : {"a", "b"}) t.Set({f, "front", m, f * 1.0, 2.0, TrackStatus::kTracked});
  const Tracks2D snapshot = t;
  EXPECT_TRUE(snapshot == t);
  EXPECT_TRUE(snapshot.SharesFrame(t, 300));
  t.Set({300, "front", "a", 7.5, 2.0, TrackStatus::kManual});
  t.Erase(303, "front", "a");
  t.Erase(303, "front", "b");
  t.Set({1000, "left", "c", 1, 1, TrackStatus::kTracked});
  EXPECT_DOUBLE_EQ(snapshot.Find(300, "front", "a")->u_px, 300.0);
  EXPECT_EQ(snapshot.Find(300, "front", "a")->status, TrackStatus::kTracked);
  EXPECT_NE(snapshot.Find(303, "front", "a"), nullptr);
  EXPECT_EQ(snapshot.Find(1000, "left", "c"), nullptr);
  EXPECT_EQ(snapshot.size(), 400u);
  EXPECT_EQ(t.size(), 399u);
  EXPECT_FALSE(snapshot == t);
  EXPECT_FALSE(snapshot.SharesFrame(t, 300));
  EXPECT_TRUE(snapshot.SharesFrame(t, 297));  // same chunk, untouched frame
  EXPECT_TRUE(snapshot.SharesFrame(t, 30));   // another chunk
  EXPECT_EQ(t.Find(303, "front", "b"), nullptr);
  const std::vector<int> frames = t.Frames();
  EXPECT_EQ(std::count(frames.begin(), frames.end(), 303), 0);
  EXPECT_EQ(t.FrameCount(), 1001);
  EXPECT_EQ(snapshot.FrameCount(), 598);
  EXPECT_EQ(t.Views(), (std::vector<std::string>{"front", "left"}));
  Tracks2D rebuilt;
  for (const Observation& o : t.All()) rebuilt.Set(o);
  EXPECT_TRUE(rebuilt == t);
  EXPECT_FALSE(rebuilt.SharesFrame(t, 0));
  Tracks2D empty = t;
  for (const Observation& o : t.All()) empty.Erase(o.frame, o.view, o.marker);
  EXPECT_TRUE(empty.empty());
  EXPECT_EQ(empty.FrameCount(), 0);
  EXPECT_TRUE(empty == Tracks2D());
  EXPECT_EQ(t.size(), 399u);
  EXPECT_THROW(t.Set({-1, "front", "a", 0, 0, TrackStatus::kTracked}), InputError);
}
