#include "mirrorcap/ui/capture_panel.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <string>
#include <system_error>
#include <utility>

#include <QCheckBox>
#include <QComboBox>
#include <QDateTime>
#include <QDir>
#include <QDoubleSpinBox>
#include <QElapsedTimer>
#include <QFileDialog>
#include <QFileInfo>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QPainter>
#include <QPushButton>
#include <QScrollArea>
#include <QScrollBar>
#include <QShowEvent>
#include <QSignalBlocker>
#include <QStandardPaths>
#include <QTimer>
#include <QVBoxLayout>

#include <nlohmann/json.hpp>

#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/jobs/record_job.h"
#include "mirrorcap/live/capture_pipeline.h"
#include "mirrorcap/live/live_camera.h"
#include "mirrorcap/tracking/detector.h"
#include "mirrorcap/tracking/marker_color.h"
#include "mirrorcap/ui/job_runner.h"
#include "ui_text.h"

namespace fs = std::filesystem;

namespace mirrorcap::ui {

namespace {

constexpr int kPreviewPollMs = 30;   // about the camera's frame period
constexpr int kRecordPollMs = 250;   // the job reports its counters twice a second
constexpr double kDetectEveryS = 0.25;  // live detection rate: a check, not tracking

// Same colours as the layout editor, so a view reads the same in every mode.
QColor ViewColor(const ViewRegion& view, int index) {
  if (!view.mirror) return QColor(61, 180, 230);
  return index % 2 ? QColor(240, 160, 60) : QColor(120, 210, 110);
}

QString Bytes(uintmax_t bytes) {
  const double gib = double(bytes) / (1024.0 * 1024 * 1024);
  if (gib >= 1) return QString::number(gib, 'f', 1) + " GiB";
  return QString::number(double(bytes) / (1024.0 * 1024), 'f', 0) + " MiB";
}

QString Clock(qint64 ms) {
  const qint64 s10 = ms / 100;
  return QString("%1:%2.%3")
      .arg(s10 / 600)
      .arg((s10 / 10) % 60, 2, 10, QChar('0'))
      .arg(s10 % 10);
}

// The folder a take's free space is measured at: the nearest existing folder above the
// output (a folder take is created by the recorder).
fs::path SpaceFolder(const fs::path& out) {
  std::error_code ec;
  fs::path dir = fs::absolute(out, ec).parent_path();
  while (!dir.empty() && !fs::is_directory(dir, ec) && dir != dir.root_path()) dir = dir.parent_path();
  return dir.empty() ? fs::current_path(ec) : dir;
}

QString FreeSpaceText(const fs::path& out) {
  const fs::path dir = SpaceFolder(out);
  std::error_code ec;
  const fs::space_info s = fs::space(dir, ec);
  if (ec) return QObject::tr("free disk at %1: unknown (%2)").arg(Q(dir.string()), Q(ec.message()));
  return QObject::tr("free disk at %1: %2").arg(Q(dir.string()), Bytes(s.available));
}

// Keeps the newest frame for the window (PreviewConsumer) and what the stream started with
// (negotiated format, lock report), which PreviewConsumer does not keep.
class PreviewSink : public FrameConsumer {
 public:
  void Consume(ConsumerQueue& queue) override {
    if (queue.WaitStart()) {
      std::lock_guard lock(mutex_);
      info_ = queue.Info();
      started_ = true;
    }
    preview_.Consume(queue);
    std::lock_guard lock(mutex_);
    summary_ = queue.Summary();
    ended_ = true;
  }
  bool Latest(cv::Mat* bgr, int64_t* index) const { return preview_.Latest(bgr, index); }
  bool Info(StreamInfo* info) const {
    std::lock_guard lock(mutex_);
    if (started_) *info = info_;
    return started_;
  }
  bool ended() const {
    std::lock_guard lock(mutex_);
    return ended_;
  }

 private:
  PreviewConsumer preview_;
  mutable std::mutex mutex_;
  StreamInfo info_;
  CaptureSummary summary_;
  bool started_ = false, ended_ = false;
};

// The marker detector on the newest frame every kDetectEveryS, on its own consumer thread
// (a detection of a full frame takes tens of ms: too long for the GUI thread).
class DetectionSink : public FrameConsumer {
 public:
  DetectionSink(std::optional<ViewLayout> layout, const DetectorOptions& options)
      : layout_(std::move(layout)), options_(options) {}

  void Consume(ConsumerQueue& queue) override {
    if (!queue.WaitStart()) return;
    const cv::Size size = queue.Info().config.size;
    // Without a layout matching the stream, the whole image is one view.
    const ViewLayout layout =
        layout_ && layout_->image_size == size ? *layout_ : WholeImageLayout(size);
    std::unique_ptr<MarkerDetector> detector;
    try {
      detector = std::make_unique<MarkerDetector>(layout, options_);
    } catch (const std::exception& e) {
      std::lock_guard lock(mutex_);
      error_ = e.what();
    }
    LiveFramePtr frame;
    uint64_t lost = 0;
    auto last = std::chrono::steady_clock::time_point{};
    while (queue.Pop(&frame, &lost)) {
      const auto now = std::chrono::steady_clock::now();
      if (!detector || now - last < std::chrono::duration<double>(kDetectEveryS)) continue;
      const cv::Mat& bgr = frame->Bgr();
      if (bgr.empty()) continue;
      last = now;
      std::vector<std::vector<Detection>> found;
      try {
        found = detector->Detect(bgr);
      } catch (const std::exception& e) {
        // A consumer that throws ends the whole capture: the preview must outlive the check.
        std::lock_guard lock(mutex_);
        error_ = e.what();
        detector.reset();
        continue;
      }
      std::lock_guard lock(mutex_);
      detections_ = std::move(found);
      frame_ = frame->index;
      view_names_.clear();
      for (const ViewRegion& v : layout.views) view_names_.push_back(v.name);
    }
  }

  // False while no frame was detected; `error` is set when the detector could not be made.
  bool Latest(int64_t* frame, std::vector<std::vector<Detection>>* detections,
              std::vector<std::string>* names, std::string* error) const {
    std::lock_guard lock(mutex_);
    *error = error_;
    if (frame_ < 0) return false;
    *frame = frame_;
    *detections = detections_;
    *names = view_names_;
    return true;
  }

