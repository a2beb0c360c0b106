// Capture mode (docs/gui.md) driven through its widgets on Qt's offscreen platform, against
// the emulated V4L2 camera (tests/fake_v4l2, loaded with LD_PRELOAD: main() re-executes the
// program with it, as live_test does). Preview frames are the fixture's frames; the lock holds
// the camera's values; a ~5 s take holds fps x 5 frames and replays; a camera that vanishes
// mid-take gives the banner, a finalised take that replays, and takeRecorded.

#include <dlfcn.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QLineEdit>
#include <QPushButton>
#include <QRegularExpression>
#include <QSignalSpy>
#include <QTest>

#include "live_test_util.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/ui/capture_panel.h"
#include "mirrorcap/ui/main_window.h"
#include "mirrorcap/ui/new_session_dialog.h"
#include "mirrorcap/ui/presenter.h"
#include "ui_test_util.h"

namespace fs = std::filesystem;
using namespace mirrorcap;
using namespace mirrorcap::ui;

namespace {

const std::string kFaceTake = std::string(MIRRORCAP_SOURCE_DIR) + "/fixtures/data/face";

// The fixture's frames alone, for FAKE_V4L2_SOURCE: the emulation plays every *.png of a
// folder, and the fixture folder also holds face_mask.png (a white disc on black).
std::string FaceFrames() {
  static const std::string dir = [] {
    const fs::path d = test_util::ScratchDir("ui_capture_face_frames");
    for (const auto& e : fs::directory_iterator(kFaceTake))
      if (e.path().filename().string().rfind("frame_", 0) == 0) fs::copy_file(e.path(), d / e.path().filename());
    return d.string();
  }();
  return dir;
}

template <typename T>
T* Child(QWidget* parent, const char* name) {
  T* w = parent->findChild<T*>(name);
  EXPECT_NE(w, nullptr) << name;
  return w;
}

class Capture : public ::testing::Test {
 protected:
  void SetUp() override {
    ui_test::App();
    ASSERT_TRUE(live_test::EmulationLoaded());
  }
  // A panel on the emulated camera, with the device list read after `env` is in place.
  void MakePanel() {
    panel_ = std::make_unique<CapturePanel>();
    panel_->resize(1400, 860);
    panel_->show();
    ASSERT_TRUE(QTest::qWaitForWindowExposed(panel_.get()));
    panel_->RefreshDevices();
    auto* device = Child<QComboBox>(panel_.get(), "capture_device");
    const int i = device->findData(QString(live_test::kFakeDevice));
    ASSERT_GE(i, 0) << "the emulated camera is not in the device list";
    device->setCurrentIndex(i);
  }
  void Choose(const char* box_name, const QString& text_start) {
    auto* box = Child<QComboBox>(panel_.get(), box_name);
    for (int i = 0; i < box->count(); ++i)
      if (box->itemText(i).startsWith(text_start)) {
        box->setCurrentIndex(i);
        return;
      }
    ADD_FAILURE() << box_name << ": no item starting with " << text_start.toStdString();
  }
  void SetText(const char* name, const QString& text) {
    auto* edit = Child<QLineEdit>(panel_.get(), name);
    edit->setText(text);
    Q_EMIT edit->editingFinished();
  }
  void Click(const char* name) {
    QTest::mouseClick(Child<QPushButton>(panel_.get(), name), Qt::LeftButton);
  }
  void Screenshot(const std::string& name) {
    const char* dir = std::getenv("MIRRORCAP_SCREENSHOT_DIR");
    if (!dir) return;
    QTest::qWait(100);  // pending layout requests (a result line that grew) first
    panel_->grab().save(QString::fromStdString(std::string(dir) + "/" + name + ".png"));
  }
  std::unique_ptr<CapturePanel> panel_;
};

struct NearestFrame {
  int index = -1;    // the fixture frame (frame_NNNN.png) most like the image
  double diff = 1e9;  // their mean absolute difference, grey levels
};
// The fixture frame nearest to a preview image.
NearestFrame NearestFixtureFrame(const QImage& image) {
  const QImage rgb = image.convertToFormat(QImage::Format_RGB888);
  cv::Mat shown(rgb.height(), rgb.width(), CV_8UC3, const_cast<uchar*>(rgb.bits()), rgb.bytesPerLine());
  cv::Mat bgr;
  cv::cvtColor(shown, bgr, cv::COLOR_RGB2BGR);
  NearestFrame best;
  for (const auto& e : fs::directory_iterator(kFaceTake)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("frame_", 0) != 0) continue;
    const cv::Mat frame = cv::imread(e.path().string());
    if (frame.size() != bgr.size()) continue;
    cv::Mat diff;
    cv::absdiff(frame, bgr, diff);
    const cv::Scalar m = cv::mean(diff);
    const double d = (m[0] + m[1] + m[2]) / 3;
    if (d < best.diff) best = {std::stoi(name.substr(6)), d};
  }
  return best;
}
double NearestFixtureFrameDiff(const QImage& image) { return NearestFixtureFrame(image).diff; }

