// The operator application's calibration mode (docs/gui.md), driven through its widgets on
// Qt's offscreen platform over the committed board take: the rig.json it writes is the one
// `build/mirrorcap calibrate` writes from the same frames and options (every number to 1e-9),
// also with frames left out; the corners of a frame drawn per view; the rig sketch orbits
// under the mouse; a cancel and bad input write nothing.

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <QLabel>
#include <QLineEdit>
#include <QMouseEvent>
#include <QPushButton>
#include <QSignalSpy>
#include <QTableWidget>
#include <QTest>

#include "mirrorcap/ui/calibrate_panel.h"
#include "mirrorcap/ui/image_tile.h"
#include "mirrorcap/ui/main_window.h"
#include "mirrorcap/ui/new_session_dialog.h"
#include "mirrorcap/ui/rig_sketch.h"
#include "test_util.h"
#include "ui_test_util.h"

namespace fs = std::filesystem;
using namespace mirrorcap;
using namespace mirrorcap::ui;

namespace {

const fs::path kBoards = fs::path(MIRRORCAP_SOURCE_DIR) / "fixtures" / "data" / "calib";
constexpr const char* kTarget = "chessboard:9x6:15";

nlohmann::json ReadJson(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

// Every number of `a` within 1e-9 (relative above 1) of `b`'s, everything else equal.
void ExpectSameJson(const nlohmann::json& a, const nlohmann::json& b, const std::string& at = "") {
  if (a.is_number() && b.is_number()) {
    const double x = a.get<double>(), y = b.get<double>();
    EXPECT_LE(std::abs(x - y), 1e-9 * std::max(1.0, std::abs(y))) << at << ": " << x << " vs " << y;
    return;
  }
  ASSERT_EQ(a.type(), b.type()) << at;
  if (a.is_object()) {
    ASSERT_EQ(a.size(), b.size()) << at << ": " << a.dump() << " vs " << b.dump();
    for (auto it = a.begin(); it != a.end(); ++it) {
      ASSERT_TRUE(b.contains(it.key())) << at << "." << it.key();
      ExpectSameJson(it.value(), b[it.key()], at + "." + it.key());
    }
  } else if (a.is_array()) {
    ASSERT_EQ(a.size(), b.size()) << at;
    for (size_t i = 0; i < a.size(); ++i) ExpectSameJson(a[i], b[i], at + "[" + std::to_string(i) + "]");
  } else {
    EXPECT_EQ(a, b) << at;
  }
}

class CalibrateMode : public ::testing::Test {
 protected:
  void SetUp() override {
    ui_test::App();
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    scratch_ = test_util::ScratchDir("ui_calibrate_" + name);
    panel_ = std::make_unique<CalibratePanel>();
    panel_->resize(1500, 900);
    panel_->show();
    QApplication::processEvents();
  }
  void TearDown() override { panel_.reset(); }

  // Clicks Calibrate and waits for the run to end; its error ("" when rig.json was written).
  QString ClickCalibrate() {
    QSignalSpy done(panel_.get(), &CalibratePanel::calibrationFinished);
    QTest::mouseClick(panel_->findChild<QPushButton*>("calibrate"), Qt::LeftButton);
    if (done.isEmpty() && !done.wait(120000)) return "timed out";
    return done.takeFirst().at(0).toString();
  }
  // The CLI's rig.json for the same frames and options.
  nlohmann::json CliRig(const std::string& extra) {
    const fs::path out = scratch_ / "rig_cli.json";
    const auto r = test_util::Shell(test_util::MirrorcapBinary() + " calibrate --input " +
                                    kBoards.string() + " --layout " + (kBoards / "layout.json").string() +
                                    " --target " + kTarget + " --out " + out.string() + extra);
    EXPECT_EQ(r.code, 0) << r.out;
    return ReadJson(out);
  }
  QString StatusOf(int frame) {
    auto* table = panel_->findChild<QTableWidget*>("calib_frames");
    for (int r = 0; r < table->rowCount(); ++r)
      if (table->item(r, 0)->text() == QString::number(frame))
        return table->item(r, table->columnCount() - 1)->text();
    return "no row";
  }
  void SetFixture(const fs::path& out) {
    panel_->SetInput(QString::fromStdString(kBoards.string()),
                     QString::fromStdString((kBoards / "layout.json").string()), kTarget,
                     QString::fromStdString(out.string()));
  }

  fs::path scratch_;
  std::unique_ptr<CalibratePanel> panel_;
};

TEST_F(CalibrateMode, WritesTheRigTheCliWrites) {
  const fs::path out = scratch_ / "rig_gui.json";
  SetFixture(out);
  ASSERT_EQ(ClickCalibrate(), "");
  ASSERT_TRUE(fs::exists(out));
  ExpectSameJson(ReadJson(out), CliRig(""));
  const QString text = panel_->result_text();
  EXPECT_TRUE(text.contains("RMS all")) << text.toStdString();
  EXPECT_TRUE(text.contains("view left: RMS")) << text.toStdString();
  EXPECT_TRUE(text.contains(QString::fromStdString("wrote " + out.string()))) << text.toStdString();
  EXPECT_EQ(panel_->Command().toStdString(),
            "mirrorcap calibrate --input " + kBoards.string() + " --layout " +
                (kBoards / "layout.json").string() + " --target " + kTarget + " --out " + out.string());
  // One row per frame of the take, each used (the fixture has no bad board).
  ASSERT_EQ(panel_->frame_rows(), 12);
  for (int f = 0; f < 12; ++f) EXPECT_EQ(StatusOf(f), "used") << f;
  EXPECT_FALSE(panel_->residual_tile()->image().isNull());
}

TEST_F(CalibrateMode, LeavingFramesOutIsTheCliExcludeFrames) {
  const fs::path out = scratch_ / "rig_gui.json";
  SetFixture(out);
  ASSERT_EQ(ClickCalibrate(), "");
  const nlohmann::json all = ReadJson(out);
  // Uncheck frame 3 with a click on its check box, frame 7 through the panel.
  auto* table = panel_->findChild<QTableWidget*>("calib_frames");
  table->scrollToTop();
  const QRect cell = table->visualRect(table->model()->index(3, 0));
  QTest::mouseClick(table->viewport(), Qt::LeftButton, {}, QPoint(cell.left() + 12, cell.center().y()));
  QApplication::processEvents();
  ASSERT_EQ(panel_->excluded_frames(), QList<int>{3}) << "the click did not uncheck frame 3";
  EXPECT_EQ(StatusOf(3), "left out of the next run");
  ASSERT_TRUE(panel_->SetFrameExcluded(7, true));
  EXPECT_EQ(panel_->findChild<QPushButton*>("calibrate")->text(), "Run again without 2 frames");
  ASSERT_EQ(ClickCalibrate(), "");
  const nlohmann::json some = ReadJson(out);
  ExpectSameJson(some, CliRig(" --exclude-frames 3,7"));
  EXPECT_EQ(some["frames_used"].get<int>(), all["frames_used"].get<int>() - 2);
  EXPECT_EQ(StatusOf(3), "left out");
  EXPECT_EQ(StatusOf(4), "used");
  EXPECT_TRUE(panel_->Command().endsWith("--exclude-frames 3,7")) << panel_->Command().toStdString();
  EXPECT_TRUE(panel_->result_text().contains("left out 2")) << panel_->result_text().toStdString();
  // Taking a frame back.
  ASSERT_TRUE(panel_->SetFrameExcluded(3, false));
  EXPECT_EQ(panel_->excluded_frames(), QList<int>{7});
}

TEST_F(CalibrateMode, DrawsEachViewsCornersOnTheFrame) {
  SetFixture(scratch_ / "rig.json");
  ASSERT_EQ(ClickCalibrate(), "");
  ASSERT_TRUE(panel_->ShowFrame(0));
  EXPECT_EQ(panel_->shown_frame(), 0);
  const QImage shown = panel_->corners_tile()->image();
  ASSERT_FALSE(shown.isNull());
  const QImage raw(QString::fromStdString((kBoards / "frame_0000.png").string()));
  ASSERT_EQ(shown.size(), raw.size());
  // The marks change the frame, and only a small part of it.
  int changed = 0;
  for (int y = 0; y < raw.height(); ++y)
    for (int x = 0; x < raw.width(); ++x) changed += shown.pixel(x, y) != raw.convertToFormat(QImage::Format_RGB32).pixel(x, y);
  EXPECT_GT(changed, 500);
  EXPECT_LT(changed, raw.width() * raw.height() / 10);
  EXPECT_FALSE(panel_->ShowFrame(99));
  // Selecting a row shows its frame.
  auto* table = panel_->findChild<QTableWidget*>("calib_frames");
  table->setFocus();
  table->setCurrentCell(5, 1);
  QApplication::processEvents();
  EXPECT_EQ(panel_->shown_frame(), 5);
}

TEST_F(CalibrateMode, RigSketchShowsTheRigAndOrbitsUnderTheMouse) {
  SetFixture(scratch_ / "rig.json");
  ASSERT_EQ(ClickCalibrate(), "");
  RigSketch* sketch = panel_->rig_sketch();
  ASSERT_TRUE(sketch->has_rig());
  EXPECT_EQ(sketch->mirrors_drawn(), 2);
  EXPECT_EQ(sketch->boards_drawn(), 12);
  sketch->resize(500, 400);
  const QImage before = sketch->grab().toImage();
  const double yaw = sketch->yaw_deg(), pitch = sketch->pitch_deg();
  // A drag 100 px right and 50 px down: turn and tilt.
  QMouseEvent press(QEvent::MouseButtonPress, QPointF(200, 200), QPointF(200, 200), Qt::LeftButton,
                    Qt::LeftButton, Qt::NoModifier);
  QApplication::sendEvent(sketch, &press);
  QMouseEvent move(QEvent::MouseMove, QPointF(300, 250), QPointF(300, 250), Qt::NoButton,
                   Qt::LeftButton, Qt::NoModifier);
  QApplication::sendEvent(sketch, &move);
  QMouseEvent release(QEvent::MouseButtonRelease, QPointF(300, 250), QPointF(300, 250),
                      Qt::LeftButton, Qt::NoButton, Qt::NoModifier);
  QApplication::sendEvent(sketch, &release);
  EXPECT_NEAR(sketch->yaw_deg(), yaw + 40, 1e-9);
  EXPECT_NEAR(sketch->pitch_deg(), pitch + 20, 1e-9);
  EXPECT_NE(sketch->grab().toImage(), before);
  QTest::mouseDClick(sketch, Qt::LeftButton, {}, QPoint(250, 200));
  EXPECT_NEAR(sketch->yaw_deg(), yaw, 1e-9);
  EXPECT_EQ(sketch->grab().toImage(), before);
}

TEST_F(CalibrateMode, CancelAndBadInputWriteNothing) {
  const fs::path out = scratch_ / "rig.json";
  SetFixture(out);
  QSignalSpy done(panel_.get(), &CalibratePanel::calibrationFinished);
  ASSERT_TRUE(panel_->Calibrate());
  EXPECT_TRUE(panel_->running());
  EXPECT_FALSE(panel_->Calibrate());  // one at a time
  panel_->Cancel();
  ASSERT_TRUE(done.wait(60000));
  EXPECT_EQ(done.takeLast().at(0).toString(), "cancelled");
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(panel_->result_text().contains("cancelled")) << panel_->result_text().toStdString();

  panel_->SetInput("/nonexistent/boards", "", kTarget, QString::fromStdString(out.string()));
  QString error = ClickCalibrate();
  EXPECT_TRUE(error.contains("/nonexistent/boards")) << error.toStdString();
  SetFixture(out);
  auto* target = panel_->findChild<QLineEdit*>("calib_target");
  target->setText("chessboard:9x6");
  error = ClickCalibrate();
  EXPECT_TRUE(error.contains("--target")) << error.toStdString();
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(panel_->result_text().startsWith(QStringLiteral("⚠"))) << panel_->result_text().toStdString();
}

}  // namespace

namespace {

// The mode from the window, before any session: the mode bar and Ctrl+5, the title, the
// session modes refused, and the rig it wrote offered to the next new session.
TEST(CalibrateModeInWindow, NeedsNoSessionAndOffersItsRigToTheNextOne) {
  ui_test::App();
  const fs::path scratch = test_util::ScratchDir("ui_calibrate_window");
  MainWindow window;
  window.resize(1600, 960);
  window.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&window));
  window.activateWindow();
  QApplication::processEvents();
  EXPECT_FALSE(window.action("mode_details")->isEnabled());
  EXPECT_TRUE(window.action("mode_calibrate")->isEnabled());
  QTest::keyClick(&window, Qt::Key_5, Qt::ControlModifier);
  QApplication::processEvents();
  ASSERT_EQ(window.mode(), MainWindow::Mode::kCalibrate);
  EXPECT_TRUE(window.calibrate_panel()->isVisible());
  EXPECT_EQ(window.windowTitle(), "MirrorCap — calibration");
  EXPECT_FALSE(window.SetMode(MainWindow::Mode::kExport));  // no session
  EXPECT_EQ(window.mode(), MainWindow::Mode::kCalibrate);