 private:
  const std::optional<ViewLayout> layout_;
  const DetectorOptions options_;
  mutable std::mutex mutex_;
  std::vector<std::vector<Detection>> detections_;
  std::vector<std::string> view_names_;
  int64_t frame_ = -1;
  std::string error_;
};

// What the record job's worker shares with the GUI thread.
struct RecordState {
  std::mutex mutex;
  CaptureProgress progress;  // the job's last status report
  bool has_progress = false;
  std::optional<RecordJobSummary> summary;  // set when RunRecordJob returned
};

// The preview keeps the newest 2 frames, the detector the newest one; both drop, so neither
// can hold up the capture or the take's recorder.
ConsumerOptions PreviewQueue() {
  return {.name = "preview", .may_drop = true, .max_frames = 2, .nice = 5};
}
ConsumerOptions DetectorQueue() {
  return {.name = "detector", .may_drop = true, .max_frames = 1, .nice = 10};
}

}  // namespace

// The camera image with the layout's polygons and the detector's dots.
class CapturePreviewView : public QWidget {
 public:
  explicit CapturePreviewView(QWidget* parent) : QWidget(parent) {
    setMinimumSize(480, 300);
    setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Expanding);
  }
  void SetImage(const QImage& image) {
    image_ = image;
    update();
  }
  void SetLayout(const std::optional<ViewLayout>& layout) {
    layout_ = layout;
    update();
  }
  void SetDetections(std::vector<std::vector<Detection>> detections,
                     std::vector<std::string> names) {
    detections_ = std::move(detections);
    names_ = std::move(names);
    update();
  }
  void ClearDetections() { SetDetections({}, {}); }
  // A red plate in the corner while a take records ("● REC 0:12.3"); empty: none.
  void SetRecording(const QString& label) {
    recording_ = label;
    update();
  }
  // A line over the image (why there is none yet, or what the stream is waiting for).
  void SetMessage(const QString& message) {
    message_ = message;
    update();
  }

 protected:
  void paintEvent(QPaintEvent*) override {
    QPainter p(this);
    p.fillRect(rect(), QColor(22, 23, 26));
    if (!image_.isNull()) {
      const double margin = 8;
      const double s = std::min((width() - 2 * margin) / image_.width(),
                                (height() - 2 * margin) / image_.height());
      const QTransform t(s, 0, 0, s, (width() - s * image_.width()) / 2,
                         (height() - s * image_.height()) / 2);
      p.setRenderHint(QPainter::SmoothPixmapTransform, s < 1.0);
      p.drawImage(t.mapRect(QRectF(0, 0, image_.width(), image_.height())), image_);
      p.setRenderHint(QPainter::Antialiasing, true);
      const bool layout_fits =
          layout_ && layout_->image_size == cv::Size(image_.width(), image_.height());
      if (layout_fits) DrawLayout(p, t);
      DrawDetections(p, t, layout_fits);
    }
    if (!recording_.isEmpty()) {  // the view looks the same recording or not: say which
      QFont f = font();
      f.setBold(true);
      p.setFont(f);
      const QFontMetrics fm(f);
      const QRectF plate(12, 12, fm.horizontalAdvance(recording_) + 16, fm.height() + 8);
      p.setPen(Qt::NoPen);
      p.setBrush(QColor(200, 30, 30, 225));
      p.drawRoundedRect(plate, 3, 3);
      p.setPen(Qt::white);
      p.drawText(plate, Qt::AlignCenter, recording_);
      p.setFont(font());
    }
    const QString message = image_.isNull() && message_.isEmpty()
                                ? tr("no preview: choose a camera and press Start preview")
                                : message_;
    if (!message.isEmpty()) {
      const QFontMetrics fm(font());
      QRectF plate(0, 0, std::min(width() - 16, fm.horizontalAdvance(message) + 16), fm.height() + 8);
      plate.moveCenter(QPointF(width() / 2.0, image_.isNull() ? height() / 2.0 : height() - plate.height()));
      p.setPen(Qt::NoPen);
      p.setBrush(QColor(10, 11, 13, 210));
      p.drawRoundedRect(plate, 3, 3);
      p.setPen(QColor(226, 228, 232));
      p.drawText(plate, Qt::AlignCenter, fm.elidedText(message, Qt::ElideMiddle, int(plate.width()) - 8));
    }
  }

 private:
  void DrawLayout(QPainter& p, const QTransform& t) {
    for (int v = 0; v < int(layout_->views.size()); ++v) {
      const ViewRegion& view = layout_->views[v];
      QPolygonF poly;
      for (const auto& q : view.polygon) poly << t.map(QPointF(q.x, q.y));
      const QColor c = ViewColor(view, v);
      p.setBrush(Qt::NoBrush);
      p.setPen(QPen(c, 2));
      p.drawPolygon(poly);
      QString label = Q(view.name);
      if (v < int(detections_.size())) label += tr(": %1 markers").arg(detections_[v].size());
      Plate(p, label, c, poly.boundingRect());
    }
  }
  void DrawDetections(QPainter& p, const QTransform& t, bool layout_fits) {
    p.setBrush(Qt::NoBrush);
    for (const auto& view : detections_)
      for (const Detection& d : view) {
        const QPointF c = t.map(QPointF(d.u_px, d.v_px));
        const double r = std::max(5.0, d.major_px * t.m11() + 3);
        // Magenta rings: visible on green, blue and red dots and on skin.
        p.setPen(QPen(QColor(10, 11, 13), 3));
        p.drawEllipse(c, r, r);
        p.setPen(QPen(d.partial ? QColor(250, 200, 60) : QColor(255, 60, 220), 1.5));
        p.drawEllipse(c, r, r);
      }
    // Without a layout on the image, the count goes on the image's own plate.
    if (!layout_fits && !detections_.empty() && !names_.empty())
      Plate(p, tr("whole image: %1 markers").arg(detections_[0].size()), QColor(226, 228, 232),
            t.mapRect(QRectF(0, 0, image_.width(), image_.height())));
  }
  void Plate(QPainter& p, const QString& label, const QColor& c, const QRectF& box) {
    QFont f = font();
    f.setBold(true);
    p.setFont(f);
    const QFontMetrics fm(f);
    QRectF plate(0, 0, fm.horizontalAdvance(label) + 12, fm.height() + 4);
    plate.moveCenter(QPointF(box.center().x(), box.top() + plate.height()));
    p.setPen(Qt::NoPen);
    p.setBrush(QColor(10, 11, 13, 190));
    p.drawRoundedRect(plate, 3, 3);
    p.setPen(c);
    p.drawText(plate, Qt::AlignCenter, label);
    p.setFont(font());
  }

  QImage image_;
  std::optional<ViewLayout> layout_;
  std::vector<std::vector<Detection>> detections_;
  std::vector<std::string> names_;
  QString message_;
  QString recording_;
};