// The median grey level of a square around a point: what a patch of the image looks like,
// whatever thin rings or lines are drawn over it.
int MedianGrey(const QImage& image, QPoint centre, int half) {
  std::vector<int> grey;
  for (int y = centre.y() - half; y <= centre.y() + half; ++y)
    for (int x = centre.x() - half; x <= centre.x() + half; ++x)
      if (image.rect().contains(x, y)) grey.push_back(qGray(image.pixel(x, y)));
  if (grey.empty()) return -1;
  std::nth_element(grey.begin(), grey.begin() + grey.size() / 2, grey.end());
  return grey[grey.size() / 2];
}

}  // namespace

// The device picker lists the emulated camera with the formats, sizes and rates it offers.
TEST_F(Capture, DevicePickerFromTheEnumeration) {
  live_test::FakeEnv env({{"FAKE_V4L2_FORMATS", "MJPG,YUYV"}, {"FAKE_V4L2_SIZES", "640x360,1280x720"},
                          {"FAKE_V4L2_FPS", "30,15"}});
  MakePanel();
  auto* format = Child<QComboBox>(panel_.get(), "capture_format");
  auto* size = Child<QComboBox>(panel_.get(), "capture_size");
  auto* fps = Child<QComboBox>(panel_.get(), "capture_fps");
  ASSERT_EQ(format->count(), 2);
  EXPECT_TRUE(format->itemText(0).startsWith("MJPG")) << format->itemText(0).toStdString();
  EXPECT_TRUE(format->itemText(1).startsWith("YUYV")) << format->itemText(1).toStdString();
  ASSERT_EQ(size->count(), 2);
  EXPECT_EQ(size->itemText(0), "640x360");
  EXPECT_EQ(size->currentText(), "1280x720");  // the largest by default
  ASSERT_EQ(fps->count(), 2);
  EXPECT_EQ(fps->itemText(0), "30 fps");
  EXPECT_EQ(fps->itemText(1), "15 fps");
  EXPECT_EQ(panel_->status_text(), "1 camera found");
}

