// The operator application's other modes (docs/gui.md), driven through their widgets with
// real key and mouse events on Qt's offscreen platform. Export: the files the GUI writes are
// byte-identical to the ones `build/mirrorcap reconstruct` / `ratio` write from the same
// session and options. Expression details: the frame computed is the one the CLI's sequence
// holds, exactly; the overlay tints exactly the untrusted pixels; a cancel halfway. Layout:
// vertices dragged, added, removed, a mirror flag toggled, the crops, the saved file read back
// and accepted by `mirrorcap views`, an overlapping edit refused.

#include <filesystem>
#include <array>
#include <map>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <QAction>
#include <QAreaSeries>
#include <QChart>
#include <QChartView>
#include <QLineSeries>
#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QLabel>
#include <QMouseEvent>
#include <QLineEdit>
#include <QProgressBar>
#include <QPlainTextEdit>
#include <QPushButton>
#include <QSignalSpy>
#include <QSpinBox>
#include <QStackedWidget>
#include <QTest>

#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/ui/details_panel.h"
#include "mirrorcap/ui/export_panel.h"
#include "mirrorcap/ui/image_tile.h"
#include "mirrorcap/ui/layout_panel.h"
#include "mirrorcap/ui/marker_cloud_view.h"
#include "mirrorcap/ui/review_panel.h"
#include "mirrorcap/ui/main_window.h"
#include "mirrorcap/ui/presenter.h"
#include "test_util.h"
#include "ui_test_util.h"

namespace fs = std::filesystem;
using namespace mirrorcap;
using namespace mirrorcap::ui;

namespace {

// Every regular file under `dir`, by relative path, with its bytes.
std::map<std::string, std::string> FilesUnder(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = test_util::ReadFile(e.path());
  return out;
}

class Modes : public ::testing::Test {
 protected:
  void SetUp() override {
    ui_test::App();
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = ui_test::FreshSession("modes_" + name);
    scratch_ = dir_.parent_path();
    ui_test::ShowWindowOnSession(&window_, dir_);
    if (HasFatalFailure()) return;
    p_ = window_->presenter();
  }
  void TearDown() override { window_.reset(); }

  void Key(QWidget* w, Qt::Key key, Qt::KeyboardModifiers mods = Qt::NoModifier) {
    QTest::keyClick(w, key, mods);
    QApplication::processEvents();
  }
  // Replaces a line edit's or spin box's text by typing, as a person would.
  void Type(QWidget* w, const QString& text) {
    w->setFocus();
    QTest::keyClick(w, Qt::Key_A, Qt::ControlModifier);
    QTest::keyClick(w, Qt::Key_Backspace);
    QTest::keyClicks(w, text);
    QApplication::processEvents();
  }
  // A click on a check box's indicator (its left end).
  void Click(QCheckBox* box) {
    QTest::mouseClick(box, Qt::LeftButton, {}, QPoint(8, box->height() / 2));
    QApplication::processEvents();
  }
  template <class W>
  W* Find(const char* name) {
    W* w = window_->export_panel()->findChild<W*>(name);
    EXPECT_NE(w, nullptr) << name;
    return w;
  }
  // Up / Down on the focused combo box (Home is the window's first-frame key).
  void ChooseIndex(QComboBox* box, int index) {
    box->setFocus();
    while (box->currentIndex() > index) Key(box, Qt::Key_Up);
    while (box->currentIndex() < index) Key(box, Qt::Key_Down);
    ASSERT_EQ(box->currentIndex(), index);
  }
  // Clicks an export button and waits for the export to end; returns its error ("" written).
  QString Run(const char* button) {
    QSignalSpy done(window_->export_panel(), &ExportPanel::exportFinished);
    QTest::mouseClick(Find<QPushButton>(button), Qt::LeftButton);
    if (done.isEmpty() && !done.wait(60000)) return "timed out";
    return done.takeFirst().at(0).toString();
  }