struct CapturePanel::Live {
  std::vector<CameraDescription> cameras;
  std::optional<ViewLayout> layout;
  // What the view shows: the sinks of the panel's own preview pipeline, or of the record
  // job's (shared with its worker while the take records; `pipeline` is then null). The
  // pipeline is declared last so it is destroyed (stopped, joined) first.
  std::string device;
  StreamConfig config;  // the take's from its first frame on (zero before)
  std::unique_ptr<LiveCamera> camera;
  std::shared_ptr<PreviewSink> preview;
  std::shared_ptr<DetectionSink> detector;
  std::unique_ptr<CapturePipeline> pipeline;
  int64_t last_index = -1;
  int64_t shown = 0;
  int64_t detected_frame = -1;
  std::vector<int> detection_counts;
  QImage image;
  // The take.
  std::shared_ptr<RecordState> record;
  RecordJobOptions record_options;
  bool resume_preview = false;
  bool recording_stage = false;
  int64_t recorded_frames = 0;
  bool enumerated = false;
};

CapturePanel::CapturePanel(QWidget* parent)
    : QWidget(parent),
      live_(std::make_unique<Live>()),
      runner_(new JobRunner(this)),
      preview_timer_(new QTimer(this)),
      record_timer_(new QTimer(this)),
      elapsed_(std::make_unique<QElapsedTimer>()) {
  BuildUi();
  connect(preview_timer_, &QTimer::timeout, this, &CapturePanel::PollPreview);
  connect(record_timer_, &QTimer::timeout, this, &CapturePanel::PollRecording);
  connect(runner_, &JobRunner::finished, this, &CapturePanel::RecordFinished);
  connect(runner_, &JobRunner::progressed, this, [this](const QString& stage, int, int) {
    // Elapsed time counts from the first frame's stage, not from opening the camera.
    if (stage == "recording" && !live_->recording_stage) {
      live_->recording_stage = true;
      elapsed_->start();
    }
  });
  UpdateButtons();
}

CapturePanel::~CapturePanel() {
  // Before the members go: the job's worker holds only its own copies, but its finished()
  // must not reach a half-destroyed panel.
  if (runner_->running()) runner_->Cancel();
  delete runner_;
  runner_ = nullptr;
  StopPreview();
}