// The preview shows the camera's frames (the fixture take the emulation plays), with the
// layout's polygons and the detector's markers per view.
TEST_F(Capture, PreviewShowsFramesWithLayoutAndMarkers) {
  // No automatic exposure: it would scale the luma of the fixture's frames.
  live_test::FakeEnv env({{"FAKE_V4L2_FORMATS", "YUYV"}, {"FAKE_V4L2_SIZES", "640x360"},
                          {"FAKE_V4L2_FPS", "30"}, {"FAKE_V4L2_SOURCE", FaceFrames()},
                          {"FAKE_V4L2_NO_AUTO", "1"}});
  MakePanel();
  SetText("capture_layout", QString::fromStdString(kFaceTake + "/layout.json"));
  Child<QCheckBox>(panel_.get(), "capture_detect")->setChecked(true);
  SetText("capture_marker_color", "green");
  Click("capture_preview");
  ASSERT_TRUE(panel_->previewing()) << panel_->status_text().toStdString();
  EXPECT_TRUE(QTest::qWaitFor([&] { return panel_->preview_frames() >= 30; }, 10000))
      << panel_->preview_frames() << " frames; " << panel_->stream_text().toStdString();
  const QImage image = panel_->preview_image();
  ASSERT_EQ(image.size(), QSize(640, 360));
  // YUYV halves the chroma: a few grey levels of difference on average, not a pattern.
  const double diff = NearestFixtureFrameDiff(image);
  EXPECT_LT(diff, 4.0) << "the preview is not a frame of the fixture take";
  std::printf("preview vs nearest fixture frame: mean abs difference %.2f\n", diff);
  EXPECT_TRUE(panel_->stream_text().startsWith("YUYV 640x360")) << panel_->stream_text().toStdString();
  EXPECT_TRUE(panel_->stream_text().contains("skipped (display only)"));

  // Detection on the live frames: every view of the 60-marker face finds most of its dots.
  ASSERT_TRUE(QTest::qWaitFor([&] { return panel_->detection_counts().size() == 3; }, 10000))
      << panel_->detection_text().toStdString();
  const std::vector<int> counts = panel_->detection_counts();
  // Measured: front 60, left 28, right 33 (a mirror sees about half the face).
  EXPECT_GE(counts[0], 54) << panel_->detection_text().toStdString();  // front
  EXPECT_GE(counts[1], 20) << panel_->detection_text().toStdString();  // left mirror
  EXPECT_GE(counts[2], 20) << panel_->detection_text().toStdString();  // right mirror
  for (int c : counts) EXPECT_LE(c, 60);
  EXPECT_TRUE(panel_->detection_text().contains(QString("front %1").arg(counts[0])))
      << panel_->detection_text().toStdString();
  QTest::qWait(200);
  Screenshot("capture_preview");
  if (std::getenv("MIRRORCAP_SCREENSHOT_DIR")) {
    panel_->resize(1366, 700);  // the panel's share of a 1366x768 screen
    Screenshot("capture_preview_1366");
  }
  panel_->StopPreview();
  EXPECT_FALSE(panel_->previewing());
}

// The lock switches the emulated camera's automatic modes off and holds their values, in the
// preview and in the take's metadata.
TEST_F(Capture, LockHoldsExposureGainAndWhiteBalance) {
  live_test::FakeEnv env({{"FAKE_V4L2_FORMATS", "MJPG"}, {"FAKE_V4L2_SIZES", "640x360"},
                          {"FAKE_V4L2_FPS", "30"}});
  MakePanel();
  Click("capture_preview");
  ASSERT_TRUE(panel_->previewing()) << panel_->status_text().toStdString();
  EXPECT_TRUE(panel_->lock_text().startsWith("not locked")) << panel_->lock_text().toStdString();
  Child<QCheckBox>(panel_.get(), "capture_lock")->setChecked(true);  // restarts the preview
  ASSERT_TRUE(panel_->previewing()) << panel_->status_text().toStdString();
  ASSERT_TRUE(QTest::qWaitFor([&] { return panel_->lock_text().startsWith("locked:"); }, 10000))
      << panel_->lock_text().toStdString();
  const QString lock = panel_->lock_text();
  // The emulation's automatic modes off (V4L2 values: manual exposure 1, booleans 0) and the
  // values they had, held.
  for (const char* held : {"auto_exposure=1", "exposure_time_absolute=", "gain_automatic=0", "gain=",
                           "white_balance_automatic=0", "white_balance_temperature="})
    EXPECT_TRUE(lock.contains(held)) << held << " not in: " << lock.toStdString();

  const fs::path out = live_test::TempDir("ui_capture_lock") / "locked.mkv";
  SetText("capture_out", QString::fromStdString(out.string()));
  Child<QDoubleSpinBox>(panel_.get(), "capture_seconds")->setValue(1.0);
  QSignalSpy taken(panel_.get(), &CapturePanel::takeRecorded);
  Click("capture_record");
  ASSERT_TRUE(panel_->recording()) << panel_->status_text().toStdString();
  ASSERT_TRUE(QTest::qWaitFor([&] { return !panel_->recording(); }, 20000));
  ASSERT_EQ(taken.count(), 1) << panel_->status_text().toStdString();
  const nlohmann::json meta = nlohmann::json::parse(test_util::ReadFile(out.parent_path() / "locked.json"));
  EXPECT_TRUE(meta.at("lock").at("requested").get<bool>());
  EXPECT_TRUE(meta.at("lock").at("ok").get<bool>()) << meta.at("lock").dump();
  EXPECT_TRUE(panel_->recording_text().contains("exposure lock: held")) << panel_->recording_text().toStdString();
  // The preview comes back after the take.
  EXPECT_TRUE(panel_->previewing());
}