  fs::path dir_, scratch_;
  std::unique_ptr<MainWindow> window_;
  SessionPresenter* p_ = nullptr;
};

TEST_F(Modes, ExportModeByKeyDisablesTheWorkspaceKeys) {
  QTest::keyClick(window_.get(), Qt::Key_4, Qt::ControlModifier);
  QApplication::processEvents();
  EXPECT_EQ(window_->mode(), MainWindow::Mode::kExport);
  EXPECT_TRUE(window_->export_panel()->isVisible());
  // T (re-track) and Tab (select) do nothing here; Right still steps frames.
  QTest::keyClick(window_.get(), Qt::Key_T);
  EXPECT_EQ(p_->job_state(), SessionPresenter::JobState::kIdle);
  EXPECT_FALSE(window_->action("retrack_forward")->isEnabled());
  QTest::keyClick(window_.get(), Qt::Key_Right);
  EXPECT_EQ(p_->frame(), 1);
  QTest::keyClick(window_.get(), Qt::Key_1, Qt::ControlModifier);
  EXPECT_EQ(window_->mode(), MainWindow::Mode::kCorrect);
  EXPECT_TRUE(window_->action("retrack_forward")->isEnabled());
}

TEST_F(Modes, ExportsTrajectoriesByteIdenticalToTheCli) {
  // An edit first: the export reads the corrected session, as the CLI does afterwards.
  p_->Select("M05");
  window_->action("nudge_right")->trigger();
  ASSERT_EQ(p_->session()->model().undo_stack().size(), 1u);
  ASSERT_TRUE(window_->SetMode(MainWindow::Mode::kExport));

  struct Case {
    int format;  // 0 csv, 1 c3d, 2 trc
    const char* ext;
    std::string head;  // "" camera frame
    std::string smooth, fill;
  };
  const Case cases[] = {{0, "csv", "", "", ""},
                        {1, "c3d", "M01,M02,M03", "6", "4"},
                        {2, "trc", "", "8.5", "2"}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.ext);
    const fs::path gui_dir = scratch_ / ("gui_" + std::string(c.ext));
    const fs::path cli_dir = scratch_ / ("cli_" + std::string(c.ext));
    fs::create_directories(gui_dir);
    fs::create_directories(cli_dir);
    // The same file name in both: TRC records its own name.
    const fs::path gui_out = gui_dir / ("face." + std::string(c.ext));
    const fs::path cli_out = cli_dir / gui_out.filename();

    ChooseIndex(Find<QComboBox>("format"), c.format);
    Type(Find<QLineEdit>("traj_out"), QString::fromStdString(gui_out.string()));
    ChooseIndex(Find<QComboBox>("frame"), c.head.empty() ? 0 : 1);
    if (!c.head.empty()) Type(Find<QLineEdit>("head_markers"), QString::fromStdString(c.head));
    Type(Find<QDoubleSpinBox>("smooth_hz"), QString::fromStdString(c.smooth.empty() ? "0" : c.smooth));
    Type(Find<QSpinBox>("fill_gaps"), QString::fromStdString(c.fill.empty() ? "0" : c.fill));

    const QString error = Run("export_trajectories");
    ASSERT_TRUE(error.isEmpty()) << error.toStdString();
    const std::string result = window_->export_panel()->result_text().toStdString();
    EXPECT_NE(result.find("wrote " + gui_out.string() + ": 12 frames"), std::string::npos) << result;

    std::string args = "reconstruct --session " + dir_.string() + " --out " + cli_out.string();
    if (!c.head.empty()) args += " --frame head:" + c.head;
    if (!c.smooth.empty()) args += " --smooth " + c.smooth;
    if (!c.fill.empty()) args += " --fill-gaps " + c.fill;
    const auto cli = test_util::Shell(test_util::MirrorcapBinary() + " " + args);
    ASSERT_EQ(cli.code, 0) << cli.out;
    const std::string gui_bytes = test_util::ReadFile(gui_out);
    ASSERT_GT(gui_bytes.size(), 100u);
    EXPECT_TRUE(gui_bytes == test_util::ReadFile(cli_out)) << "differs from mirrorcap " << args;
    // The command the panel shows is the one just run (but for the output path).
    EXPECT_NE(result.find("mirrorcap reconstruct"), std::string::npos);
  }
  // The nudge is in what was exported: the trajectories differ from the untouched fixture's.
  const fs::path untouched = scratch_ / "untouched.csv";
  ASSERT_EQ(test_util::Shell(test_util::MirrorcapBinary() + " reconstruct --session " +
                             ui_test::FixtureSession().string() + " --out " + untouched.string())
                .code,
            0);
  EXPECT_NE(test_util::ReadFile(untouched), test_util::ReadFile(scratch_ / "gui_csv" / "face.csv"));
}