void CapturePanel::BuildUi() {
  auto* root = new QVBoxLayout(this);
  banner_ = new QLabel(this);
  banner_->setObjectName("capture_banner");
  banner_->setWordWrap(true);
  banner_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  banner_->setStyleSheet(
      "QLabel { background: #7a1f1f; color: #ffffff; font-weight: bold; padding: 8px; "
      "border-radius: 3px; }");
  banner_->hide();
  root->addWidget(banner_);

  auto* columns = new QHBoxLayout;
  root->addLayout(columns, 1);
  // A fixed width: the wrapped result lines (long paths) then get the height they need.
  auto* side = new QWidget(this);
  side->setFixedWidth(440);
  auto* form_column = new QVBoxLayout(side);
  form_column->setContentsMargins(0, 0, 0, 0);
  // Scrolls on short screens (1366x768 with the window's bars) rather than squeezing rows.
  auto* side_scroll = new QScrollArea(this);
  side_scroll->setWidget(side);
  side_scroll->setWidgetResizable(true);
  side_scroll->setFrameShape(QFrame::NoFrame);
  side_scroll->setHorizontalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
  side_scroll->setFixedWidth(440 + side_scroll->verticalScrollBar()->sizeHint().width());
  columns->addWidget(side_scroll, 0);

  auto* camera_box = new QGroupBox(tr("Camera"), this);
  auto* camera_form = new QFormLayout(camera_box);
  auto* device_row = new QHBoxLayout;
  device_ = new QComboBox(this);
  device_->setObjectName("capture_device");
  device_->setMinimumContentsLength(24);
  device_->setSizeAdjustPolicy(QComboBox::AdjustToMinimumContentsLengthWithIcon);
  refresh_ = new QPushButton(tr("Refresh"), this);
  refresh_->setObjectName("capture_refresh");
  refresh_->setToolTip(tr("Look for cameras again (V4L2 /dev/video*, libcamera; "
                          "MIRRORCAP_V4L2_DEVICES adds device paths)"));
  device_row->addWidget(device_, 1);
  device_row->addWidget(refresh_);
  camera_form->addRow(tr("Device"), device_row);
  format_ = new QComboBox(this);
  format_->setObjectName("capture_format");
  camera_form->addRow(tr("Format"), format_);
  size_ = new QComboBox(this);
  size_->setObjectName("capture_size");
  camera_form->addRow(tr("Size"), size_);
  fps_ = new QComboBox(this);
  fps_->setObjectName("capture_fps");
  camera_form->addRow(tr("Frame rate"), fps_);
  lock_ = new QCheckBox(tr("Lock exposure, gain and white balance"), this);
  lock_->setObjectName("capture_lock");
  lock_->setToolTip(tr("After 10 frames of warm-up the automatic modes are switched off and "
                       "their current values held, in the preview and in the take"));
  camera_form->addRow(lock_);
  lock_report_ = new QLabel(this);
  lock_report_->setObjectName("capture_lock_report");
  lock_report_->setWordWrap(true);
  camera_form->addRow(lock_report_);
  form_column->addWidget(camera_box);

  auto* overlay_box = new QGroupBox(tr("Preview overlay"), this);
  auto* overlay_form = new QFormLayout(overlay_box);
  auto* layout_row = new QHBoxLayout;
  layout_path_ = new QLineEdit(this);
  layout_path_->setObjectName("capture_layout");
  layout_path_->setPlaceholderText(tr("layout.json (optional)"));
  layout_browse_ = new QPushButton(tr("..."), this);
  layout_row->addWidget(layout_path_, 1);
  layout_row->addWidget(layout_browse_);
  overlay_form->addRow(tr("Layout"), layout_row);
  layout_status_ = new QLabel(this);
  layout_status_->setWordWrap(true);
  overlay_form->addRow(layout_status_);
  detect_ = new QCheckBox(tr("Detect markers (4 frames a second)"), this);
  detect_->setObjectName("capture_detect");
  overlay_form->addRow(detect_);
  marker_color_ = new QLineEdit(Q(kDefaultMarkerColor), this);
  marker_color_->setObjectName("capture_marker_color");
  QStringList names;
  for (const std::string& n : MarkerColorNames()) names << Q(n);
  marker_color_->setToolTip(tr("A colour name (%1) or hsv:H1-H2,S1-S2,V1-V2").arg(names.join(", ")));
  overlay_form->addRow(tr("Marker colour"), marker_color_);
  form_column->addWidget(overlay_box);

  preview_ = new QPushButton(tr("Start preview"), this);
  preview_->setObjectName("capture_preview");
  form_column->addWidget(preview_);

  auto* take_box = new QGroupBox(tr("Take"), this);
  // The result lines under the form, over the group's whole width.
  auto* take_column = new QVBoxLayout(take_box);
  auto* take_form = new QFormLayout;
  take_column->addLayout(take_form);
  auto* out_row = new QHBoxLayout;
  out_ = new QLineEdit(this);
  out_->setObjectName("capture_out");
  out_->setToolTip(tr("take.mkv (Matroska), or a folder for an image sequence; an existing "
                      "take is never overwritten"));
  QString movies = QStandardPaths::writableLocation(QStandardPaths::MoviesLocation);
  if (movies.isEmpty()) movies = QDir::homePath();
  out_->setText(QDir(movies).filePath(
      "take_" + QDateTime::currentDateTime().toString("yyyyMMdd_HHmmss") + ".mkv"));
  auto* out_browse = new QPushButton(tr("..."), this);
  out_row->addWidget(out_, 1);
  out_row->addWidget(out_browse);
  take_form->addRow(tr("Output"), out_row);
  disk_ = new QLabel(this);
  disk_->setObjectName("capture_disk");
  disk_->setWordWrap(true);
  take_form->addRow(disk_);
  codec_ = new QComboBox(this);
  codec_->setObjectName("capture_codec");
  codec_->addItem("ffvhuff", "ffvhuff");
  codec_->addItem("ffv1", "ffv1");
  codec_->setToolTip(tr("Lossless codec for raw formats (YUYV, NV12, GREY) into .mkv; MJPEG "
                        "is stored as the camera sent it"));
  take_form->addRow(tr("Raw codec"), codec_);
  seconds_ = new QDoubleSpinBox(this);
  seconds_->setObjectName("capture_seconds");
  seconds_->setRange(0, 24 * 3600);
  seconds_->setDecimals(1);
  seconds_->setSuffix(" s");
  seconds_->setSpecialValueText(tr("until Stop"));
  take_form->addRow(tr("Stop after"), seconds_);
  auto* buttons = new QHBoxLayout;
  record_ = new QPushButton(tr("Record"), this);
  record_->setObjectName("capture_record");
  stop_ = new QPushButton(tr("Stop"), this);
  stop_->setObjectName("capture_stop");
  buttons->addWidget(record_);
  buttons->addWidget(stop_);
  take_column->addLayout(buttons);
  recording_ = new QLabel(this);
  recording_->setObjectName("capture_recording");
  recording_->setWordWrap(true);
  recording_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  take_column->addWidget(recording_);
  form_column->addWidget(take_box);

  status_ = new QLabel(this);
  status_->setObjectName("capture_status");
  status_->setWordWrap(true);
  status_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  form_column->addWidget(status_);
  form_column->addStretch(1);

  auto* view_column = new QVBoxLayout;
  columns->addLayout(view_column, 1);
  view_ = new CapturePreviewView(this);
  view_->setObjectName("capture_view");
  view_column->addWidget(view_, 1);
  stream_ = new QLabel(this);
  stream_->setObjectName("capture_stream");
  stream_->setWordWrap(true);
  view_column->addWidget(stream_);
  detections_ = new QLabel(this);
  detections_->setObjectName("capture_detections");
  detections_->setWordWrap(true);
  view_column->addWidget(detections_);

  connect(refresh_, &QPushButton::clicked, this, &CapturePanel::RefreshDevices);
  connect(device_, &QComboBox::currentIndexChanged, this, &CapturePanel::DeviceChanged);
  connect(format_, &QComboBox::currentIndexChanged, this, &CapturePanel::FormatChanged);
  connect(size_, &QComboBox::currentIndexChanged, this, &CapturePanel::SizeChanged);
  connect(fps_, &QComboBox::currentIndexChanged, this, &CapturePanel::RestartPreviewIfRunning);
  connect(lock_, &QCheckBox::toggled, this, [this] {
    ShowLockIntent();
    RestartPreviewIfRunning();
  });
  connect(detect_, &QCheckBox::toggled, this, &CapturePanel::RestartPreviewIfRunning);
  connect(marker_color_, &QLineEdit::editingFinished, this, [this] {
    if (detect_->isChecked()) RestartPreviewIfRunning();
  });
  connect(layout_path_, &QLineEdit::editingFinished, this, &CapturePanel::LayoutChanged);
  connect(layout_browse_, &QPushButton::clicked, this, [this] {
    const QString path = QFileDialog::getOpenFileName(this, tr("Layout"), layout_path_->text(),
                                                      tr("Layout (*.json)"));
    if (path.isEmpty()) return;
    layout_path_->setText(path);
    LayoutChanged();
  });
  connect(out_, &QLineEdit::textChanged, this, [this] {
    disk_->setText(FreeSpaceText(out_->text().trimmed().toStdString()));
  });
  connect(out_browse, &QPushButton::clicked, this, [this] {
    const QString path = QFileDialog::getSaveFileName(this, tr("Take"), out_->text(),
                                                      tr("Matroska take (*.mkv)"));
    if (!path.isEmpty()) out_->setText(path);
  });
  connect(preview_, &QPushButton::clicked, this, [this] {
    if (previewing())
      StopPreview();
    else
      StartPreview();
  });
  connect(record_, &QPushButton::clicked, this, &CapturePanel::StartRecording);
  connect(stop_, &QPushButton::clicked, this, &CapturePanel::StopRecording);
  disk_->setText(FreeSpaceText(out_->text().trimmed().toStdString()));
  ShowLockIntent();
  LayoutChanged();
}

void CapturePanel::showEvent(QShowEvent* event) {
  QWidget::showEvent(event);
  // Enumerating opens every device node (and starts libcamera): done when the mode is first
  // shown, not when the window is built.
  if (!live_->enumerated) RefreshDevices();
}

void CapturePanel::RefreshDevices() {
  live_->enumerated = true;
  const QString previous = DeviceId();
  live_->cameras = EnumerateCameras();
  {
    QSignalBlocker block(device_);
    device_->clear();
    for (const CameraDescription& c : live_->cameras)
      device_->addItem(QString("%1 (%2, %3)").arg(Q(c.name), Q(c.id), Q(c.backend)), Q(c.id));
    for (int i = 0; i < device_->count(); ++i) device_->setItemData(i, device_->itemText(i), Qt::ToolTipRole);
    const int keep = device_->findData(previous);
    if (keep >= 0) device_->setCurrentIndex(keep);
  }
  if (live_->cameras.empty())
    SetStatus(tr("no camera found (V4L2 /dev/video*, libcamera); MIRRORCAP_V4L2_DEVICES adds "
                 "device paths"), true);
  else
    SetStatus(Count(qint64(live_->cameras.size()), tr("camera"), tr("cameras")) + tr(" found"), false);
  DeviceChanged();
}