// A five-second take through the record job: frames written while it runs, fps x 5 frames
// in the file, which replays; takeRecorded and captureEnded("") once.
TEST_F(Capture, RecordFiveSeconds) {
  live_test::FakeEnv env({{"FAKE_V4L2_FORMATS", "MJPG"}, {"FAKE_V4L2_SIZES", "640x360"},
                          {"FAKE_V4L2_FPS", "30"}, {"FAKE_V4L2_SOURCE", FaceFrames()}});
  MakePanel();
  const fs::path out = live_test::TempDir("ui_capture_5s") / "take.mkv";
  SetText("capture_out", QString::fromStdString(out.string()));
  Child<QDoubleSpinBox>(panel_.get(), "capture_seconds")->setValue(5.0);
  Click("capture_preview");
  ASSERT_TRUE(QTest::qWaitFor([&] { return panel_->preview_frames() > 5; }, 10000));
  QSignalSpy taken(panel_.get(), &CapturePanel::takeRecorded);
  QSignalSpy ended(panel_.get(), &CapturePanel::captureEnded);
  Click("capture_record");
  ASSERT_TRUE(panel_->recording()) << panel_->status_text().toStdString();
  EXPECT_FALSE(panel_->previewing());  // the record job holds the camera
  EXPECT_FALSE(Child<QPushButton>(panel_.get(), "capture_record")->isEnabled());
  EXPECT_TRUE(Child<QPushButton>(panel_.get(), "capture_stop")->isEnabled());
  // Halfway: counters running, free disk shown.
  ASSERT_TRUE(QTest::qWaitFor([&] { return panel_->recorded_frames() >= 45; }, 10000))
      << panel_->recording_text().toStdString();
  EXPECT_TRUE(panel_->recording()) << "a 5 s take ended before 1.5 s of frames";
  const QString live = panel_->recording_text();
  EXPECT_TRUE(live.startsWith("recording 0:0")) << live.toStdString();
  EXPECT_TRUE(live.contains(" of 5 s")) << live.toStdString();
  EXPECT_TRUE(live.contains("frames written")) << live.toStdString();
  EXPECT_TRUE(live.contains("0 by the camera, 0 by the recording queue")) << live.toStdString();
  EXPECT_TRUE(panel_->disk_text().startsWith("free disk at " + QString::fromStdString(out.parent_path().string()) + ": "))
      << panel_->disk_text().toStdString();
  Screenshot("capture_recording");
  ASSERT_TRUE(QTest::qWaitFor([&] { return !panel_->recording(); }, 20000));

  ASSERT_EQ(taken.count(), 1) << panel_->status_text().toStdString();
  EXPECT_EQ(taken.at(0).at(0).toString(), QString::fromStdString(out.string()));
  ASSERT_EQ(ended.count(), 1);
  EXPECT_EQ(ended.at(0).at(0).toString(), QString());
  EXPECT_TRUE(panel_->banner_text().isEmpty()) << panel_->banner_text().toStdString();
  const nlohmann::json meta = nlohmann::json::parse(test_util::ReadFile(out.parent_path() / "take.json"));
  const int frames = meta.at("frames").get<int>();
  EXPECT_NEAR(frames, 150, 2) << "30 fps x 5 s";
  EXPECT_EQ(meta.at("end_reason"), "duration_limit");
  EXPECT_TRUE(meta.at("complete").get<bool>());
  EXPECT_EQ(panel_->status_text(), QString("take written: %1, %2 frames, complete")
                                       .arg(QString::fromStdString(out.string()))
                                       .arg(frames));
  EXPECT_EQ(panel_->recorded_frames(), frames);
  auto replay = OpenReplay(out);
  EXPECT_EQ(replay->FrameCount(), frames);
  EXPECT_EQ(replay->FrameSize(), cv::Size(640, 360));
  EXPECT_FALSE(replay->Read(frames - 1).image.empty());
  // The next take gets a fresh name (takes are never overwritten); the preview is back.
  EXPECT_EQ(Child<QLineEdit>(panel_.get(), "capture_out")->text(),
            QString::fromStdString((out.parent_path() / "take_2.mkv").string()));
  EXPECT_TRUE(panel_->previewing());
}