  const fs::path rig = scratch / "rig.json";
  window.calibrate_panel()->SetInput(QString::fromStdString(kBoards.string()),
                                     QString::fromStdString((kBoards / "layout.json").string()),
                                     kTarget, QString::fromStdString(rig.string()));
  QSignalSpy done(window.calibrate_panel(), &CalibratePanel::calibrationFinished);
  QTest::mouseClick(window.calibrate_panel()->findChild<QPushButton*>("calibrate"), Qt::LeftButton);
  ASSERT_TRUE(done.wait(120000));
  ASSERT_EQ(done.takeFirst().at(0).toString(), "");
  EXPECT_EQ(window.calibrate_panel()->written_rig().toStdString(), rig.string());

  // A take with nothing beside it: the new-session dialog offers the rig just written.
  const fs::path take = scratch / "take";
  fs::create_directories(take);
  const fs::path face = fs::path(MIRRORCAP_SOURCE_DIR) / "fixtures" / "data" / "face";
  for (const char* f : {"frame_0000.png", "frame_0001.png"}) fs::copy_file(face / f, take / f);
  NewSessionDialog* d = window.StartNewSession(QString::fromStdString(take.string()));
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->rig_edit()->text().toStdString(), rig.string());
  d->reject();

  QTest::keyClick(&window, Qt::Key_1, Qt::ControlModifier);  // back to the start page
  EXPECT_EQ(window.mode(), MainWindow::Mode::kCorrect);
  EXPECT_EQ(window.windowTitle(), "MirrorCap");
}

}  // namespace