QString CapturePanel::DeviceId() const { return device_->currentData().toString(); }

void CapturePanel::DeviceChanged() {
  {
    QSignalBlocker block(format_);
    format_->clear();
    const int i = device_->currentIndex();
    if (i >= 0 && i < int(live_->cameras.size())) {
      for (const FormatCaps& f : live_->cameras[i].formats) {
        if (!f.convertible) continue;  // MirrorCap cannot convert or record it
        format_->addItem(QString("%1 — %2").arg(Q(FourccToString(f.fourcc)), Q(f.description)),
                         QVariant::fromValue(uint(f.fourcc)));
      }
      if (format_->count() == 0)
        SetStatus(tr("%1: none of its formats can be recorded (MirrorCap converts YUYV, MJPEG, "
                     "NV12, GREY)").arg(DeviceId()), true);
    }
  }
  UpdateButtons();  // Preview and Record need a device
  FormatChanged();
}

void CapturePanel::FormatChanged() {
  {
    QSignalBlocker block(size_);
    size_->clear();
    const int d = device_->currentIndex();
    if (d >= 0 && d < int(live_->cameras.size())) {
      const uint fourcc = format_->currentData().toUInt();
      for (const FormatCaps& f : live_->cameras[d].formats) {
        if (f.fourcc != fourcc) continue;
        int largest = -1;
        for (const FrameSizeCaps& s : f.sizes) {
          const QString text = s.stepwise ? tr("%1x%2 (largest of a range from %3x%4)")
                                                .arg(s.size.width).arg(s.size.height)
                                                .arg(s.min_size.width).arg(s.min_size.height)
                                          : QString("%1x%2").arg(s.size.width).arg(s.size.height);
          size_->addItem(text, QSize(s.size.width, s.size.height));
          if (largest < 0 || s.size.area() > f.sizes[largest].size.area()) largest = size_->count() - 1;
        }
        // The largest by default: capture wants the resolution (the operator can go lower).
        if (largest >= 0) size_->setCurrentIndex(largest);
      }
    }
  }
  SizeChanged();
}

void CapturePanel::SizeChanged() {
  {
    QSignalBlocker block(fps_);
    fps_->clear();
    const int d = device_->currentIndex();
    const uint fourcc = format_->currentData().toUInt();
    const QSize size = size_->currentData().toSize();
    if (d >= 0 && d < int(live_->cameras.size())) {
      for (const FormatCaps& f : live_->cameras[d].formats) {
        if (f.fourcc != fourcc) continue;
        for (const FrameSizeCaps& s : f.sizes) {
          if (QSize(s.size.width, s.size.height) != size) continue;
          std::vector<double> rates;
          for (const FrameInterval& i : s.intervals) rates.push_back(i.Fps());
          if (rates.empty() && s.max_fps > 0) rates = {s.max_fps, s.min_fps};
          std::sort(rates.rbegin(), rates.rend());
          rates.erase(std::unique(rates.begin(), rates.end()), rates.end());
          for (double r : rates)
            if (r > 0) fps_->addItem(QString("%1 fps").arg(r, 0, 'g', 4), r);
          break;
        }
      }
    }
    if (fps_->count() == 0) fps_->addItem(tr("the camera's rate"), 0.0);
  }
  RestartPreviewIfRunning();
}

void CapturePanel::LayoutChanged() {
  const QString path = layout_path_->text().trimmed();
  live_->layout.reset();
  layout_status_->setStyleSheet({});
  if (path.isEmpty()) {
    layout_status_->setText(tr("no layout: the whole image is one view"));
  } else {
    try {
      live_->layout = LoadLayout(path.toStdString());
      QStringList names;
      for (const ViewRegion& v : live_->layout->views) names << Q(v.name);
      layout_status_->setText(tr("%1 views (%2), for %3x%4 frames")
                                  .arg(names.size())
                                  .arg(names.join(", "))
                                  .arg(live_->layout->image_size.width)
                                  .arg(live_->layout->image_size.height));
    } catch (const std::exception& e) {
      layout_status_->setText(Q(e.what()));
      layout_status_->setStyleSheet("color: #ff7a7a;");
    }
  }
  view_->SetLayout(live_->layout);
  if (detect_->isChecked()) RestartPreviewIfRunning();
}

void CapturePanel::ShowLockIntent() {
  lock_report_->setStyleSheet({});
  lock_report_->setText(lock_->isChecked()
                            ? tr("the preview and the take lock after 10 warm-up frames")
                            : tr("not locked: the camera's automatic exposure, gain and white "
                                 "balance stay as they are"));
}

void CapturePanel::RestartPreviewIfRunning() {
  if (previewing()) StartPreview();
}

bool CapturePanel::previewing() const { return live_->pipeline != nullptr; }
bool CapturePanel::recording() const { return runner_ && runner_->running(); }

bool CapturePanel::StartPreview() {
  StopPreview();
  if (recording()) {
    SetStatus(tr("preview: a take is recording (the record job holds the camera)"), true);
    return false;
  }
  const std::string device = DeviceId().toStdString();
  if (device.empty()) {
    SetStatus(tr("device: none chosen (press Refresh)"), true);
    return false;
  }
  banner_->hide();
  Live& L = *live_;
  try {
    auto camera = OpenCamera(device);
    StreamRequest request;
    request.fourcc = format_->currentData().toUInt();
    const QSize size = size_->currentData().toSize();
    request.size = cv::Size(size.width(), size.height());
    request.fps = fps_->currentData().toDouble();
    const StreamConfig config = camera->Configure(request);
    PipelineOptions options;
    options.lock_exposure = lock_->isChecked();
    options.warm_up_frames = lock_->isChecked() ? 10 : 0;  // as the record job: AE settles first
    auto pipeline = std::make_unique<CapturePipeline>(*camera, options);
    MakeViewers();
    pipeline->AddConsumer(L.preview.get(), PreviewQueue());
    if (L.detector) pipeline->AddConsumer(L.detector.get(), DetectorQueue());
    pipeline->Start();
    L.device = device;
    L.config = config;
    L.camera = std::move(camera);
    L.pipeline = std::move(pipeline);
    QString adjusted;
    for (const std::string& a : config.adjustments) adjusted += "; the camera adjusted " + Q(a);
    SetStatus(tr("preview of %1: %2 %3x%4 at %5 fps%6")
                  .arg(Q(device), Q(FourccToString(config.fourcc)))
                  .arg(config.size.width)
                  .arg(config.size.height)
                  .arg(config.fps, 0, 'g', 4)
                  .arg(adjusted),
              false);
    ShowLockIntent();
    view_->SetMessage(lock_->isChecked() ? tr("warming up before the lock ...") : QString());
  } catch (const std::exception& e) {
    L.detector.reset();
    L.preview.reset();
    const QString what = Q(e.what());
    SetStatus(what.contains(Q(device)) ? what : Q(device) + ": " + what, true);
    UpdateButtons();
    return false;
  }
  preview_timer_->start(kPreviewPollMs);
  UpdateButtons();
  return true;
}

