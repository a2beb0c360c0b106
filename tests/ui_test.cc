// The operator application (ui/) driven through its real widgets on Qt's offscreen platform:
// keys through the shortcut table, simulated mouse events on the view panes and the marker
// table. After every correction the session folder on disk (LoadSession after Flush) holds
// exactly what the correction model says. Plus a SIGKILL of a running mirrorcap-gui process.

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <QAction>
#include <QApplication>
#include <QListView>
#include <QProgressBar>
#include <QSlider>
#include <QStatusBar>
#include <QWheelEvent>
#include <QSignalSpy>
#include <QStandardPaths>
#include <QTableView>
#include <QTest>

#include "mirrorcap/jobs/review.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/ui/main_window.h"
#include "mirrorcap/ui/presenter.h"
#include "mirrorcap/ui/shortcuts.h"
#include "mirrorcap/ui/widgets.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace mirrorcap;
using namespace mirrorcap::ui;

namespace {

QApplication* App() {
  static QApplication* app = [] {
    qputenv("QT_QPA_PLATFORM", "offscreen");
    QStandardPaths::setTestModeEnabled(true);  // recent sessions etc. kept out of ~/.config
    static int argc = 1;
    static char name[] = "ui_test";
    static char* argv[] = {name, nullptr};
    auto* a = new QApplication(argc, argv);
    QApplication::setOrganizationName("MirrorCapTest");
    QApplication::setApplicationName("ui_test");
    ApplyTheme();
    return a;
  }();
  return app;
}

// The bundled face take tracked once per test program into build/test_tmp, then copied per test.
fs::path FixtureSession() {
  static const fs::path dir = [] {
    const fs::path d = test_util::ScratchDir("ui_fixture_session") / "face";
    const std::string src = std::string(MIRRORCAP_SOURCE_DIR) + "/fixtures/data/face";
    const auto r = test_util::Shell(test_util::MirrorcapBinary() + " track --input " + src +
                                    " --layout " + src + "/layout.json --rig " + src +
                                    "/rig_truth.json --session " + d.string() + " --quiet");
    EXPECT_EQ(r.code, 0) << r.out;
    return d;
  }();
  return dir;
}

fs::path FreshSession(const std::string& name) {
  const fs::path dir = test_util::ScratchDir("ui_" + name) / "take01";
  fs::copy(FixtureSession(), dir, fs::copy_options::recursive);
  return dir;
}

class Gui : public ::testing::Test {
 protected:
  void SetUp() override {
    App();
    dir_ = FreshSession(::testing::UnitTest::GetInstance()->current_test_info()->name());
    window_ = std::make_unique<MainWindow>();
    window_->resize(1600, 960);
    window_->show();
    ASSERT_TRUE(QTest::qWaitForWindowExposed(window_.get()));
    window_->activateWindow();
    ASSERT_TRUE(window_->OpenSession(QString::fromStdString(dir_.string()), true));
    p_ = window_->presenter();
    QApplication::processEvents();
  }
  void TearDown() override { window_.reset(); }

  void Key(Qt::Key key, Qt::KeyboardModifiers mods = Qt::NoModifier) {
    QTest::keyClick(window_.get(), key, mods);
    QApplication::processEvents();
  }
  ViewPane* Pane(int view) { return window_->panes()[view]; }
  const Observation* Row(int frame, const std::string& view, const std::string& marker) {
    return p_->tracks().Find(frame, view, marker);
  }
  // The session folder holds what the model says: the replayed state, labels, history and
  // the derived tracks2d.csv.
  void ExpectDiskMatchesModel() {
    p_->session()->Flush();
    const SessionData d = LoadSession(dir_);
    const CorrectionModel& m = p_->session()->model();
    EXPECT_TRUE(d.tracks == m.tracks());
    EXPECT_EQ(d.labels, m.labels());
    EXPECT_EQ(d.undo.size(), m.undo_stack().size());
    EXPECT_EQ(d.redo.size(), m.redo_stack().size());
    EXPECT_EQ(test_util::ReadFile(dir_ / "tracks2d.csv"), Tracks2DToCsv(m.tracks()));
  }
  void WaitForImage() {
    QTRY_VERIFY_WITH_TIMEOUT(p_->image_frame() == p_->frame(), 5000);
  }
  // A marker with a position in view 0 (front) at the current frame.
  std::string FrontMarker(int nth = 0) {
    for (const std::string& l : p_->labels()) {
      const Observation* o = p_->At(0, l);
      if (o && HasPosition(o->status) && nth-- == 0) return l;
    }
    return {};
  }
  void MouseMove(QWidget* w, QPoint pos, Qt::MouseButtons buttons) {
    QMouseEvent e(QEvent::MouseMove, QPointF(pos), QPointF(w->mapToGlobal(pos)), Qt::NoButton,
                  buttons, Qt::NoModifier);
    QApplication::sendEvent(w, &e);
  }