TEST_F(Modes, ExportsRatioAndNormalSequencesByteIdenticalToTheCli) {
  ASSERT_TRUE(window_->SetMode(MainWindow::Mode::kExport));
  const fs::path gui_out = scratch_ / "gui_details", cli_out = scratch_ / "cli_details";
  Type(Find<QLineEdit>("seq_out"), QString::fromStdString(gui_out.string()));
  Type(Find<QSpinBox>("every"), "5");
  Type(Find<QDoubleSpinBox>("rbf.k_px"), "48");
  Type(Find<QDoubleSpinBox>("normal.strength"), "6");
  QCheckBox* normals = Find<QCheckBox>("normals");
  if (!normals->isChecked()) Click(normals);
  Click(Find<QCheckBox>("confidence"));
  ASSERT_TRUE(Find<QCheckBox>("confidence")->isChecked());
  QPlainTextEdit* settings = Find<QPlainTextEdit>("settings");
  settings->setFocus();
  QTest::keyClicks(settings, "ratio.max_ratio=6");
  const QString error = Run("export_sequences");
  ASSERT_TRUE(error.isEmpty()) << error.toStdString();
  const std::string result = window_->export_panel()->result_text().toStdString();
  EXPECT_NE(result.find("wrote " + gui_out.string() + ": 12 frames (4 keyframes"), std::string::npos)
      << result;

  const std::string args = "ratio --session " + dir_.string() + " --out " + cli_out.string() +
                           " --every 5 --k 48 --normals --strength 6 --confidence"
                           " --set ratio.max_ratio=6";
  const auto cli = test_util::Shell(test_util::MirrorcapBinary() + " " + args);
  ASSERT_EQ(cli.code, 0) << cli.out;
  const auto gui_files = FilesUnder(gui_out), cli_files = FilesUnder(cli_out);
  ASSERT_EQ(gui_files.size(), cli_files.size());
  EXPECT_EQ(gui_files.size(), 12u * 3 + 2);  // ratio, normal, confidence per frame; mask; summary
  for (const auto& [name, bytes] : cli_files) {
    const auto it = gui_files.find(name);
    ASSERT_NE(it, gui_files.end()) << name;
    EXPECT_TRUE(it->second == bytes) << name << " differs from mirrorcap " << args;
  }
}

TEST_F(Modes, RefusesABadExportWithOneLineAndWritesNothing) {
  ASSERT_TRUE(window_->SetMode(MainWindow::Mode::kExport));
  const std::string csv_before = test_util::ReadFile(dir_ / "tracks2d.csv");
  // Onto the session's own tracks.
  Type(Find<QLineEdit>("traj_out"), QString::fromStdString((dir_ / "tracks2d.csv").string()));
  QString error = Run("export_trajectories");
  EXPECT_NE(error.toStdString().find("tracks2d.csv"), std::string::npos) << error.toStdString();
  EXPECT_FALSE(error.contains('\n'));
  EXPECT_EQ(test_util::ReadFile(dir_ / "tracks2d.csv"), csv_before);
  // A head frame of two markers.
  const fs::path out = scratch_ / "head.csv";
  Type(Find<QLineEdit>("traj_out"), QString::fromStdString(out.string()));
  ChooseIndex(Find<QComboBox>("frame"), 1);
  Type(Find<QLineEdit>("head_markers"), "M01,M02");
  error = Run("export_trajectories");
  EXPECT_NE(error.toStdString().find("--frame"), std::string::npos) << error.toStdString();
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(window_->export_panel()->result_text().startsWith(QStringLiteral("⚠")));
  // A setting the table does not have.
  Type(Find<QLineEdit>("seq_out"), QString::fromStdString((scratch_ / "seq").string()));
  Find<QPlainTextEdit>("settings")->setFocus();
  QTest::keyClicks(Find<QPlainTextEdit>("settings"), "ratio.no_such=1");
  error = Run("export_sequences");
  EXPECT_NE(error.toStdString().find("no setting 'ratio.no_such'"), std::string::npos)
      << error.toStdString();
  EXPECT_FALSE(fs::exists(scratch_ / "seq"));
}

}  // namespace