void CapturePanel::MakeViewers() {
  Live& L = *live_;
  L.preview = std::make_shared<PreviewSink>();
  L.detector.reset();
  L.last_index = -1;
  L.shown = 0;
  L.detected_frame = -1;
  L.detection_counts.clear();
  detections_->setStyleSheet({});
  detections_->clear();
  view_->ClearDetections();
  if (!detect_->isChecked()) return;
  try {
    DetectorOptions detect;
    detect.color = ParseMarkerColor(marker_color_->text().trimmed().toStdString(), "marker colour");
    L.detector = std::make_shared<DetectionSink>(L.layout, detect);
    detections_->setText(tr("detecting markers (%1) ...").arg(marker_color_->text().trimmed()));
  } catch (const std::exception& e) {
    detections_->setText(Q(e.what()));
    detections_->setStyleSheet("color: #ff7a7a;");
  }
}

void CapturePanel::StopPreview() {
  Live& L = *live_;
  preview_timer_->stop();
  if (L.pipeline) {
    L.pipeline->RequestStop();
    L.pipeline->Wait();
  }
  L.pipeline.reset();
  L.detector.reset();
  L.preview.reset();
  L.camera.reset();
  if (view_) view_->SetMessage({});
  UpdateButtons();
}

void CapturePanel::PollPreview() {
  Live& L = *live_;
  if (!L.preview) return;
  cv::Mat bgr;
  int64_t index = -1;
  if (L.preview->Latest(&bgr, &index) && index != L.last_index) {
    L.last_index = index;
    ++L.shown;
    L.image = BgrToQImage(bgr);
    view_->SetImage(L.image);
    view_->SetMessage({});
  }
  if (L.detector) {
    int64_t frame = -1;
    std::vector<std::vector<Detection>> found;
    std::vector<std::string> names;
    std::string error;
    if (L.detector->Latest(&frame, &found, &names, &error) && frame != L.detected_frame) {
      L.detected_frame = frame;
      L.detection_counts.clear();
      QStringList parts;
      for (size_t v = 0; v < found.size(); ++v) {
        L.detection_counts.push_back(int(found[v].size()));
        parts << QString("%1 %2").arg(v < names.size() ? Q(names[v]) : QString::number(v)).arg(found[v].size());
      }
      detections_->setText(tr("markers found at frame %1: %2").arg(frame).arg(parts.join(" · ")));
      view_->SetDetections(std::move(found), std::move(names));
    } else if (!error.empty()) {
      detections_->setText(Q(error));
      detections_->setStyleSheet("color: #ff7a7a;");
    }
  }
  StreamInfo info;
  const bool started = L.preview->Info(&info);
  if (started) {
    L.config = info.config;
    if (info.lock_requested) {
      QStringList held;
      for (const std::string& h : info.lock.held) held << Q(h);
      QString text = (info.lock.ok ? tr("locked: %1") : tr("lock incomplete: held %1"))
                         .arg(held.isEmpty() ? tr("nothing") : held.join(", "));
      for (const std::string& problem : info.lock.problems) text += "; " + Q(problem);
      lock_report_->setText(text);
      lock_report_->setStyleSheet(info.lock.ok ? QString() : QString("color: #ffb347;"));
    }
  }
  // The panel's own preview, or the take's pipeline through the job's status reports.
  CaptureProgress p;
  if (L.pipeline) {
    p = L.pipeline->GetProgress();
  } else if (L.record) {
    std::lock_guard lock(L.record->mutex);
    p = L.record->progress;
  }
  if (!L.pipeline && !started) {
    stream_->setText(tr("the take's stream: waiting for its first frame ..."));
    return;
  }
  // Frames the preview did not show (the newest frame's index says how many came): it keeps
  // only the newest, so these are display only, never a loss of the take, whose own drops
  // are counted under Take; the camera's drops are counted apart.
  const int64_t skipped = preview_skipped();
  const QString layout_note =
      L.layout && L.layout->image_size != L.config.size
          ? tr(" · layout.json is %1x%2, the stream %3x%4: polygons not drawn")
                .arg(L.layout->image_size.width).arg(L.layout->image_size.height)
                .arg(L.config.size.width).arg(L.config.size.height)
          : QString();
  stream_->setText((L.pipeline ? tr("%1 %2x%3 · %4 fps measured · preview: %5 shown, %6 skipped "
                                    "(display only) · %7 dropped by the camera%8")
                               : tr("the take's stream: %1 %2x%3 · %4 fps · preview: %5 shown, "
                                    "%6 skipped (display only, not the take's) · %7 dropped by "
                                    "the camera%8"))
                       .arg(Q(FourccToString(L.config.fourcc)))
                       .arg(L.config.size.width)
                       .arg(L.config.size.height)
                       .arg(p.fps, 0, 'f', 1)
                       .arg(L.shown)
                       .arg(skipped)
                       .arg(p.driver_dropped)
                       .arg(layout_note));
  if (L.pipeline && L.preview->ended()) {
    const CaptureSummary summary = L.pipeline->Wait();
    const QString device = Q(L.device);
    StopPreview();
    if (summary.end == CaptureEnd::kDeviceLost) {
      ShowBanner(tr("camera disconnected (%1) — the preview stopped").arg(device));
      SetStatus(tr("preview of %1 ended: %2").arg(device, Q(summary.message)), true);
    } else
      SetStatus(tr("preview of %1 ended: %2: %3").arg(device, Q(CaptureEndName(summary.end)),
                                                      Q(summary.message)), true);
  }
}