  fs::path dir_;
  std::unique_ptr<MainWindow> window_;
  SessionPresenter* p_ = nullptr;
};

TEST(UiShortcuts, OneKeyPerActionInAContext) {
  App();
  EXPECT_TRUE(ShortcutConflicts(ShortcutTable()).empty())
      << ShortcutConflicts(ShortcutTable()).front().toStdString();
  // The check itself finds a clash (in another spelling of the same key).
  std::vector<ShortcutSpec> clash = ShortcutTable();
  clash.push_back({"extra", "window", "X", "a second undo", {"ctrl+z"}});
  const auto conflicts = ShortcutConflicts(clash);
  ASSERT_EQ(conflicts.size(), 1u);
  EXPECT_NE(conflicts[0].indexOf("undo"), -1);
  // Another context may reuse a key.
  clash.back().context = "dialog";
  EXPECT_TRUE(ShortcutConflicts(clash).empty());
  // The window has an action, with its keys, for every row.
  MainWindow w;
  for (const ShortcutSpec& s : ShortcutTable()) {
    ASSERT_NE(w.action(s.id), nullptr) << s.id;
    EXPECT_EQ(w.action(s.id)->shortcuts().size(), int(s.keys.size())) << s.id;
  }
}

TEST_F(Gui, OpensTheFixtureAndStepsFramesWithKeys) {
  EXPECT_TRUE(window_->windowTitle().contains("take01"));
  EXPECT_TRUE(window_->windowTitle().contains("frame 0"));
  ASSERT_EQ(window_->panes().size(), 3u);
  EXPECT_EQ(p_->LastFrame(), 11);
  EXPECT_EQ(p_->active_view(), 0);  // front
  WaitForImage();
  Key(Qt::Key_Right);
  EXPECT_EQ(p_->frame(), 1);
  EXPECT_TRUE(window_->windowTitle().contains("frame 1"));
  WaitForImage();  // through the frame loader and its cache
  Key(Qt::Key_Left);
  EXPECT_EQ(p_->frame(), 0);
  Key(Qt::Key_Left);
  EXPECT_EQ(p_->frame(), 0);  // clamped
  Key(Qt::Key_End);
  EXPECT_EQ(p_->frame(), 11);
  Key(Qt::Key_Home);
  EXPECT_EQ(p_->frame(), 0);
  Key(Qt::Key_PageDown);
  EXPECT_EQ(p_->frame(), 10);
  Key(Qt::Key_PageUp);
  EXPECT_EQ(p_->frame(), 0);
  EXPECT_EQ(window_->timeline()->slider()->value(), 0);

  // N / Shift+N follow the review list's frames.
  std::vector<int> flagged;
  for (const ReviewItem& r : ReviewList(p_->tracks()))
    if (flagged.empty() || flagged.back() != r.frame) flagged.push_back(r.frame);
  ASSERT_GE(flagged.size(), 2u);
  Key(Qt::Key_N);
  EXPECT_EQ(p_->frame(), flagged[0]);
  Key(Qt::Key_N);
  EXPECT_EQ(p_->frame(), flagged[1]);
  Key(Qt::Key_N, Qt::ShiftModifier);
  EXPECT_EQ(p_->frame(), flagged[0]);
  int at_frame = 0;
  for (int c : p_->FlaggedAt(flagged[0])) at_frame += c;
  EXPECT_GT(at_frame, 0);
  EXPECT_EQ(p_->FlaggedTotal(), int(ReviewList(p_->tracks()).size()));

  // A click on the timeline lane jumps there.
  QWidget* lane = window_->timeline()->lane();
  const int x = int((5 + 0.5) * lane->width() / 12.0);
  QTest::mouseClick(lane, Qt::LeftButton, {}, QPoint(x, lane->height() / 2));
  EXPECT_EQ(p_->frame(), 5);

  // The help overlay.
  Key(Qt::Key_Question);
  EXPECT_TRUE(window_->help_overlay()->isVisible());
  Key(Qt::Key_Escape);
  EXPECT_FALSE(window_->help_overlay()->isVisible());
}

TEST_F(Gui, SelectsByTabByClickAndFromTheTable) {
  Key(Qt::Key_Tab);
  const std::string first = FrontMarker(0);
  EXPECT_EQ(p_->selected(), first);
  Key(Qt::Key_Tab);
  EXPECT_EQ(p_->selected(), FrontMarker(1));
  Key(Qt::Key_Backtab, Qt::ShiftModifier);
  EXPECT_EQ(p_->selected(), first);
  // The table follows.
  QTableView* table = window_->marker_table();
  EXPECT_EQ(table->currentIndex().row(), window_->marker_model()->RowOf(first));

  // Tab in a mirror view skips markers it does not see there.
  Key(Qt::Key_2);
  EXPECT_EQ(p_->active_view(), 1);
  Key(Qt::Key_Tab);
  const Observation* o = p_->At(1, p_->selected());
  ASSERT_NE(o, nullptr);
  EXPECT_TRUE(HasPosition(o->status));

  // A click on a marker in a pane selects it and makes that pane active.
  const std::string m = FrontMarker(7);
  const Observation* r = p_->At(0, m);
  const QPoint at = Pane(0)->ToWidget({r->u_px, r->v_px}).toPoint();
  QTest::mouseClick(Pane(0), Qt::LeftButton, {}, at);
  EXPECT_EQ(p_->selected(), m);
  EXPECT_EQ(p_->active_view(), 0);
  EXPECT_EQ(table->currentIndex().row(), window_->marker_model()->RowOf(m));

  // A click on a table row selects that marker.
  const int row = window_->marker_model()->RowOf(FrontMarker(12));
  table->scrollTo(window_->marker_model()->index(row, 0));
  const QRect cell = table->visualRect(window_->marker_model()->index(row, 0));
  QTest::mouseClick(table->viewport(), Qt::LeftButton, {}, cell.center());
  EXPECT_EQ(p_->selected(), FrontMarker(12));

  // A click on empty space clears the selection (the marker has a position there).
  QTest::mouseClick(Pane(0), Qt::LeftButton, {}, QPoint(5, Pane(0)->height() - 5));
  EXPECT_EQ(p_->selected(), "");
}

TEST_F(Gui, DragMovesAMarkerAndUndoRedoRestoreIt) {
  const std::string m = FrontMarker(3);
  const Observation before = *p_->At(0, m);
  ViewPane* pane = Pane(0);
  const QPoint press = pane->ToWidget({before.u_px, before.v_px}).toPoint();
  const QPoint release = press + QPoint(30, 12);
  const QPointF img0 = pane->ToImage(press), img1 = pane->ToImage(release);
  QTest::mousePress(pane, Qt::LeftButton, {}, press);
  MouseMove(pane, press + QPoint(10, 4), Qt::LeftButton);
  MouseMove(pane, release, Qt::LeftButton);
  QTest::mouseRelease(pane, Qt::LeftButton, {}, release);
  const Observation* after = p_->At(0, m);
  ASSERT_NE(after, nullptr);
  EXPECT_EQ(after->status, TrackStatus::kManual);
  EXPECT_NEAR(after->u_px, before.u_px + img1.x() - img0.x(), 1e-3);
  EXPECT_NEAR(after->v_px, before.v_px + img1.y() - img0.y(), 1e-3);
  EXPECT_GT(std::abs(after->u_px - before.u_px), 1.0);
  ASSERT_EQ(p_->session()->model().undo_stack().size(), 1u);
  EXPECT_EQ(window_->history_view()->model()->rowCount(), 1);
  ExpectDiskMatchesModel();

  Key(Qt::Key_Z, Qt::ControlModifier);
  EXPECT_EQ(p_->At(0, m)->status, before.status);
  EXPECT_DOUBLE_EQ(p_->At(0, m)->u_px, before.u_px);
  EXPECT_EQ(p_->session()->model().redo_stack().size(), 1u);
  EXPECT_EQ(window_->history_view()->model()->rowCount(), 1);  // the undone step, greyed
  ExpectDiskMatchesModel();
  Key(Qt::Key_Z, Qt::ControlModifier | Qt::ShiftModifier);
  EXPECT_EQ(p_->At(0, m)->status, TrackStatus::kManual);
  ExpectDiskMatchesModel();
  Key(Qt::Key_Z, Qt::ControlModifier);
  Key(Qt::Key_Y, Qt::ControlModifier);
  EXPECT_EQ(p_->At(0, m)->status, TrackStatus::kManual);
  EXPECT_EQ(p_->session()->model().undo_stack().size(), 1u);
  ExpectDiskMatchesModel();

  // Alt+arrows: 1 px, Alt+Shift+arrows 0.1 px, one move edit each.
  const Observation moved = *p_->At(0, m);
  Key(Qt::Key_Right, Qt::AltModifier);
  EXPECT_NEAR(p_->At(0, m)->u_px, moved.u_px + 1, 1e-4);
  Key(Qt::Key_Down, Qt::AltModifier | Qt::ShiftModifier);
  EXPECT_NEAR(p_->At(0, m)->v_px, moved.v_px + 0.1, 1e-4);
  EXPECT_EQ(p_->session()->model().undo_stack().size(), 3u);
  EXPECT_EQ(p_->frame(), 0);  // the arrows did not step frames
  ExpectDiskMatchesModel();
}

TEST_F(Gui, DeleteAddWithSnapOccludeAcceptRelabelMergeSwapFill) {
  WaitForImage();
  const std::string m = FrontMarker(4);
  const Observation orig = *p_->At(0, m);
  p_->Select(m);
  Key(Qt::Key_Delete);
  EXPECT_EQ(p_->At(0, m), nullptr);
  ExpectDiskMatchesModel();

  // Zoom in around the spot (wheel): the image point under the cursor stays put.
  ViewPane* pane = Pane(0);
  const QPointF spot = pane->ToWidget({orig.u_px, orig.v_px});
  for (int i = 0; i < 4; ++i) {
    QWheelEvent wheel(spot, pane->mapToGlobal(spot), QPoint(), QPoint(0, 120), Qt::NoButton,
                      Qt::NoModifier, Qt::NoScrollPhase, false);
    QApplication::sendEvent(pane, &wheel);
  }
  EXPECT_NEAR(pane->zoom(), std::pow(1.25, 4), 1e-9);
  const QPointF still = pane->ToImage(spot);
  EXPECT_NEAR(still.x(), orig.u_px, 1e-6);
  EXPECT_NEAR(still.y(), orig.v_px, 1e-6);
  // Click 2 px off the dot: the new row snaps to the detected centre.
  const QPointF w = pane->ToWidget({orig.u_px + 2.0, orig.v_px - 1.5});
  QTest::mouseClick(pane, Qt::LeftButton, {}, w.toPoint());
  const Observation* added = p_->At(0, m);
  ASSERT_NE(added, nullptr) << p_->selected() << ": " << window_->statusBar()->currentMessage().toStdString();
  EXPECT_EQ(added->status, TrackStatus::kManual);
  EXPECT_LT(std::hypot(added->u_px - orig.u_px, added->v_px - orig.v_px), 0.3);
  ExpectDiskMatchesModel();
  // With Shift it lands where clicked.
  Key(Qt::Key_Delete);
  const QPoint click = pane->ToWidget({orig.u_px + 2.0, orig.v_px - 1.5}).toPoint();
  const QPointF click_img = pane->ToImage(click);
  QTest::mouseClick(pane, Qt::LeftButton, Qt::ShiftModifier, click);
  ASSERT_NE(p_->At(0, m), nullptr);
  EXPECT_NEAR(p_->At(0, m)->u_px, click_img.x(), 1e-3);
  EXPECT_NEAR(p_->At(0, m)->v_px, click_img.y(), 1e-3);
  ExpectDiskMatchesModel();

  // Occlude, then fill gaps: an interior occluded row becomes interpolated.
  const std::string f = FrontMarker(9);
  p_->SetFrame(5);
  p_->Select(f);
  ASSERT_NE(p_->At(0, f), nullptr);
  Key(Qt::Key_O);
  EXPECT_EQ(p_->At(0, f)->status, TrackStatus::kOccluded);
  ExpectDiskMatchesModel();
  EXPECT_TRUE(window_->Fill(false, 10, true));
  EXPECT_EQ(p_->At(0, f)->status, TrackStatus::kInterpolated);
  ExpectDiskMatchesModel();

  // Accept a flagged observation (Enter).
  const std::vector<ReviewItem> review = ReviewList(p_->tracks());
  const auto flagged = std::find_if(review.begin(), review.end(),
                                    [](const ReviewItem& r) { return r.has_position; });
  ASSERT_NE(flagged, review.end());
  p_->SetFrame(flagged->frame);
  p_->SetActiveView(p_->layout().ViewIndex(flagged->view));
  p_->Select(flagged->marker);
  Key(Qt::Key_Return);
  EXPECT_EQ(Row(flagged->frame, flagged->view, flagged->marker)->status, TrackStatus::kManual);
  ExpectDiskMatchesModel();

  // Delete the whole track in the active view (Shift+Delete).
  p_->SetActiveView(0);
  const std::string t = FrontMarker(20);
  p_->Select(t);
  Key(Qt::Key_Delete, Qt::ShiftModifier);
  for (int fr = 0; fr <= 11; ++fr) EXPECT_EQ(Row(fr, "front", t), nullptr) << fr;
  ExpectDiskMatchesModel();

  // Relabel: the selection follows; the table shows the new label.
  const std::string r = FrontMarker(2);
  p_->Select(r);
  EXPECT_TRUE(window_->RelabelSelected("brow_L"));
  EXPECT_EQ(p_->selected(), "brow_L");
  EXPECT_GE(window_->marker_model()->RowOf("brow_L"), 0);
  EXPECT_LT(window_->marker_model()->RowOf(r), 0);
  EXPECT_FALSE(window_->RelabelSelected("has space"));  // refused, nothing recorded
  ExpectDiskMatchesModel();

  // Swap two markers in the front view over frames 3..6.
  const std::string a = FrontMarker(5), b = FrontMarker(6);
  const Observation a4 = *Row(4, "front", a), b4 = *Row(4, "front", b);
  p_->Select(a);
  EXPECT_TRUE(window_->SwapSelected(QString::fromStdString(b), 3, 6));
  EXPECT_DOUBLE_EQ(Row(4, "front", a)->u_px, b4.u_px);
  EXPECT_DOUBLE_EQ(Row(4, "front", b)->u_px, a4.u_px);
  ExpectDiskMatchesModel();

  // Merge: the absorbed marker leaves the list.
  const std::string keep = FrontMarker(10), absorbed = FrontMarker(11);
  p_->Select(keep);
  EXPECT_TRUE(window_->MergeIntoSelected(QString::fromStdString(absorbed), false));
  const auto& labels = p_->labels();
  EXPECT_EQ(std::find(labels.begin(), labels.end(), absorbed), labels.end());
  ExpectDiskMatchesModel();

  // Every one was one undo step; undo them all through the keys.
  const size_t steps = p_->session()->model().undo_stack().size();
  EXPECT_EQ(steps, 11u);
  EXPECT_EQ(window_->history_view()->model()->rowCount(), int(steps));
  for (size_t i = 0; i < steps; ++i) Key(Qt::Key_Z, Qt::ControlModifier);
  EXPECT_TRUE(p_->tracks() == LoadTracks2D(dir_ / "tracks2d.base.csv"));
  ExpectDiskMatchesModel();
}

TEST_F(Gui, RetracksForwardOnAWorkerAndCancelsHalfway) {
  // A keyframe at frame 2, then T: re-track forward from there.
  const std::string m = FrontMarker(1);
  p_->SetFrame(2);
  const Observation* o = p_->At(0, m);
  ASSERT_NE(o, nullptr);
  ASSERT_TRUE(p_->Move(0, m, QPointF(o->u_px + 0.6, o->v_px)));
  QSignalSpy finished(p_, &SessionPresenter::retrackFinished);
  Key(Qt::Key_T);
  EXPECT_EQ(p_->job_state(), SessionPresenter::JobState::kRunning);
  EXPECT_FALSE(p_->Move(0, m, QPointF(1, 1)));  // refused while it runs
  ASSERT_TRUE(finished.wait(30000));
  EXPECT_EQ(p_->job_state(), SessionPresenter::JobState::kIdle);
  const QString message = finished.takeFirst().at(0).toString();
  EXPECT_TRUE(message.startsWith("re-track forward: ")) << message.toStdString();
  EXPECT_FALSE(message.contains("failed")) << message.toStdString();
  EXPECT_EQ(p_->At(0, m)->status, TrackStatus::kManual);  // the keyframe stays
  ExpectDiskMatchesModel();

  // Cancel one halfway: slowed down, cancelled (Esc) after its first frame.
  p_->SetFrame(0);
  p_->SetRetrackFrameDelayForTesting(300);
  const size_t steps = p_->session()->model().undo_stack().size();
  QSignalSpy progress(p_, &SessionPresenter::retrackProgress);
  Key(Qt::Key_T);
  QTRY_VERIFY_WITH_TIMEOUT(!progress.isEmpty() && progress.last().at(0).toInt() >= 1, 10000);
  EXPECT_EQ(progress.last().at(1).toInt(), 11);
  EXPECT_TRUE(window_->job_progress()->maximum() == 11 || window_->job_progress()->maximum() == 0);
  Key(Qt::Key_Escape);
  ASSERT_TRUE(finished.wait(30000));
  const QString cancelled = finished.takeFirst().at(0).toString();
  EXPECT_TRUE(cancelled.contains("cancelled")) << cancelled.toStdString();
  // What it finished is kept as one step (or nothing changed): never past the frames it did.
  EXPECT_LE(p_->session()->model().undo_stack().size(), steps + 1);
  for (int f : p_->RetrackedFrames()) EXPECT_LE(f, 4);
  ExpectDiskMatchesModel();
}

// A GUI process killed with SIGKILL loses no acknowledged edit.
TEST(UiCrash, KillAndReopenKeepsEveryAcknowledgedEdit) {
  const fs::path dir = FreshSession("kill");
  int out[2];
  ASSERT_EQ(::pipe(out), 0);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::dup2(out[1], 1);
    ::close(out[0]);
    ::setenv("QT_QPA_PLATFORM", "offscreen", 1);
    ::setenv("XDG_CONFIG_HOME", dir.parent_path().c_str(), 1);
    const std::string gui = std::string(MIRRORCAP_BINARY_DIR) + "/mirrorcap-gui";
    ::execl(gui.c_str(), gui.c_str(), dir.c_str(), "--selftest-moves", "40", (char*)nullptr);
    ::_exit(127);
  }
  ::close(out[1]);
  FILE* in = ::fdopen(out[0], "r");
  struct Ack {
    std::string marker;
    double u, v;
  };
  std::vector<Ack> acks;
  char line[512];
  while (acks.size() < 25 && std::fgets(line, sizeof line, in)) {
    int i;
    char marker[128];
    double u, v;
    if (std::sscanf(line, "ack %d %127s %lf %lf", &i, marker, &u, &v) == 4)
      acks.push_back({marker, u, v});
  }
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  std::fclose(in);
  ASSERT_EQ(acks.size(), 25u);
  EXPECT_TRUE(WIFSIGNALED(status));

  const SessionData d = LoadSession(dir);
  EXPECT_GE(d.undo.size(), acks.size());
  for (const Ack& a : acks) {
    const Observation* o = d.tracks.Find(0, "front", a.marker);
    ASSERT_NE(o, nullptr) << a.marker;
    EXPECT_EQ(o->status, TrackStatus::kManual) << a.marker;
    EXPECT_NEAR(o->u_px, a.u, 1e-4) << a.marker;
    EXPECT_NEAR(o->v_px, a.v, 1e-4) << a.marker;
  }
  // And the GUI opens it again with the edits.
  App();
  MainWindow w;
  ASSERT_TRUE(w.OpenSession(QString::fromStdString(dir.string()), true));
  EXPECT_GE(w.presenter()->session()->model().undo_stack().size(), acks.size());
  EXPECT_EQ(w.history_view()->model()->rowCount(),
            int(w.presenter()->session()->model().undo_stack().size()));
}

}  // namespace