// While a take records the view keeps showing the camera (the preview and the detector are
// consumers of the record job's pipeline, on dropping queues of their own): frames shown go
// up, the image changes from one fixture frame to another and is drawn at full brightness,
// markers are found per view, and the preview's skipped frames are counted apart from the
// take's drops, which stay 0.
TEST_F(Capture, PreviewKeepsRunningWhileATakeRecords) {
  live_test::FakeEnv env({{"FAKE_V4L2_FORMATS", "YUYV"}, {"FAKE_V4L2_SIZES", "640x360"},
                          {"FAKE_V4L2_FPS", "30"}, {"FAKE_V4L2_SOURCE", FaceFrames()},
                          {"FAKE_V4L2_NO_AUTO", "1"}});
  MakePanel();
  SetText("capture_layout", QString::fromStdString(kFaceTake + "/layout.json"));
  Child<QCheckBox>(panel_.get(), "capture_detect")->setChecked(true);
  SetText("capture_marker_color", "green");
  const fs::path out = live_test::TempDir("ui_capture_watch") / "take.mkv";
  SetText("capture_out", QString::fromStdString(out.string()));
  Child<QDoubleSpinBox>(panel_.get(), "capture_seconds")->setValue(4.0);
  // Without a preview first (RecordFiveSeconds has one): the take brings its own view, and
  // its counters stay after it for the checks below.
  Click("capture_record");
  ASSERT_TRUE(panel_->recording()) << panel_->status_text().toStdString();
  EXPECT_FALSE(panel_->previewing());
  EXPECT_FALSE(Child<QCheckBox>(panel_.get(), "capture_detect")->isEnabled());

  // The take's frames arrive in the view.
  ASSERT_TRUE(QTest::qWaitFor([&] { return panel_->preview_frames() >= 10; }, 10000))
      << panel_->preview_frames() << "; " << panel_->stream_text().toStdString();
  ASSERT_TRUE(panel_->recording());
  const int64_t shown_a = panel_->preview_frames();
  const QImage a = panel_->preview_image();
  ASSERT_EQ(a.size(), QSize(640, 360));
  const NearestFrame frame_a = NearestFixtureFrame(a);
  EXPECT_LT(frame_a.diff, 4.0) << "the view does not show a frame of the camera";
  // A later frame of the take: another fixture frame.
  NearestFrame frame_b;
  ASSERT_TRUE(QTest::qWaitFor([&] {
    frame_b = NearestFixtureFrame(panel_->preview_image());
    return frame_b.index != frame_a.index;
  }, 3000)) << "the view stays on fixture frame " << frame_a.index;
  ASSERT_TRUE(panel_->recording());
  const QImage b = panel_->preview_image();
  EXPECT_LT(frame_b.diff, 4.0);
  EXPECT_GT(panel_->preview_frames(), shown_a);
  EXPECT_NE(a, b);
  std::printf("during the take: fixture frame %d (diff %.2f), then %d (diff %.2f); %lld shown\n",
              frame_a.index, frame_a.diff, frame_b.index, frame_b.diff,
              static_cast<long long>(panel_->preview_frames()));

  // Drawn as it is, not dimmed: the middle of the view is the middle of the frame.
  QTest::qWait(60);
  const QImage shown = Child<QWidget>(panel_.get(), "capture_view")->grab().toImage();
  const QImage now = panel_->preview_image();
  const int grey_view = MedianGrey(shown, shown.rect().center(), 12);
  const double scale = std::min((shown.width() - 16.0) / now.width(), (shown.height() - 16.0) / now.height());
  const int grey_frame = MedianGrey(now, now.rect().center(), int(std::lround(12 / scale)));
  std::printf("middle of the view: grey %d; of the frame: %d\n", grey_view, grey_frame);
  EXPECT_GT(grey_frame, 60) << "the fixture face is bright in the middle";
  EXPECT_NEAR(grey_view, grey_frame, 20);

  // Detection on the take's frames, as in the preview.
  ASSERT_TRUE(QTest::qWaitFor([&] { return panel_->detection_counts().size() == 3; }, 5000))
      << panel_->detection_text().toStdString();
  const std::vector<int> counts = panel_->detection_counts();
  EXPECT_GE(counts[0], 54) << panel_->detection_text().toStdString();
  EXPECT_GE(counts[1], 20) << panel_->detection_text().toStdString();
  EXPECT_GE(counts[2], 20) << panel_->detection_text().toStdString();
  EXPECT_TRUE(panel_->detection_text().startsWith("markers found at frame "))
      << panel_->detection_text().toStdString();

  // The counters: the preview's skipped frames on the stream line, the take's drops under Take.
  ASSERT_TRUE(QTest::qWaitFor([&] { return panel_->recorded_frames() >= 45; }, 10000));
  const QString stream = panel_->stream_text();
  EXPECT_TRUE(stream.startsWith("the take's stream: YUYV 640x360 · ")) << stream.toStdString();
  const QRegularExpressionMatch counters =
      QRegularExpression(R"(preview: (\d+) shown, (\d+) skipped \(display only, not the take's\))").match(stream);
  ASSERT_TRUE(counters.hasMatch()) << stream.toStdString();
  EXPECT_GE(counters.captured(1).toInt(), 10) << stream.toStdString();
  EXPECT_TRUE(panel_->recording_text().contains("0 by the camera, 0 by the recording queue"))
      << panel_->recording_text().toStdString();
  Screenshot("capture_recording_preview");
  const int64_t shown_mid = panel_->preview_frames();
  ASSERT_TRUE(QTest::qWaitFor([&] { return !panel_->recording(); }, 20000));

  // The take has every frame; the view showed most of them.
  const nlohmann::json meta = nlohmann::json::parse(test_util::ReadFile(out.parent_path() / "take.json"));
  const int frames = meta.at("frames").get<int>();
  EXPECT_NEAR(frames, 120, 2) << "30 fps x 4 s";
  EXPECT_TRUE(meta.at("complete").get<bool>());
  EXPECT_EQ(meta.at("dropped").at("queue").get<int>(), 0);
  EXPECT_GT(panel_->preview_frames(), shown_mid);
  EXPECT_GE(panel_->preview_frames(), frames / 3) << "the view should show most of the take";
  EXPECT_EQ(panel_->preview_frames() + panel_->preview_skipped(), frames)
      << "every frame of the take is either shown or counted as skipped";
  EXPECT_FALSE(panel_->previewing()) << "no preview ran before the take";
  EXPECT_FALSE(panel_->preview_image().isNull()) << "the take's last frame stays in the view";
}