namespace {

class Details : public Modes {
 protected:
  DetailsPanel* Panel() { return window_->details_panel(); }
  QString Compute() {
    QSignalSpy done(Panel(), &DetailsPanel::computeFinished);
    QTest::mouseClick(Panel()->findChild<QPushButton*>("compute"), Qt::LeftButton);
    if (done.isEmpty() && !done.wait(60000)) return "timed out";
    return done.takeFirst().at(0).toString();
  }
};

TEST_F(Details, ComputesTheFrameAsTheExportWritesItWithTheConfidenceOverlay) {
  QTest::keyClick(window_.get(), Qt::Key_2, Qt::ControlModifier);
  ASSERT_EQ(window_->mode(), MainWindow::Mode::kDetails);
  for (int i = 0; i < 7; ++i) QTest::keyClick(window_.get(), Qt::Key_Right);
  ASSERT_EQ(p_->frame(), 7);
  auto* every = Panel()->findChild<QSpinBox*>("every");
  ASSERT_NE(every, nullptr);
  Type(every, "5");
  const QString error = Compute();
  ASSERT_TRUE(error.isEmpty()) << error.toStdString();
  const DetailsPanel::Result* r = Panel()->result();
  ASSERT_NE(r, nullptr);
  EXPECT_EQ(r->frame, 7);
  EXPECT_EQ(r->first_frame, 5);  // the keyframe interval holding frame 7
  EXPECT_EQ(r->last_frame, 10);
  EXPECT_EQ(r->neutral_frame, 0);
  EXPECT_NE(Panel()->result_text().indexOf("frame 7 against neutral frame 0"), -1)
      << Panel()->result_text().toStdString();

  // The same frame of the sequence `mirrorcap ratio --every 5` writes, exactly.
  const fs::path cli_out = scratch_ / "cli_ratio";
  const auto cli = test_util::Shell(test_util::MirrorcapBinary() + " ratio --session " +
                                    dir_.string() + " --out " + cli_out.string() +
                                    " --every 5 --normals --confidence");
  ASSERT_EQ(cli.code, 0) << cli.out;
  const cv::Mat cli_ratio = cv::imread((cli_out / "ratio" / "ratio_00007.exr").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(cli_ratio.size(), r->ratio.size());
  ASSERT_EQ(cli_ratio.type(), r->ratio.type());
  EXPECT_EQ(cv::norm(cli_ratio, r->ratio, cv::NORM_INF), 0.0);
  const cv::Mat cli_conf = cv::imread((cli_out / "ratio" / "confidence_00007.png").string(), cv::IMREAD_GRAYSCALE);
  EXPECT_EQ(cv::norm(cli_conf, r->confidence, cv::NORM_INF), 0.0);
  // The ratio moved away from 1 inside the face mask (an expression frame).
  cv::Mat luma;
  cv::cvtColor(r->ratio, luma, cv::COLOR_BGR2GRAY);
  double lo = 0, hi = 0;
  cv::minMaxLoc(luma, &lo, &hi, nullptr, nullptr, r->mask);
  EXPECT_LT(lo, 0.97);

  // Every tile shows the crop.
  for (int i = 0; i < 4; ++i)
    EXPECT_EQ(Panel()->tile(i)->image().size(), QSize(r->crop.width, r->crop.height)) << i;
  const QImage plain = Panel()->tile(2)->image();
  QTest::mouseClick(Panel()->tile(0), Qt::LeftButton);  // the keys leave the settings form
  // C: the overlay tints exactly the untrusted pixels of the mask.
  QTest::keyClick(window_.get(), Qt::Key_C);
  ASSERT_TRUE(Panel()->confidence_overlay());
  const QImage tinted = Panel()->tile(2)->image();
  int changed = 0, untrusted = 0;
  for (int y = 0; y < r->crop.height; ++y)
    for (int x = 0; x < r->crop.width; ++x) {
      const cv::Point at(r->crop.x + x, r->crop.y + y);
      untrusted += r->mask.at<uchar>(at) && r->confidence.at<uchar>(at) < 128;
      changed += plain.pixel(x, y) != tinted.pixel(x, y);
    }
  EXPECT_GT(untrusted, 0);
  EXPECT_EQ(changed, untrusted);
  QTest::keyClick(window_.get(), Qt::Key_C);
  EXPECT_EQ(Panel()->tile(2)->image(), plain);

  // Another frame: the panel says what it shows.
  QTest::keyClick(window_.get(), Qt::Key_Right);
  EXPECT_NE(Panel()->findChild<QLabel*>("details_frame")->text().indexOf("showing frame 7"), -1);
}

TEST_F(Details, CancelsHalfwayAndKeepsWhatWasShown) {
  ASSERT_TRUE(window_->SetMode(MainWindow::Mode::kDetails));
  Type(Panel()->findChild<QSpinBox*>("every"), "5");
  Panel()->SetFrameDelayForTesting(400);
  QSignalSpy done(Panel(), &DetailsPanel::computeFinished);
  QTest::mouseClick(Panel()->findChild<QPushButton*>("compute"), Qt::LeftButton);
  auto* progress = Panel()->findChild<QProgressBar*>("details_progress");
  QTRY_VERIFY_WITH_TIMEOUT(progress->maximum() > 0 && progress->value() >= 1, 30000);
  QTest::mouseClick(Panel()->findChild<QPushButton*>("details_cancel"), Qt::LeftButton);
  ASSERT_TRUE(done.wait(30000));
  EXPECT_FALSE(done.takeFirst().at(0).toString().isEmpty());
  EXPECT_EQ(Panel()->result(), nullptr);  // nothing computed before: nothing shown
  EXPECT_TRUE(Panel()->result_text().startsWith("cancelled"));
  EXPECT_TRUE(Panel()->findChild<QPushButton*>("compute")->isEnabled());
}

}  // namespace

namespace {

class Layout : public Modes {
 protected:
  LayoutPanel* Panel() { return window_->layout_panel(); }
  LayoutCanvas* Canvas() { return Panel()->canvas(); }
  QPoint At(int view, int vertex) {
    return Canvas()->ToWidget(Canvas()->layout().views[view].polygon[vertex]).toPoint();
  }
  void Drag(QPoint from, QPoint to) {
    QTest::mousePress(Canvas(), Qt::LeftButton, {}, from);
    for (int i = 1; i <= 4; ++i) {
      QMouseEvent move(QEvent::MouseMove, QPointF(from + (to - from) * i / 4),
                       Canvas()->mapToGlobal(QPointF(from + (to - from) * i / 4)), Qt::NoButton,
                       Qt::LeftButton, Qt::NoModifier);
      QApplication::sendEvent(Canvas(), &move);
    }
    QTest::mouseRelease(Canvas(), Qt::LeftButton, {}, to);
    QApplication::processEvents();
  }
};

TEST_F(Layout, EditsThePolygonsAndSavesALayoutTheCliAccepts) {
  QTest::keyClick(window_.get(), Qt::Key_3, Qt::ControlModifier);
  ASSERT_EQ(window_->mode(), MainWindow::Mode::kLayout);
  QTRY_VERIFY_WITH_TIMEOUT(p_->image_frame() == p_->frame(), 5000);
  const ViewLayout original = p_->layout();
  ASSERT_EQ(Canvas()->layout().views.size(), 3u);
  EXPECT_TRUE(Panel()->status_text().startsWith(QStringLiteral("✓"))) << Panel()->status_text().toStdString();
  const double scale = Canvas()->ImageToWidget().m11();
  ASSERT_GT(scale, 1.0);

  // Drag the front view's first vertex 20 px right and 30 px down (screen).
  const cv::Point2d v0 = original.views[0].polygon[0];
  const QPoint from = At(0, 0);
  Drag(from, from + QPoint(20, 30));
  const cv::Point2d moved = Canvas()->layout().views[0].polygon[0];
  EXPECT_NEAR(moved.x, v0.x + 20 / scale, 1.0 / scale + 0.05);
  EXPECT_NEAR(moved.y, v0.y + 30 / scale, 1.0 / scale + 0.05);

  // Double-click the middle of the left view's first edge: a vertex there.
  const size_t left_n = original.views[1].polygon.size();
  const cv::Point2d a = original.views[1].polygon[0], b = original.views[1].polygon[1];
  const QPoint mid = Canvas()->ToWidget((a + b) * 0.5).toPoint();
  QTest::mouseDClick(Canvas(), Qt::LeftButton, {}, mid);
  ASSERT_EQ(Canvas()->layout().views[1].polygon.size(), left_n + 1);
  const cv::Point2d added = Canvas()->layout().views[1].polygon[1];
  EXPECT_NEAR(added.x, (a.x + b.x) / 2, 1.0 / scale);
  EXPECT_NEAR(added.y, (a.y + b.y) / 2, 1.0 / scale);
  // Right-click removes it again; Delete removes a selected one.
  QTest::mouseClick(Canvas(), Qt::RightButton, {}, At(1, 1));
  EXPECT_EQ(Canvas()->layout().views[1].polygon.size(), left_n);
  EXPECT_TRUE(Canvas()->layout().views[1].polygon[1] == b);
  const size_t right_n = original.views[2].polygon.size();
  QTest::mouseClick(Canvas(), Qt::LeftButton, {}, At(2, 5));
  ASSERT_EQ(Canvas()->selected_view(), 2);
  ASSERT_EQ(Canvas()->selected_vertex(), 5);
  QTest::keyClick(Canvas(), Qt::Key_Delete);
  EXPECT_EQ(Canvas()->layout().views[2].polygon.size(), right_n - 1);

  // The right view's mirror flag off, by a click.
  auto* mirror = Panel()->findChild<QCheckBox*>("mirror_2");
  ASSERT_NE(mirror, nullptr);
  Click(mirror);
  EXPECT_FALSE(Canvas()->layout().views[2].mirror);

  // The crops follow: the front crop is the moved polygon's box.
  const cv::Rect front_box = cv::boundingRect(std::vector<cv::Point2f>(
      Canvas()->layout().views[0].polygon.begin(), Canvas()->layout().views[0].polygon.end()));
  auto* crop = Panel()->findChild<ImageTile*>("crop_0");
  ASSERT_NE(crop, nullptr);
  EXPECT_NEAR(crop->image().width(), front_box.width, 1);
  EXPECT_NEAR(crop->image().height(), front_box.height, 1);

  // Save: the file holds exactly this layout, and the CLI reads it.
  const fs::path out = scratch_ / "edited_layout.json";
  Type(Panel()->findChild<QLineEdit*>("layout_out"), QString::fromStdString(out.string()));
  QSignalSpy saved(Panel(), &LayoutPanel::saved);
  QTest::mouseClick(Panel()->findChild<QPushButton*>("save_layout"), Qt::LeftButton);
  ASSERT_EQ(saved.size(), 1) << Panel()->status_text().toStdString();
  const ViewLayout loaded = LoadLayout(out);
  ASSERT_EQ(loaded.views.size(), 3u);
  EXPECT_EQ(loaded.image_size, original.image_size);
  for (int v = 0; v < 3; ++v) {
    EXPECT_EQ(loaded.views[v].name, Canvas()->layout().views[v].name);
    EXPECT_EQ(loaded.views[v].mirror, Canvas()->layout().views[v].mirror);
    EXPECT_TRUE(loaded.views[v].polygon == Canvas()->layout().views[v].polygon) << v;
  }
  EXPECT_FALSE(loaded.views[2].mirror);
  const std::string take = std::string(MIRRORCAP_SOURCE_DIR) + "/fixtures/data/face";
  const auto cli = test_util::Shell(test_util::MirrorcapBinary() + " views --input " + take +
                                    " --layout " + out.string() + " --out " +
                                    (scratch_ / "views").string());
  EXPECT_EQ(cli.code, 0) << cli.out;

  // A vertex dragged into the left view: overlapping polygons, refused as the CLI refuses them.
  const std::string before = test_util::ReadFile(out);
  const QPoint into_left = Canvas()->ToWidget(cv::Point2d(150, 180)).toPoint();
  Drag(At(0, 3), into_left);
  EXPECT_TRUE(Panel()->status_text().startsWith(QStringLiteral("⚠"))) << Panel()->status_text().toStdString();
  EXPECT_FALSE(Panel()->findChild<QPushButton*>("save_layout")->isEnabled());
  EXPECT_FALSE(Panel()->Save());
  EXPECT_EQ(test_util::ReadFile(out), before);
  std::string why;
  EXPECT_FALSE(ValidateLayout(Canvas()->layout(), &why));
  EXPECT_NE(Panel()->status_text().toStdString().find(why), std::string::npos) << why;
  // Revert: the session's layout again.
  QTest::mouseClick(Panel()->findChild<QPushButton*>("revert_layout"), Qt::LeftButton);
  EXPECT_TRUE(Canvas()->layout().views[0].polygon == original.views[0].polygon);
}

// The layout editor with no session: a take opened in it (the step before tracking), the
// three-view start, undo / redo by key, another frame, a saved layout the CLI accepts; a take
// with a layout.json beside it starts from that one.
class LayoutOnATake : public Layout {
 protected:
  void SetUp() override {
    ui_test::App();
    scratch_ = test_util::ScratchDir("ui_layout_on_a_take");
    window_ = std::make_unique<MainWindow>();
    window_->resize(1600, 960);
    window_->show();
    ASSERT_TRUE(QTest::qWaitForWindowExposed(window_.get()));
    window_->activateWindow();
    QApplication::processEvents();
  }
  static bool Same(const ViewLayout& a, const ViewLayout& b) {
    if (a.views.size() != b.views.size()) return false;
    for (size_t v = 0; v < a.views.size(); ++v)
      if (a.views[v].name != b.views[v].name || a.views[v].mirror != b.views[v].mirror ||
          a.views[v].polygon != b.views[v].polygon)
        return false;
    return true;
  }
};

TEST_F(LayoutOnATake, DrawsATakesLayoutWithUndoAndSavesOneTheCliAccepts) {
  QTest::keyClick(window_.get(), Qt::Key_3, Qt::ControlModifier);
  QApplication::processEvents();
  ASSERT_EQ(window_->mode(), MainWindow::Mode::kLayout);
  EXPECT_TRUE(Panel()->status_text().contains("no frame")) << Panel()->status_text().toStdString();
  const fs::path face = fs::path(MIRRORCAP_SOURCE_DIR) / "fixtures" / "data" / "face";
  const fs::path take = scratch_ / "take";
  fs::create_directories(take);
  for (const char* f : {"frame_0000.png", "frame_0001.png", "frame_0002.png"}) fs::copy_file(face / f, take / f);
  ASSERT_TRUE(Panel()->OpenTake(QString::fromStdString(take.string()))) << Panel()->status_text().toStdString();
  QApplication::processEvents();
  const ViewLayout start = Canvas()->layout();
  ASSERT_EQ(start.views.size(), 3u);
  EXPECT_EQ(start.views[1].name, "front");
  EXPECT_TRUE(start.views[0].mirror && !start.views[1].mirror && start.views[2].mirror);
  EXPECT_TRUE(Panel()->status_text().startsWith(QStringLiteral("✓"))) << Panel()->status_text().toStdString();
  EXPECT_EQ(Panel()->findChild<QLineEdit*>("layout_out")->text().toStdString(), (take / "layout.json").string());
  EXPECT_EQ(Panel()->undo_depth(), 0);

  // Two edits: a drag (one step however many moves) and a mirror flag.
  const QPoint from = At(1, 0);
  Drag(from, from + QPoint(24, 12));
  EXPECT_EQ(Panel()->undo_depth(), 1);
  const ViewLayout dragged = Canvas()->layout();
  EXPECT_FALSE(Same(dragged, start));
  Click(Panel()->findChild<QCheckBox*>("mirror_1"));
  EXPECT_TRUE(Canvas()->layout().views[1].mirror);
  EXPECT_EQ(Panel()->undo_depth(), 2);
  // Ctrl+Z twice: the start again, the check box too; Ctrl+Shift+Z: the drag again.
  Key(Canvas(), Qt::Key_Z, Qt::ControlModifier);
  Key(Canvas(), Qt::Key_Z, Qt::ControlModifier);
  EXPECT_TRUE(Same(Canvas()->layout(), start));
  EXPECT_FALSE(Panel()->findChild<QCheckBox*>("mirror_1")->isChecked());
  EXPECT_EQ(Panel()->redo_depth(), 2);
  Key(Canvas(), Qt::Key_Z, Qt::ControlModifier | Qt::ShiftModifier);
  EXPECT_TRUE(Same(Canvas()->layout(), dragged));
  EXPECT_EQ(Panel()->redo_depth(), 1);

  // Another frame of the take under the same polygons.
  ASSERT_TRUE(Panel()->ShowTakeFrame(2));
  EXPECT_TRUE(Panel()->source_text().contains("frame 2 of 3")) << Panel()->source_text().toStdString();
  EXPECT_TRUE(Same(Canvas()->layout(), dragged));

  // Saved beside the take; the CLI splits the take with it.
  QSignalSpy saved(Panel(), &LayoutPanel::saved);
  QTest::mouseClick(Panel()->findChild<QPushButton*>("save_layout"), Qt::LeftButton);
  ASSERT_EQ(saved.size(), 1) << Panel()->status_text().toStdString();
  EXPECT_TRUE(Same(LoadLayout(take / "layout.json"), dragged));
  const auto r = test_util::Shell(test_util::MirrorcapBinary() + " views --input " + take.string() +
                                  " --layout " + (take / "layout.json").string() + " --frame 2 --out " +
                                  (scratch_ / "views").string());
  EXPECT_EQ(r.code, 0) << r.out;

  // The fixture take has a layout.json beside it: that is where it starts.
  ASSERT_TRUE(Panel()->OpenTake(QString::fromStdString(face.string())));
  EXPECT_TRUE(Same(Canvas()->layout(), LoadLayout(face / "layout.json")));
  EXPECT_EQ(Panel()->undo_depth(), 0);
}

// 3D review: the points are the CLI's reconstruction; a click on a point or a plot jumps
// the correction workspace there; an edit makes the result stale, and entering the mode again
// brings it up to date, with the gap the edit made shaded in the plots.
class Review : public Modes {
 protected:
  ReviewPanel* Panel() { return window_->review_panel(); }
  // Enters the mode by key and waits for its reconstruction; "" when a result is shown.
  QString EnterAndWait() {
    QSignalSpy done(Panel(), &ReviewPanel::reconstructed);
    QTest::keyClick(window_.get(), Qt::Key_7, Qt::ControlModifier);
    QApplication::processEvents();
    EXPECT_EQ(window_->mode(), MainWindow::Mode::kReview);
    if (done.isEmpty() && !done.wait(60000)) return "timed out";
    return done.takeFirst().at(0).toString();
  }
  // The plotted values of plot `i`, by frame (the cursor and the shaded gaps left out).
  std::map<int, double> Plotted(int i) {
    std::map<int, double> out;
    for (QAbstractSeries* s : Panel()->plot(i)->chart()->series()) {
      auto* line = qobject_cast<QLineSeries*>(s);
      if (!line || s->objectName() == "cursor") continue;
      for (const QPointF& p : line->points()) out[int(std::lround(p.x()))] = p.y();
    }
    return out;
  }
};

TEST_F(Review, PlotsTheCliReconstructionAndJumpsToTheWorkspace) {
  p_->Select("M05");
  ASSERT_EQ(EnterAndWait(), "");
  EXPECT_TRUE(Panel()->has_result());
  EXPECT_EQ(window_->windowTitle().contains("3D review"), true);
  ASSERT_EQ(Panel()->plotted_marker(), "M05");
  // The CLI's CSV (4 decimals) for M05, against the x/y/z plots.
  const fs::path csv = scratch_ / "cli.csv";
  const auto r = test_util::Shell(test_util::MirrorcapBinary() + " reconstruct --session " +
                                  dir_.string() + " --out " + csv.string());
  ASSERT_EQ(r.code, 0) << r.out;
  std::map<int, std::array<double, 3>> cli;
  {
    std::istringstream in(test_util::ReadFile(csv));
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::vector<std::string> f;
      std::stringstream ls(line);
      for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
      if (f.size() >= 6 && f[2] == "M05" && !f[3].empty())
        cli[std::stoi(f[0])] = {std::stod(f[3]), std::stod(f[4]), std::stod(f[5])};
    }
  }
  ASSERT_GE(cli.size(), 10u);
  for (int axis = 0; axis < 3; ++axis) {
    const auto plotted = Plotted(axis);
    ASSERT_EQ(plotted.size(), cli.size()) << axis;
    for (const auto& [frame, xyz] : cli) EXPECT_NEAR(plotted.at(frame), xyz[axis], 6e-5) << frame;
  }
  EXPECT_EQ(Panel()->plotted_gaps(), 0);
  Panel()->cloud()->repaint();
  EXPECT_GT(Panel()->cloud()->points_drawn(), 40);