bool CapturePanel::StartRecording() {
  if (recording()) {
    SetStatus(tr("record: a take is already recording"), true);
    return false;
  }
  RecordJobOptions o;
  o.device = DeviceId().toStdString();
  if (o.device.empty()) {
    SetStatus(tr("device: none chosen (press Refresh)"), true);
    return false;
  }
  const QString out = out_->text().trimmed();
  if (out.isEmpty()) {
    SetStatus(tr("output: empty (a take.mkv or a folder for an image sequence)"), true);
    return false;
  }
  o.request.fourcc = format_->currentData().toUInt();
  const QSize size = size_->currentData().toSize();
  o.request.size = cv::Size(size.width(), size.height());
  o.request.fps = fps_->currentData().toDouble();
  o.request.buffer_count = 8;  // as `mirrorcap record`
  o.recorder.out = fs::absolute(out.toStdString());
  o.recorder.raw_codec = codec_->currentData().toString().toStdString();
  o.max_seconds = seconds_->value();
  o.lock_exposure = lock_->isChecked();
  std::string why;
  if (!o.Check(&why)) {
    SetStatus(tr("record: %1").arg(Q(why)), true);
    return false;
  }
  // The recorder wants the output's folder to exist (the default is ~/Videos).
  const fs::path parent = o.recorder.out.parent_path();
  if (!parent.empty() && !QDir().mkpath(Q(parent.string()))) {
    SetStatus(tr("output: cannot create the folder %1").arg(Q(parent.string())), true);
    return false;
  }
  Live& L = *live_;
  L.resume_preview = previewing();
  StopPreview();  // one reader per V4L2 device: the job opens it itself
  banner_->hide();
  // The view watches the take: the preview's and the detector's consumers go into the job's
  // pipeline beside the recorder, each on a dropping queue of its own.
  MakeViewers();
  o.preview_consumers.push_back({L.preview, PreviewQueue()});
  if (L.detector) o.preview_consumers.push_back({L.detector, DetectorQueue()});
  L.device = o.device;
  L.config = {};
  view_->SetMessage(o.lock_exposure ? tr("recording: warming up before the lock ...")
                                    : tr("recording: opening %1 ...").arg(Q(o.device)));
  stream_->setText(tr("the take's stream: waiting for its first frame ..."));
  L.record = std::make_shared<RecordState>();
  L.record_options = o;
  L.record_options.preview_consumers.clear();  // the job holds them; the panel keeps L.preview
  L.recording_stage = false;
  L.recorded_frames = 0;
  elapsed_->invalidate();
  std::shared_ptr<RecordState> state = L.record;
  runner_->Start([state, o](JobContext& context) -> std::string {
    RecordJobSummary summary = RunRecordJob(o, context, [state](const CaptureProgress& p) {
      std::lock_guard lock(state->mutex);
      state->progress = p;
      state->has_progress = true;
    });
    const int64_t frames = summary.take.frames_written;
    const std::string message = summary.message;
    {
      std::lock_guard lock(state->mutex);
      state->summary = std::move(summary);
    }
    return frames > 0 ? std::string() : o.device + ": no frame recorded (" + message + ")";
  });
  SetStatus(tr("recording %1 from %2 ...").arg(Q(o.recorder.out.string()), Q(o.device)), false);
  recording_->setText(tr("opening %1 ...").arg(Q(o.device)));
  record_timer_->start(kRecordPollMs);
  preview_timer_->start(kPreviewPollMs);
  UpdateButtons();
  return true;
}

void CapturePanel::StopRecording() {
  if (!recording()) return;
  runner_->Cancel();
  SetStatus(tr("stopping: the recorder drains its queue and finalises the file ..."), false);
}

void CapturePanel::PollRecording() {
  Live& L = *live_;
  if (!L.record) return;
  CaptureProgress p;
  bool has = false;
  {
    std::lock_guard lock(L.record->mutex);
    p = L.record->progress;
    has = L.record->has_progress;
  }
  const RecordJobOptions& o = L.record_options;
  if (!has) {
    recording_->setText(
        (o.lock_exposure ? tr("opening %1, warming up and locking ...") : tr("opening %1 ..."))
            .arg(Q(o.device)));
    return;
  }
  // The recorder's queue is the record job's consumers[0] (the view's follow, with drops of
  // their own): what it took minus what still waits is what reached the writer.
  const int64_t taken = p.consumers.empty() ? 0 : p.consumers[0].delivered;
  const int64_t waiting = p.queue_frames.empty() ? 0 : int64_t(p.queue_frames[0]);
  const int64_t lost = p.consumers.empty() ? 0 : p.consumers[0].dropped;
  L.recorded_frames = std::max<int64_t>(0, taken - waiting);
  const qint64 ms = elapsed_->isValid() ? elapsed_->elapsed() : 0;
  const QString limit = o.max_seconds > 0 ? tr(" of %1 s").arg(o.max_seconds) : QString();
  disk_->setText(FreeSpaceText(o.recorder.out));  // the take is filling it
  view_->SetRecording(tr("● REC %1").arg(Clock(ms)));
  recording_->setText(tr("recording %1%2 · %3 frames written · %4 fps\ndropped: %5 by the "
                         "camera, %6 by the recording queue (%7 waiting)")
                          .arg(Clock(ms), limit)
                          .arg(L.recorded_frames)
                          .arg(p.fps, 0, 'f', 1)
                          .arg(p.driver_dropped)
                          .arg(lost)
                          .arg(waiting));
}