// The camera vanishes mid-take: the banner says so with the path and the frames kept, the
// take is finalised and replays, and it is still handed on with takeRecorded.
TEST_F(Capture, UnplugMidTakeFinalisesAndSaysSo) {
  live_test::FakeEnv env({{"FAKE_V4L2_FORMATS", "YUYV"}, {"FAKE_V4L2_SIZES", "640x360"},
                          {"FAKE_V4L2_FPS", "30"}, {"FAKE_V4L2_VANISH_AFTER", "60"}});
  MakePanel();
  const fs::path out = live_test::TempDir("ui_capture_unplug") / "take.mkv";
  SetText("capture_out", QString::fromStdString(out.string()));
  QSignalSpy taken(panel_.get(), &CapturePanel::takeRecorded);
  QSignalSpy ended(panel_.get(), &CapturePanel::captureEnded);
  Click("capture_record");  // open-ended: only the unplug ends it
  ASSERT_TRUE(panel_->recording()) << panel_->status_text().toStdString();
  ASSERT_TRUE(QTest::qWaitFor([&] { return !panel_->recording(); }, 20000));
  const nlohmann::json meta = nlohmann::json::parse(test_util::ReadFile(out.parent_path() / "take.json"));
  EXPECT_EQ(meta.at("end_reason"), "device_lost");
  EXPECT_FALSE(meta.at("complete").get<bool>());
  const int frames = meta.at("frames").get<int>();
  EXPECT_GE(frames, 55);
  EXPECT_LE(frames, 60);
  const QString banner = QString("camera disconnected (%1) — the take was finalised: %2, %3 frames")
                             .arg(live_test::kFakeDevice, QString::fromStdString(out.string()))
                             .arg(frames);
  EXPECT_EQ(panel_->banner_text(), banner);
  ASSERT_EQ(taken.count(), 1);
  EXPECT_EQ(taken.at(0).at(0).toString(), QString::fromStdString(out.string()));
  ASSERT_EQ(ended.count(), 1);
  EXPECT_EQ(ended.at(0).at(0).toString(), banner);
  auto replay = OpenReplay(out);
  EXPECT_EQ(replay->FrameCount(), frames);
  EXPECT_FALSE(replay->Read(frames - 1).image.empty());
  EXPECT_FALSE(panel_->previewing());  // no camera to go back to
  Screenshot("capture_unplugged");
}