  // A click on M11's point: the workspace, same frame, M11 selected.
  p_->SetFrame(4);
  QApplication::processEvents();
  const QPointF at = Panel()->cloud()->ScreenPosition("M11");
  ASSERT_GE(at.x(), 0);
  QTest::mouseClick(Panel()->cloud(), Qt::LeftButton, {}, at.toPoint());
  QApplication::processEvents();
  EXPECT_EQ(window_->mode(), MainWindow::Mode::kCorrect);
  EXPECT_EQ(p_->selected(), "M11");
  EXPECT_EQ(p_->frame(), 4);

  // Back in the mode (nothing changed: no new reconstruction), a click on the z plot at frame 8.
  QTest::keyClick(window_.get(), Qt::Key_7, Qt::ControlModifier);
  QApplication::processEvents();
  EXPECT_FALSE(Panel()->running());
  ASSERT_EQ(Panel()->plotted_marker(), "M11");
  QChartView* view = Panel()->plot(2);
  QChart* chart = view->chart();
  const auto* series = chart->series().front();
  const QPointF item = chart->mapToPosition(QPointF(8, Plotted(2).begin()->second), const_cast<QAbstractSeries*>(series));
  const QPoint click = view->mapFromScene(chart->mapToScene(item));
  QTest::mouseClick(view->viewport(), Qt::LeftButton, {}, click);
  QApplication::processEvents();
  EXPECT_EQ(window_->mode(), MainWindow::Mode::kCorrect);
  EXPECT_EQ(p_->frame(), 8);
  EXPECT_EQ(p_->selected(), "M11");
}

TEST_F(Review, AnEditMakesItStaleAndTheGapShows) {
  p_->Select("M05");
  ASSERT_EQ(EnterAndWait(), "");
  EXPECT_FALSE(Panel()->stale());
  EXPECT_EQ(Panel()->plotted_gaps(), 0);
  // Delete M05 in every view at frames 3 and 4: a two-frame hole in its 3D track.
  QTest::keyClick(window_.get(), Qt::Key_1, Qt::ControlModifier);
  for (int f : {3, 4}) {
    p_->SetFrame(f);
    for (int v = 0; v < int(p_->layout().views.size()); ++v)
      if (p_->At(v, "M05")) ASSERT_TRUE(p_->Delete(v, "M05", false)) << f << " " << v;
  }
  EXPECT_TRUE(Panel()->stale());
  EXPECT_TRUE(Panel()->result_text().contains("tracks changed")) << Panel()->result_text().toStdString();
  ASSERT_EQ(EnterAndWait(), "");
  EXPECT_FALSE(Panel()->stale());
  EXPECT_EQ(Panel()->plotted_marker(), "M05");
  EXPECT_EQ(Panel()->plotted_gaps(), 1);
  EXPECT_EQ(Panel()->plotted_stretches(), 2);
  const auto plotted = Plotted(0);
  EXPECT_EQ(plotted.count(3) + plotted.count(4), 0u);
  EXPECT_EQ(plotted.count(2) + plotted.count(5), 2u);
}

}  // namespace