void CapturePanel::RecordFinished(const QString& error, bool cancelled) {
  Live& L = *live_;
  record_timer_->stop();
  std::optional<RecordJobSummary> summary;
  if (L.record) {
    std::lock_guard lock(L.record->mutex);
    summary = L.record->summary;
    if (summary) {  // the stream line's last counters are the take's final ones
      L.record->progress.fps = summary->capture.measured_fps;
      L.record->progress.driver_dropped = summary->capture.driver_dropped;
    }
  }
  const QString device = Q(L.record_options.device);
  // The job has joined its threads: show the take's last frame, then let its viewers go.
  view_->SetRecording({});
  PollPreview();
  StopPreview();
  if (summary && summary->take.frames_written > 0)
    view_->SetMessage(summary->take.end_reason == "device_lost"
                          ? tr("the take's last frame (the camera went away)")
                          : tr("the take ended: its last frame (Start preview for the camera)"));
  UpdateButtons();
  if (!summary) {  // the job threw before the take began (device, output, format)
    const QString line = error.isEmpty() ? tr("record: ended without a summary") : error;
    stream_->setText(tr("no preview"));
    if (L.resume_preview) StartPreview();
    SetStatus(line, true);
    recording_->clear();
    Q_EMIT captureEnded(line);
    return;
  }
  const TakeSummary& take = summary->take;
  const QString path = Q(take.video.string());
  const int64_t frames = take.frames_written;
  L.recorded_frames = frames;
  const int64_t missing = take.dropped_by_camera + take.lost_in_queue + take.lost_writing;
  // The lock the take made, from its metadata (the job's summary does not carry it).
  QString lock_line;
  if (L.record_options.lock_exposure) {
    try {
      std::ifstream in(take.metadata);
      const nlohmann::json meta = nlohmann::json::parse(in);
      const auto& lock = meta.at("lock");
      lock_line = lock.at("ok").get<bool>()
                      ? tr("\nexposure lock: held %1 value(s)").arg(lock.at("held").size())
                      : tr("\nexposure lock incomplete: %1").arg(Q(lock.at("problems").dump()));
    } catch (const std::exception& e) {
      lock_line = tr("\nexposure lock: %1: %2").arg(Q(take.metadata.string()), Q(e.what()));
    }
  }
  disk_->setText(FreeSpaceText(L.record_options.recorder.out));
  recording_->setText(tr("take: %1 · %2 frames · %3 fps · %4 s\ndropped: %5 by the camera, %6 "
                         "in the queue, %7 writing · end: %8%9")
                          .arg(path)
                          .arg(frames)
                          .arg(summary->capture.measured_fps, 0, 'f', 2)
                          .arg(summary->capture.duration_s, 0, 'f', 2)
                          .arg(take.dropped_by_camera)
                          .arg(take.lost_in_queue)
                          .arg(take.lost_writing)
                          .arg(Q(take.end_reason), lock_line));
  for (const std::string& a : summary->stream.adjustments)
    recording_->setText(recording_->text() + tr("\nthe camera adjusted %1").arg(Q(a)));
  ProposeNextOutput();
  // The preview first, so that its start does not hide the take's result line or banner.
  if (L.resume_preview && take.end_reason != "device_lost") StartPreview();
  const bool asked = take.end_reason == "frame_limit" || take.end_reason == "duration_limit" ||
                     take.end_reason == "stop_requested";
  // Stop before a take's time limit interrupts it: the operator's own end, not an error.
  const bool stopped_early = cancelled && take.end_reason == "interrupted";
  QString end_error;
  if (take.end_reason == "device_lost") {
    end_error = tr("camera disconnected (%1) — the take was finalised: %2, %3 frames")
                    .arg(device, path).arg(frames);
    ShowBanner(end_error);
    SetStatus(tr("take ended: %1: %2").arg(Q(take.end_reason), Q(take.message)), true);
  } else if (!asked && !stopped_early) {
    end_error = tr("the take ended early (%1: %2) — it was finalised: %3, %4 frames")
                    .arg(Q(take.end_reason), Q(take.message), path)
                    .arg(frames);
    ShowBanner(end_error);
    SetStatus(tr("take ended: %1: %2").arg(Q(take.end_reason), Q(take.message)), true);
  } else if (stopped_early) {
    SetStatus(tr("take stopped before its %1 s limit: %2, %3 frames (take.json marks it "
                 "incomplete)").arg(L.record_options.max_seconds).arg(path).arg(frames), false);
  } else {
    SetStatus(missing == 0 ? tr("take written: %1, %2 frames, complete").arg(path).arg(frames)
                           : tr("take written: %1, %2 frames, %3 missing (see %4)")
                                 .arg(path).arg(frames).arg(missing)
                                 .arg(Q(take.metadata.string())),
              missing != 0);
  }
  if (frames > 0) Q_EMIT takeRecorded(path);
  Q_EMIT captureEnded(end_error);
}

void CapturePanel::ProposeNextOutput() {
  // Takes are never overwritten: once this name is taken, offer the next one.
  const QString current = out_->text().trimmed();
  std::error_code ec;
  if (current.isEmpty() || !fs::exists(current.toStdString(), ec)) return;
  const QFileInfo info(current);
  QString stem = info.completeBaseName();
  const QString suffix = info.suffix().isEmpty() ? QString() : "." + info.suffix();
  int n = 2;
  const int us = stem.lastIndexOf('_');
  bool numbered = false;
  if (us > 0) {
    const int k = stem.mid(us + 1).toInt(&numbered);
    if (numbered && k >= 2 && k < 10000) {
      n = k + 1;
      stem = stem.left(us);
    }
  }
  for (;; ++n) {
    const QString next = info.dir().filePath(QString("%1_%2%3").arg(stem).arg(n).arg(suffix));
    if (!fs::exists(next.toStdString(), ec)) {
      out_->setText(next);
      return;
    }
  }
}

void CapturePanel::UpdateButtons() {
  const bool rec = runner_ && runner_->running();
  const bool has_device = device_ && !DeviceId().isEmpty();
  preview_->setText(rec ? tr("Preview: the take's frames") : previewing() ? tr("Stop preview")
                                                                          : tr("Start preview"));
  preview_->setEnabled(!rec && has_device);
  record_->setEnabled(!rec && has_device);
  stop_->setEnabled(rec);
  // The overlay too: the take's detector and layout are fixed when it starts.
  for (QWidget* w : std::initializer_list<QWidget*>{device_, refresh_, format_, size_, fps_, lock_,
                                                    out_, codec_, seconds_, layout_path_,
                                                    layout_browse_, detect_, marker_color_})
    w->setEnabled(!rec);
}

void CapturePanel::SetStatus(const QString& text, bool error) {
  status_->setText(text);
  status_->setStyleSheet(error ? "color: #ff7a7a;" : QString());
}

void CapturePanel::ShowBanner(const QString& text) {
  banner_->setText(text);
  banner_->show();
}

QString CapturePanel::status_text() const { return status_->text(); }
QString CapturePanel::stream_text() const { return stream_->text(); }
QString CapturePanel::lock_text() const { return lock_report_->text(); }
QString CapturePanel::recording_text() const { return recording_->text(); }
QString CapturePanel::disk_text() const { return disk_->text(); }
QString CapturePanel::banner_text() const { return banner_->isHidden() ? QString() : banner_->text(); }
QString CapturePanel::detection_text() const { return detections_->text(); }
QString CapturePanel::layout_text() const { return layout_status_->text(); }
QImage CapturePanel::preview_image() const { return live_->image; }
int64_t CapturePanel::preview_frames() const { return live_->shown; }
int64_t CapturePanel::preview_skipped() const {
  return std::max<int64_t>(0, live_->last_index + 1 - live_->shown);
}
std::vector<int> CapturePanel::detection_counts() const { return live_->detection_counts; }
int64_t CapturePanel::recorded_frames() const { return live_->recorded_frames; }

}  // namespace mirrorcap::ui
