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
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <QAction>
#include <QApplication>
#include <QComboBox>
#include <QDialog>
#include <QDialogButtonBox>
#include <QInputDialog>
#include <QLineEdit>
#include <QListView>
#include <QProgressDialog>
#include <QPushButton>
#include <QSpinBox>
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
#include "mirrorcap/trajectories/frame_review.h"
#include "mirrorcap/ui/main_window.h"
#include "mirrorcap/ui/new_session_dialog.h"
#include "mirrorcap/ui/presenter.h"
#include "mirrorcap/ui/shortcuts.h"
#include "mirrorcap/ui/widgets.h"
#include "test_util.h"
#include "ui_test_util.h"

namespace fs = std::filesystem;
using namespace mirrorcap;
using namespace mirrorcap::ui;

namespace {

using ui_test::App;
using ui_test::FixtureSession;
using ui_test::FreshSession;

class Gui : public ::testing::Test {
 protected:
  void SetUp() override {
    App();
    dir_ = FreshSession(::testing::UnitTest::GetInstance()->current_test_info()->name());
    ui_test::ShowWindowOnSession(&window_, dir_);
    if (HasFatalFailure()) return;
    p_ = window_->presenter();
  }
  void TearDown() override { window_.reset(); }

  void Key(Qt::Key key, Qt::KeyboardModifiers mods = Qt::NoModifier) {
    if (!window_->isActiveWindow()) {  // a closed dialog was the active window
      window_->activateWindow();
      QTest::qWaitForWindowActive(window_.get(), 1000);
    }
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

  // N / Shift+N follow the review list's frames and the frames with a likely label swap.
  std::set<int> review_frames;
  for (const ReviewItem& r : ReviewList(p_->tracks())) review_frames.insert(r.frame);
  for (int f = p_->FirstFrame(); f <= p_->LastFrame(); ++f)
    for (const auto& s : FrameWindingSuspects(p_->tracks().AtFrame(f), "front", {"left", "right"}))
      if (!s.empty()) review_frames.insert(f);
  review_frames.erase(0);  // N starts after the current frame
  const std::vector<int> flagged(review_frames.begin(), review_frames.end());
  ASSERT_GE(flagged.size(), 2u);
  Key(Qt::Key_N);
  EXPECT_EQ(p_->frame(), flagged[0]);
  Key(Qt::Key_N);
  EXPECT_EQ(p_->frame(), flagged[1]);
  Key(Qt::Key_N, Qt::ShiftModifier);
  EXPECT_EQ(p_->frame(), flagged[0]);
  int at_frame = p_->SwapSuspectsAt(flagged[0]);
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
  // Per-marker marks: each marker's re-tracked frames are among the run's, and together they
  // are all of them.
  std::set<int> union_frames;
  for (const std::string& l : p_->labels())
    for (int f : p_->RetrackedFrames(l)) {
      EXPECT_TRUE(std::binary_search(p_->RetrackedFrames().begin(), p_->RetrackedFrames().end(), f));
      union_frames.insert(f);
    }
  EXPECT_EQ(std::vector<int>(union_frames.begin(), union_frames.end()), p_->RetrackedFrames());
  EXPECT_FALSE(p_->RetrackedFrames().empty());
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

// The modal-looking dialogs driven like a person would: open them by key, fill the fields,
// press OK. Each answer lands in the session as one step.
template <typename T>
T* WaitForDialog(QWidget* window, const char* name) {
  // Null (and the caller's ASSERT fails) when it does not show within 3 s.
  for (int waited_ms = 0; waited_ms < 3000; waited_ms += 10) {
    T* d = window->findChild<T*>(name);
    if (d && d->isVisible()) return d;
    QTest::qWait(10);
  }
  ADD_FAILURE() << "no visible " << name;
  return nullptr;
}
void ClickOk(QDialog* d) {
  auto* box = d->findChild<QDialogButtonBox*>();
  ASSERT_NE(box, nullptr);
  QPushButton* ok = box->button(QDialogButtonBox::Ok);
  ASSERT_NE(ok, nullptr);
  QTest::mouseClick(ok, Qt::LeftButton);
  QApplication::processEvents();
}
void TypeInto(QWidget* edit, const QString& text) {
  edit->setFocus();
  QTest::keyClick(edit, Qt::Key_A, Qt::ControlModifier);  // select all, then type over it
  QTest::keyClick(edit, Qt::Key_Backspace);
  QTest::keyClicks(edit, text);
}

TEST_F(Gui, RelabelMergeSwapFillThroughTheirDialogs) {
  WaitForImage();
  // Relabel (R): type the new label, OK.
  const std::string r = FrontMarker(2);
  p_->Select(r);
  Key(Qt::Key_R);
  auto* relabel = WaitForDialog<QInputDialog>(window_.get(), "relabel_dialog");
  ASSERT_NE(relabel, nullptr);
  auto* edit = relabel->findChild<QLineEdit*>();
  ASSERT_NE(edit, nullptr);
  EXPECT_EQ(edit->text().toStdString(), r);  // offered as it is
  TypeInto(edit, "cheek_L");
  ClickOk(relabel);
  EXPECT_EQ(p_->selected(), "cheek_L");
  EXPECT_LT(window_->marker_model()->RowOf(r), 0);
  ExpectDiskMatchesModel();

  // Swap (S): the other marker in the combo box, frames typed into the spin boxes.
  const std::string a = FrontMarker(5), b = FrontMarker(6);
  const Observation a2 = *Row(2, "front", a), b2 = *Row(2, "front", b);
  const Observation a7 = *Row(7, "front", a);
  p_->Select(a);
  Key(Qt::Key_S);
  auto* swap = WaitForDialog<QDialog>(window_.get(), "swap_dialog");
  ASSERT_NE(swap, nullptr);
  auto* with = swap->findChild<QComboBox*>("marker");
  ASSERT_GE(with->findText(QString::fromStdString(b)), 0);
  with->setCurrentIndex(with->findText(QString::fromStdString(b)));
  TypeInto(swap->findChild<QSpinBox*>("from"), "1");
  TypeInto(swap->findChild<QSpinBox*>("to"), "4");
  ClickOk(swap);
  EXPECT_DOUBLE_EQ(Row(2, "front", a)->u_px, b2.u_px);
  EXPECT_DOUBLE_EQ(Row(2, "front", b)->u_px, a2.u_px);
  EXPECT_DOUBLE_EQ(Row(7, "front", a)->u_px, a7.u_px);  // outside the range: unchanged
  ExpectDiskMatchesModel();

  // Merge (M): absorb another marker in every view.
  const std::string keep = FrontMarker(10), absorbed = FrontMarker(11);
  p_->Select(keep);
  Key(Qt::Key_M);
  auto* merge = WaitForDialog<QDialog>(window_.get(), "merge_dialog");
  ASSERT_NE(merge, nullptr);
  auto* other = merge->findChild<QComboBox*>("marker");
  other->setCurrentIndex(other->findText(QString::fromStdString(absorbed)));
  merge->findChild<QComboBox*>("scope")->setCurrentIndex(0);
  ClickOk(merge);
  const auto& labels = p_->labels();
  EXPECT_EQ(std::find(labels.begin(), labels.end(), absorbed), labels.end());
  ExpectDiskMatchesModel();

  // Fill (F): an occluded interior row of the selected marker, spline, only that marker.
  const std::string f = FrontMarker(9);
  p_->SetFrame(5);
  p_->Select(f);
  Key(Qt::Key_O);
  ASSERT_EQ(p_->At(0, f)->status, TrackStatus::kOccluded);
  Key(Qt::Key_F);
  auto* fill = WaitForDialog<QDialog>(window_.get(), "fill_dialog");
  ASSERT_NE(fill, nullptr);
  fill->findChild<QComboBox*>("method")->setCurrentIndex(1);
  TypeInto(fill->findChild<QSpinBox*>("max_gap"), "3");
  fill->findChild<QComboBox*>("scope")->setCurrentIndex(1);
  ClickOk(fill);
  EXPECT_EQ(p_->At(0, f)->status, TrackStatus::kInterpolated);
  EXPECT_EQ(p_->session()->model().undo_stack().back().kind, EditKind::kFillGaps);
  ExpectDiskMatchesModel();

  // Cancel changes nothing.
  const size_t steps = p_->session()->model().undo_stack().size();
  Key(Qt::Key_M);
  auto* cancelled = WaitForDialog<QDialog>(window_.get(), "merge_dialog");
  ASSERT_NE(cancelled, nullptr);
  QTest::keyClick(cancelled, Qt::Key_Escape);
  QApplication::processEvents();
  EXPECT_EQ(p_->session()->model().undo_stack().size(), steps);
  EXPECT_EQ(steps, 5u);  // relabel, swap, merge, occlude, fill
}

// The residual column and lane come from the core (frame_review.h), follow edits, and a label
// swap in a mirror view is flagged in the table and by N.
TEST_F(Gui, ResidualsAndSwapSuspectsFollowEdits) {
  WaitForImage();
  ASSERT_NE(p_->rig(), nullptr);
  const auto core = FrameResiduals(*p_->rig(), p_->tracks().AtFrame(0), p_->labels());
  MarkerTableModel* table = window_->marker_model();
  const int views = int(p_->layout().views.size());
  const int res_col = views + 1;
  EXPECT_EQ(table->headerData(res_col, Qt::Horizontal, Qt::DisplayRole).toString(), "res. px");
  int with_residual = 0;
  for (const MarkerResidual& r : core) {
    const double shown = table->data(table->index(table->RowOf(r.marker), res_col), Qt::UserRole).toDouble();
    if (std::isfinite(r.worst_px)) {
      ++with_residual;
      EXPECT_NEAR(shown, r.worst_px, 1e-9) << r.marker;
    } else {
      EXPECT_TRUE(std::isnan(shown)) << r.marker;
    }
  }
  EXPECT_GT(with_residual, 40);
  EXPECT_NEAR(p_->WorstResidualAt(0), WorstResidualPx(core), 1e-9);
  // The background pass fills every frame's lane value.
  QTRY_VERIFY_WITH_TIMEOUT(p_->ResidualKnownAt(p_->LastFrame()), 5000);
  for (int f = p_->FirstFrame(); f <= p_->LastFrame(); ++f) EXPECT_TRUE(p_->ResidualKnownAt(f)) << f;

  // A 4 px move (vertical) in the left mirror shows at once in that marker's residual.
  const int left = p_->layout().ViewIndex("left");
  ASSERT_GE(left, 0);
  std::string m;
  for (const MarkerResidual& r : core)
    if (std::isfinite(r.worst_px) && r.worst_px < 0.5 && p_->At(left, r.marker) &&
        HasPosition(p_->At(left, r.marker)->status) && p_->At(0, r.marker) &&
        HasPosition(p_->At(0, r.marker)->status)) {
      m = r.marker;
      break;
    }
  ASSERT_FALSE(m.empty());
  const Observation* o = p_->At(left, m);
  // Across the (roughly horizontal) epipolar curves: a depth change cannot absorb it.
  ASSERT_TRUE(p_->Move(left, m, QPointF(o->u_px, o->v_px + 4)));
  EXPECT_GT(p_->ResidualPx(m), 1.0);
  EXPECT_GT(table->data(table->index(table->RowOf(m), res_col), Qt::UserRole).toDouble(), 1.0);
  EXPECT_GE(p_->WorstResidualAt(0), p_->ResidualPx(m));
  Key(Qt::Key_Z, Qt::ControlModifier);
  EXPECT_LT(p_->ResidualPx(m), 0.5);

  // Swap two neighbouring markers in the left mirror at frame 0: both are suspects there.
  std::string a, b;
  double best = 1e18;
  const auto& l = p_->labels();
  for (size_t i = 0; i < l.size(); ++i)
    for (size_t j = i + 1; j < l.size(); ++j) {
      const Observation *oi = p_->At(left, l[i]), *oj = p_->At(left, l[j]);
      const Observation *fi = p_->At(0, l[i]), *fj = p_->At(0, l[j]);
      if (!oi || !oj || !fi || !fj || !HasPosition(oi->status) || !HasPosition(oj->status) ||
          !HasPosition(fi->status) || !HasPosition(fj->status) || p_->SwapSuspect(left, l[i]) ||
          p_->SwapSuspect(left, l[j]))
        continue;
      const double d = std::hypot(oi->u_px - oj->u_px, oi->v_px - oj->v_px);
      if (d < best) best = d, a = l[i], b = l[j];
    }
  ASSERT_FALSE(a.empty());
  EXPECT_FALSE(p_->SwapSuspect(left, a));
  EXPECT_FALSE(p_->SwapSuspect(left, b));
  // (The fixture's automatic pass has one real mis-association in the left mirror at frame 0:
  // its M09 there is the dot of the true M12, M09 itself faces away. It is flagged already.)
  const int before = p_->SwapSuspectsAt(0);
  EXPECT_GT(before, 0);
  ASSERT_TRUE(p_->Swap(left, a, b, 0, 0));
  EXPECT_TRUE(p_->SwapSuspect(left, a));
  EXPECT_TRUE(p_->SwapSuspect(left, b));
  EXPECT_GE(p_->SwapSuspectsAt(0), before + 2);
  EXPECT_TRUE(table->data(table->index(table->RowOf(a), left + 1), Qt::UserRole).toBool());
  EXPECT_TRUE(table->data(table->index(table->RowOf(a), left + 1), Qt::DisplayRole).toString().contains("⇄"));
  // Shift+N from frame 1 stops at frame 0 (no flagged observation there, likely swaps).
  EXPECT_EQ(p_->FlaggedAt(0), std::vector<int>(p_->FlaggedAt(0).size(), 0));
  p_->SetFrame(1);
  Key(Qt::Key_N, Qt::ShiftModifier);
  EXPECT_EQ(p_->frame(), 0);
  Key(Qt::Key_Z, Qt::ControlModifier);
  EXPECT_EQ(p_->SwapSuspectsAt(0), before);
  EXPECT_FALSE(p_->SwapSuspect(left, a));
}

// A take without a session: the dialog offers the layout and rig found with it, the operator
// picks the session folder, the track job runs on a worker and the new session opens.
TEST(UiNewSession, TracksATakeFromTheDialogAndOpensIt) {
  App();
  const QString take = QString::fromStdString(std::string(MIRRORCAP_SOURCE_DIR) + "/fixtures/data/face");
  const fs::path scratch = test_util::ScratchDir("ui_new_session");
  EXPECT_EQ(FindBesideTake(take).layout, take + "/layout.json");
  EXPECT_EQ(FindBesideTake(take).rig, take + "/rig_truth.json");
  EXPECT_EQ(DefaultSessionDir(take), QString::fromStdString(std::string(MIRRORCAP_SOURCE_DIR) + "/fixtures/data/face-session"));

  MainWindow w;
  w.resize(1400, 900);
  w.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
  EXPECT_FALSE(w.OpenPath(QString::fromStdString((scratch / "nothing-here").string()), true));
  ASSERT_TRUE(w.OpenPath(take, true));
  auto* d = WaitForDialog<NewSessionDialog>(&w, "new_session_dialog");
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->layout(), take + "/layout.json");  // offered
  EXPECT_EQ(d->rig(), take + "/rig_truth.json");
  // A session folder that exists and is not a session is refused before anything runs.
  TypeInto(d->session_edit(), QString::fromStdString(scratch.string()));
  EXPECT_FALSE(d->ok_button()->isEnabled());
  const QString session = QString::fromStdString((scratch / "take-session").string());
  TypeInto(d->session_edit(), session);
  EXPECT_TRUE(d->ok_button()->isEnabled());
  QSignalSpy finished(&w, &MainWindow::trackJobFinished);
  QTest::mouseClick(d->ok_button(), Qt::LeftButton);
  EXPECT_TRUE(w.TrackJobRunning());
  ASSERT_NE(w.track_progress(), nullptr);
  ASSERT_TRUE(finished.wait(60000));
  EXPECT_EQ(finished.takeFirst().at(0).toString().toStdString(), "");
  ASSERT_TRUE(w.presenter()->IsOpen());
  EXPECT_EQ(w.presenter()->SessionName(), "take-session");
  EXPECT_TRUE(w.windowTitle().startsWith("take-session"));
  EXPECT_NE(w.presenter()->rig(), nullptr);
  EXPECT_EQ(w.presenter()->labels().size(), 60u);
  // The same session the CLI writes (the same job).
  const SessionData written = LoadSession(session.toStdString());
  EXPECT_TRUE(written.tracks == LoadSession(FixtureSession()).tracks);

  // Cancelled through the progress dialog: nothing is written.
  const QString cancelled = QString::fromStdString((scratch / "cancelled-session").string());
  ASSERT_TRUE(w.StartTrackJob(take, take + "/layout.json", take + "/rig_truth.json", cancelled, "face"));
  QPushButton* cancel = w.track_progress()->findChild<QPushButton*>();
  ASSERT_NE(cancel, nullptr);
  QTest::mouseClick(cancel, Qt::LeftButton);
  ASSERT_TRUE(finished.wait(60000));
  EXPECT_FALSE(finished.takeFirst().at(0).toString().isEmpty());
  EXPECT_FALSE(fs::exists(cancelled.toStdString() + "/session.json"));
  EXPECT_EQ(w.presenter()->SessionName(), "take-session");  // the open one stays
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