// Stop ends an open-ended take normally; an output that exists is refused with its path.
TEST_F(Capture, StopEndsATakeAndExistingOutputIsRefused) {
  live_test::FakeEnv env({{"FAKE_V4L2_FORMATS", "MJPG"}, {"FAKE_V4L2_SIZES", "640x360"},
                          {"FAKE_V4L2_FPS", "30"}});
  MakePanel();
  const fs::path out = live_test::TempDir("ui_capture_stop") / "take.mkv";
  SetText("capture_out", QString::fromStdString(out.string()));
  QSignalSpy taken(panel_.get(), &CapturePanel::takeRecorded);
  QSignalSpy ended(panel_.get(), &CapturePanel::captureEnded);
  Click("capture_record");
  ASSERT_TRUE(QTest::qWaitFor([&] { return panel_->recorded_frames() >= 20; }, 10000))
      << panel_->recording_text().toStdString();
  Click("capture_stop");
  ASSERT_TRUE(QTest::qWaitFor([&] { return !panel_->recording(); }, 10000));
  ASSERT_EQ(taken.count(), 1);
  const nlohmann::json meta = nlohmann::json::parse(test_util::ReadFile(out.parent_path() / "take.json"));
  EXPECT_EQ(meta.at("end_reason"), "stop_requested");
  EXPECT_TRUE(meta.at("complete").get<bool>());
  EXPECT_GE(meta.at("frames").get<int>(), 20);
  EXPECT_EQ(OpenReplay(out)->FrameCount(), meta.at("frames").get<int>());

  // The same name again: the job refuses it, naming the file, and nothing is handed on.
  SetText("capture_out", QString::fromStdString(out.string()));
  Click("capture_record");
  ASSERT_TRUE(QTest::qWaitFor([&] { return !panel_->recording(); }, 10000));
  EXPECT_EQ(taken.count(), 1);
  ASSERT_EQ(ended.count(), 2);
  const QString error = ended.at(1).at(0).toString();
  EXPECT_TRUE(error.contains(QString::fromStdString(out.string()))) << error.toStdString();
  EXPECT_EQ(panel_->status_text(), error);
}

// The camera goes away during the preview: the banner names it, the preview stops.
TEST_F(Capture, CameraGoneDuringPreviewShowsTheBanner) {
  live_test::FakeEnv env({{"FAKE_V4L2_FORMATS", "MJPG"}, {"FAKE_V4L2_SIZES", "640x360"},
                          {"FAKE_V4L2_FPS", "30"}, {"FAKE_V4L2_VANISH_AFTER", "20"}});
  MakePanel();
  Click("capture_preview");
  ASSERT_TRUE(panel_->previewing()) << panel_->status_text().toStdString();
  ASSERT_TRUE(QTest::qWaitFor([&] { return !panel_->previewing(); }, 10000));
  EXPECT_EQ(panel_->banner_text(),
            QString("camera disconnected (%1) — the preview stopped").arg(live_test::kFakeDevice));
  EXPECT_TRUE(panel_->status_text().startsWith(QString("preview of %1 ended: ").arg(live_test::kFakeDevice)))
      << panel_->status_text().toStdString();
  EXPECT_GT(panel_->preview_frames(), 0);
  EXPECT_LE(panel_->preview_frames(), 20);
}

// Bad overlay fields: one line naming the field or the file; the preview still runs.
TEST_F(Capture, BadMarkerColourAndLayoutAreNamed) {
  live_test::FakeEnv env({{"FAKE_V4L2_FORMATS", "MJPG"}, {"FAKE_V4L2_SIZES", "640x360"},
                          {"FAKE_V4L2_FPS", "30"}});
  MakePanel();
  const fs::path missing = live_test::TempDir("ui_capture_fields") / "no_layout.json";
  SetText("capture_layout", QString::fromStdString(missing.string()));
  Child<QCheckBox>(panel_.get(), "capture_detect")->setChecked(true);
  SetText("capture_marker_color", "chartreuse");
  Click("capture_preview");
  ASSERT_TRUE(panel_->previewing()) << panel_->status_text().toStdString();
  EXPECT_TRUE(panel_->detection_text().startsWith("marker colour")) << panel_->detection_text().toStdString();
  EXPECT_TRUE(panel_->detection_text().contains("green")) << "the accepted names are listed";
  EXPECT_TRUE(panel_->layout_text().contains(QString::fromStdString(missing.string())))
      << panel_->layout_text().toStdString();
  EXPECT_TRUE(QTest::qWaitFor([&] { return panel_->preview_frames() >= 5; }, 10000));
  EXPECT_TRUE(panel_->detection_counts().empty());
}

// In the window: capture mode (Ctrl+6) records a take, the take goes to the new-session
// dialog, and once tracked it opens in the correction workspace.
TEST_F(Capture, RecordedTakeOpensInTheCorrectionWorkspace) {
  live_test::FakeEnv env({{"FAKE_V4L2_FORMATS", "YUYV"}, {"FAKE_V4L2_SIZES", "640x360"},
                          {"FAKE_V4L2_FPS", "30"}, {"FAKE_V4L2_SOURCE", FaceFrames()},
                          {"FAKE_V4L2_NO_AUTO", "1"}});
  MainWindow window;
  window.resize(1600, 960);
  window.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&window));
  window.activateWindow();
  QTest::keyClick(&window, Qt::Key_6, Qt::ControlModifier);
  ASSERT_EQ(window.mode(), MainWindow::Mode::kCapture);
  CapturePanel* panel = window.capture_panel();
  ASSERT_NE(panel, nullptr);
  ASSERT_TRUE(panel->isVisible());
  auto* device = Child<QComboBox>(panel, "capture_device");
  const int i = device->findData(QString(live_test::kFakeDevice));
  ASSERT_GE(i, 0);  // enumerated when the mode was first shown
  device->setCurrentIndex(i);
  const fs::path out = live_test::TempDir("ui_capture_window") / "take.mkv";
  auto* out_edit = Child<QLineEdit>(panel, "capture_out");
  out_edit->setText(QString::fromStdString(out.string()));
  // 0.4 s: the fixture's 12 frames once (the emulation cycles them: the jump back to frame 0
  // would be a sudden motion for the tracker).
  Child<QDoubleSpinBox>(panel, "capture_seconds")->setValue(0.4);
  QTest::mouseClick(Child<QPushButton>(panel, "capture_record"), Qt::LeftButton);
  ASSERT_TRUE(panel->recording()) << panel->status_text().toStdString();
  ASSERT_TRUE(QTest::qWaitFor([&] { return !panel->recording(); }, 20000));
  const int frames = OpenReplay(out)->FrameCount();
  EXPECT_NEAR(frames, 12, 1);

  NewSessionDialog* dialog = nullptr;
  ASSERT_TRUE(QTest::qWaitFor([&] {
    dialog = window.findChild<NewSessionDialog*>("new_session_dialog");
    return dialog && dialog->isVisible();
  }, 3000)) << "no new-session dialog after the take";
  EXPECT_EQ(dialog->take(), QString::fromStdString(out.string()));
  dialog->layout_edit()->setText(QString::fromStdString(kFaceTake + "/layout.json"));
  dialog->rig_edit()->setText(QString::fromStdString(kFaceTake + "/rig_truth.json"));
  ASSERT_TRUE(dialog->ok_button()->isEnabled());
  QSignalSpy tracked(&window, &MainWindow::trackJobFinished);
  QTest::mouseClick(dialog->ok_button(), Qt::LeftButton);
  ASSERT_TRUE(tracked.wait(60000));
  EXPECT_EQ(tracked.at(0).at(0).toString().toStdString(), "");
  ASSERT_TRUE(window.presenter()->IsOpen());
  EXPECT_EQ(window.mode(), MainWindow::Mode::kCorrect);
  EXPECT_EQ(window.presenter()->LastFrame(), frames - 1);
  // The camera's YUYV frames stored losslessly (ffvhuff): every marker is found.
  EXPECT_EQ(window.presenter()->labels().size(), 60u);
}

int main(int argc, char** argv) {
  // The emulated camera must be in the process before anything opens a device.
  live_test::PreloadEmulationOrReexec(MIRRORCAP_FAKE_V4L2_LIB, argv);
  // The emulated device is not a /dev/video* node: the enumeration probes it by name.
  setenv("MIRRORCAP_V4L2_DEVICES", live_test::kFakeDevice, 1);
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
