#include "mirrorcap/ui/calibrate_panel.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <map>
#include <set>

#include <QCheckBox>
#include <QFileDialog>
#include <QDir>
#include <QFileInfo>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QLabel>
#include <QLineEdit>
#include <QProgressBar>
#include <QPushButton>
#include <QSplitter>
#include <QTabWidget>
#include <QTableWidget>
#include <QVBoxLayout>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/calib/target.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/jobs/calibrate_job.h"
#include "mirrorcap/ui/image_tile.h"
#include "mirrorcap/ui/job_runner.h"
#include "mirrorcap/ui/rig_sketch.h"
#include "ui_text.h"

namespace fs = std::filesystem;

namespace mirrorcap::ui {

namespace {
// Corner colours per view (BGR), the front view first.
const cv::Scalar kViewColours[] = {{80, 220, 80}, {240, 160, 60}, {60, 140, 250}, {220, 80, 220}};
constexpr int kFirstViewColumn = 1;

QString Px(double x) { return QString::number(x, 'f', 3); }
}  // namespace

struct CalibratePanel::Run {
  CalibrateJobOptions options;
  CalibrateJobSummary summary;
  TargetSpec target;
  std::vector<std::string> view_names;  // the rig's views, in layout order
  cv::Mat plot;                         // the residual plot, BGR
  std::unique_ptr<FrameSource> frames;  // opened on the GUI thread when a frame is shown
};

CalibratePanel::CalibratePanel(QWidget* parent) : QWidget(parent), runner_(new JobRunner(this)) {
  setObjectName("calibrate_panel");
  auto* split = new QSplitter(Qt::Horizontal, this);
  auto* outer = new QHBoxLayout(this);
  outer->addWidget(split);

  // Left: the form, the run controls and the result.
  auto* left = new QWidget(split);
  auto* lv = new QVBoxLayout(left);
  auto* box = new QGroupBox(tr("Board take"), left);
  auto* form = new QFormLayout(box);
  form->setFieldGrowthPolicy(QFormLayout::AllNonFixedFieldsGrow);
  auto path_row = [&](QLineEdit*& edit, const char* name, const QString& label, const QString& tip,
                      const QString& title, bool save, bool folder_or_file) {
    auto* row = new QWidget(box);
    auto* h = new QHBoxLayout(row);
    h->setContentsMargins(0, 0, 0, 0);
    edit = new QLineEdit(row);
    edit->setObjectName(name);
    edit->setToolTip(tip);
    auto* browse = new QPushButton(tr("…"), row);
    browse->setToolTip(tr("Choose"));
    browse->setMaximumWidth(32);
    QLineEdit* e = edit;
    connect(browse, &QPushButton::clicked, this,
            [this, e, title, save, folder_or_file] { Browse(e, title, save, folder_or_file); });
    h->addWidget(edit, 1);
    h->addWidget(browse);
    form->addRow(label, row);
  };
  path_row(input_, "calib_input", tr("Frames"),
           tr("Image folder or video of the board waved in front of the rig (--input)"),
           tr("Board take"), false, true);
  path_row(layout_, "calib_layout", tr("Layout"),
           tr("layout.json; empty: intrinsics only, the whole image one view (--layout)"),
           tr("Layout"), false, false);
  target_ = new QLineEdit(CalibrateJobOptions{}.target.c_str(), box);
  target_->setObjectName("calib_target");
  target_->setToolTip(tr("chessboard:<W>x<H>:<square_mm> (inner corners) or\n"
                         "charuco:<squares_x>x<squares_y>:<square_mm>:<marker_mm>:<dictionary>"));
  form->addRow(tr("Target"), target_);
  path_row(intrinsics_, "calib_intrinsics", tr("Start camera"),
           tr("A camera model (rig.json or camera json) to start from (--intrinsics); optional"),
           tr("Camera model"), false, false);
  fix_intrinsics_ = new QCheckBox(tr("keep the start camera fixed"), box);
  fix_distortion_ = new QCheckBox(tr("keep the distortion fixed"), box);
  fix_k3_ = new QCheckBox(tr("keep k3 fixed"), box);
  form->addRow(QString(), fix_intrinsics_);
  form->addRow(QString(), fix_distortion_);
  form->addRow(QString(), fix_k3_);
  path_row(out_, "calib_out", tr("Write"), tr("rig.json to write (--out)"), tr("Save rig"), true,
           false);
  lv->addWidget(box);
  auto* buttons = new QHBoxLayout;
  calibrate_ = new QPushButton(tr("Calibrate"), left);
  calibrate_->setObjectName("calibrate");
  cancel_ = new QPushButton(tr("Cancel"), left);
  cancel_->setEnabled(false);
  buttons->addWidget(calibrate_);
  buttons->addWidget(cancel_);
  lv->addLayout(buttons);
  progress_ = new QProgressBar(left);
  progress_->setTextVisible(true);
  progress_->setFormat(tr("idle"));
  progress_->setValue(0);
  lv->addWidget(progress_);
  result_ = new QLabel(tr("Choose the board frames and the layout, then Calibrate."), left);
  result_->setObjectName("calib_result");
  result_->setWordWrap(true);
  result_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  result_->setAlignment(Qt::AlignTop | Qt::AlignLeft);
  lv->addWidget(result_, 1);

  // Centre: the selected frame's corners over the frame table.
  auto* centre = new QSplitter(Qt::Vertical, split);
  corners_ = new ImageTile(tr("Detected corners"), centre);
  corners_->SetPlaceholder(tr("After Calibrate: the selected frame with each view's detected "
                              "corners"));
  frames_ = new QTableWidget(centre);
  frames_->setObjectName("calib_frames");
  frames_->setSelectionBehavior(QAbstractItemView::SelectRows);
  frames_->setSelectionMode(QAbstractItemView::SingleSelection);
  frames_->setEditTriggers(QAbstractItemView::NoEditTriggers);
  frames_->verticalHeader()->hide();
  frames_->setToolTip(tr("Uncheck a frame to leave it out of the next run (--exclude-frames)"));
  centre->setStretchFactor(0, 3);
  centre->setStretchFactor(1, 2);

  // Right: residuals and the rig.
  auto* tabs = new QTabWidget(split);
  residuals_ = new ImageTile(tr("Residuals per view and frame"), tabs);
  residuals_->SetPlaceholder(tr("After Calibrate: the reprojection residuals per view and frame"));
  sketch_ = new RigSketch(tabs);
  tabs->addTab(sketch_, tr("Rig"));
  tabs->addTab(residuals_, tr("Residuals"));
  split->setStretchFactor(0, 0);
  split->setStretchFactor(1, 3);
  split->setStretchFactor(2, 2);

  connect(calibrate_, &QPushButton::clicked, this, [this] { Calibrate(); });
  connect(cancel_, &QPushButton::clicked, this, &CalibratePanel::Cancel);
  connect(input_, &QLineEdit::editingFinished, this, &CalibratePanel::InputChanged);
  connect(runner_, &JobRunner::progressed, this, [this](const QString& stage, int done, int total) {
    progress_->setRange(0, std::max(0, total));
    progress_->setValue(std::max(0, done));
    progress_->setFormat(total > 0 ? stage + QStringLiteral(" %v / %m") : stage);
  });
  connect(runner_, &JobRunner::finished, this, &CalibratePanel::Finished);
  connect(frames_, &QTableWidget::currentCellChanged, this, [this](int row, int, int, int) {
    if (row >= 0 && !filling_) ShowFrame(frames_->item(row, 0)->data(Qt::UserRole).toInt());
  });
  connect(frames_, &QTableWidget::itemChanged, this, [this](QTableWidgetItem* item) {
    if (filling_ || item->column() != 0 || !run_) return;
    // Say what the next run will do with the frame.
    const int frame = item->data(Qt::UserRole).toInt();
    const bool was = run_->options.exclude_frames.end() !=
                     std::find(run_->options.exclude_frames.begin(),
                               run_->options.exclude_frames.end(), frame);
    const bool now = item->checkState() != Qt::Checked;
    if (QTableWidgetItem* status = frames_->item(item->row(), frames_->columnCount() - 1))
      if (was != now) status->setText(now ? tr("left out of the next run") : tr("back in the next run"));
    const int n = int(excluded_frames().size());
    calibrate_->setText(n ? tr("Run again without %1").arg(Count(n, tr("frame"), tr("frames")))
                          : tr("Run again"));
  });
}

CalibratePanel::~CalibratePanel() = default;

QString CalibratePanel::Browse(QLineEdit* edit, const QString& title, bool save,
                               bool folder_or_file) {
  QString path;
  if (save)
    path = QFileDialog::getSaveFileName(this, title, edit->text(), tr("JSON (*.json)"));
  else if (folder_or_file)
    path = QFileDialog::getExistingDirectory(this, title, edit->text());
  else
    path = QFileDialog::getOpenFileName(this, title, edit->text());
  if (!path.isEmpty()) {
    edit->setText(path);
    if (edit == input_) InputChanged();
  }
  return path;
}

void CalibratePanel::SetInput(const QString& board_take, const QString& layout,
                              const QString& target, const QString& rig_out) {
  input_->setText(board_take);
  layout_->setText(layout);
  if (!target.isEmpty()) target_->setText(target);
  out_->setText(rig_out);
  InputChanged();
}

void CalibratePanel::InputChanged() {
  const QString input = input_->text().trimmed();
  if (out_->text().trimmed().isEmpty() && !input.isEmpty()) {
    // Beside the frames: in the folder of photos, or beside the video.
    const QFileInfo info(input);
    out_->setText(QDir(info.isDir() ? info.absoluteFilePath() : info.absolutePath()).filePath("rig.json"));
  }
  // Another take: the last run's frames (and what was left out of them) do not apply to it.
  if (run_ && Q(run_->options.input.string()) != input) {
    run_.reset();
    FillTable();
    corners_->SetImage({}, {});
    residuals_->SetImage({}, {});
    sketch_->Clear();
    calibrate_->setText(tr("Calibrate"));
  }
}

bool CalibratePanel::running() const { return runner_->running(); }
QString CalibratePanel::result_text() const { return result_->text(); }
QString CalibratePanel::written_rig() const { return run_ ? Q(run_->options.out.string()) : QString(); }

void CalibratePanel::Cancel() {
  if (!runner_->running()) return;
  runner_->Cancel();
  progress_->setFormat(tr("cancelling (at the end of the current stage)"));
}

QList<int> CalibratePanel::excluded_frames() const {
  QList<int> out;
  for (int r = 0; r < frames_->rowCount(); ++r)
    if (frames_->item(r, 0)->checkState() != Qt::Checked)
      out << frames_->item(r, 0)->data(Qt::UserRole).toInt();
  std::sort(out.begin(), out.end());
  return out;
}

int CalibratePanel::frame_rows() const { return frames_->rowCount(); }

bool CalibratePanel::SetFrameExcluded(int frame, bool excluded) {
  for (int r = 0; r < frames_->rowCount(); ++r) {
    QTableWidgetItem* item = frames_->item(r, 0);
    if (item->data(Qt::UserRole).toInt() != frame) continue;
    item->setCheckState(excluded ? Qt::Unchecked : Qt::Checked);
    return true;
  }
  return false;
}

QString CalibratePanel::Command() const {
  QStringList c = {"mirrorcap", "calibrate", "--input", ShellWord(input_->text().trimmed())};
  if (!layout_->text().trimmed().isEmpty()) c << "--layout" << ShellWord(layout_->text().trimmed());
  c << "--target" << ShellWord(target_->text().trimmed());
  c << "--out" << ShellWord(out_->text().trimmed());
  if (!intrinsics_->text().trimmed().isEmpty())
    c << "--intrinsics" << ShellWord(intrinsics_->text().trimmed());
  if (fix_intrinsics_->isChecked()) c << "--fix-intrinsics";
  if (fix_distortion_->isChecked()) c << "--fix-distortion";
  if (fix_k3_->isChecked()) c << "--fix-k3";
  const QList<int> excluded = excluded_frames();
  if (!excluded.isEmpty()) {
    QStringList f;
    for (int x : excluded) f << QString::number(x);
    c << "--exclude-frames" << f.join(',');
  }
  return c.join(' ');
}

bool CalibratePanel::Calibrate() {
  if (runner_->running()) {
    result_->setText(QStringLiteral("⚠ ") + tr("a calibration is running"));
    return false;
  }
  CalibrateJobOptions o;
  o.input = S(input_->text().trimmed());
  o.layout = S(layout_->text().trimmed());
  o.target = S(target_->text().trimmed());
  o.out = S(out_->text().trimmed());
  o.intrinsics = S(intrinsics_->text().trimmed());
  o.fix_intrinsics = fix_intrinsics_->isChecked();
  o.fix_distortion = fix_distortion_->isChecked();
  o.fix_k3 = fix_k3_->isChecked();
  for (int f : excluded_frames()) o.exclude_frames.push_back(f);
  std::string why;
  if (!o.Check(&why)) {
    result_->setText(QStringLiteral("⚠ ") + Q(why));
    Q_EMIT calibrationFinished(Q(why));
    return false;
  }
  auto run = std::make_shared<Run>();
  run->options = o;
  pending_ = run;
  calibrate_->setEnabled(false);
  cancel_->setEnabled(true);
  progress_->setRange(0, 0);
  progress_->setFormat(tr("starting"));
  result_->setText(tr("calibrating ..."));
  runner_->Start([run](JobContext& ctx) -> std::string {
    run->summary = RunCalibrateJob(run->options, ctx);
    if (!run->summary.IsUsable()) return run->summary.message;
    run->target = ParseTargetSpec(run->options.target);
    for (const RigView& v : run->summary.result.rig.views) run->view_names.push_back(v.name);
    // The CLI's residual plot (--plot), drawn to a scratch file and read back.
    static std::atomic<int> serial{0};
    const fs::path plot = fs::temp_directory_path() /
                          ("mirrorcap_calib_plot_" + std::to_string(::getpid()) + "_" +
                           std::to_string(serial++) + ".png");
    PlotResiduals(run->summary.result, plot.string());
    run->plot = cv::imread(plot.string(), cv::IMREAD_COLOR);
    std::error_code ec;
    fs::remove(plot, ec);
    return "";
  });
  return true;
}

void CalibratePanel::Finished(const QString& error, bool cancelled) {
  std::shared_ptr<Run> run = std::move(pending_);
  calibrate_->setEnabled(true);
  cancel_->setEnabled(false);
  progress_->setRange(0, 1);
  progress_->setValue(cancelled || !error.isEmpty() ? 0 : 1);
  progress_->setFormat(cancelled ? tr("cancelled") : error.isEmpty() ? tr("done") : tr("failed"));
  if (cancelled || !error.isEmpty()) {
    // The previous run's table stays: the operator may change what is left out and retry.
    result_->setText(QStringLiteral("⚠ ") +
                     (cancelled ? tr("cancelled; nothing written") : error));
    Q_EMIT calibrationFinished(cancelled ? tr("cancelled") : error);
    return;
  }
  run_ = run;
  const CalibrationResult& r = run_->summary.result;
  const CameraIntrinsics& c = r.rig.camera;
  QStringList lines;
  lines << tr("camera: fx %1 fy %2 cx %3 cy %4 px")
               .arg(c.fx, 0, 'f', 2).arg(c.fy, 0, 'f', 2).arg(c.cx, 0, 'f', 2).arg(c.cy, 0, 'f', 2);
  lines << tr("distortion: k1 %1 k2 %2 p1 %3 p2 %4 k3 %5")
               .arg(c.dist[0], 0, 'f', 5).arg(c.dist[1], 0, 'f', 5).arg(c.dist[2], 0, 'f', 5)
               .arg(c.dist[3], 0, 'f', 5).arg(c.dist[4], 0, 'f', 5);
  for (const RigView& v : r.rig.views) {
    const int seen = r.frames_seen.count(v.name) ? r.frames_seen.at(v.name) : 0;
    QString line = tr("view %1: RMS %2 px over %3")
                       .arg(Q(v.name), Px(r.rms_px.at(v.name)), Count(seen, tr("frame"), tr("frames")));
    if (v.plane) {
      line += tr("; plane n (%1 %2 %3) d %4 mm")
                  .arg(v.plane->normal.x(), 0, 'f', 5).arg(v.plane->normal.y(), 0, 'f', 5)
                  .arg(v.plane->normal.z(), 0, 'f', 5).arg(v.plane->d_mm, 0, 'f', 2);
      const auto sd = r.stddev.find(v.name + ".d_mm");
      if (sd != r.stddev.end()) line += tr(" ± %1").arg(sd->second, 0, 'f', 2);
    }
    lines << line;
  }
  int dropped = 0;
  for (const FrameReport& f : r.frames) dropped += f.dropped;
  lines << tr("RMS all %1 px; frames used %2, dropped as outliers %3, left out %4; without a board %5 of %6")
               .arg(Px(r.rms_px.at("all")))
               .arg(r.frames_used)
               .arg(dropped)
               .arg(run_->options.exclude_frames.size())
               .arg(r.frames_without_board.size())
               .arg(run_->summary.frames_read);
  lines << tr("wrote %1").arg(Q(run_->options.out.string()));
  lines << tr("same as: %1").arg(Command());
  result_->setText(lines.join('\n'));
  calibrate_->setText(tr("Run again"));
  FillTable();
  residuals_->SetImage(run_->plot.empty() ? QImage() : BgrToQImage(run_->plot),
                       tr("RMS all %1 px").arg(Px(r.rms_px.at("all"))));
  sketch_->SetCalibration(r, run_->target);
  // Show the worst frame used: where to look first.
  int worst = -1;
  double worst_rms = -1;
  for (const FrameReport& f : r.frames)
    for (const auto& [view, rms] : f.rms_px)
      if (!f.dropped && rms > worst_rms) worst_rms = rms, worst = f.frame;
  if (worst < 0 && !run_->summary.detections.empty()) worst = run_->summary.detections[0].frame;
  if (worst >= 0) {
    for (int row = 0; row < frames_->rowCount(); ++row)
      if (frames_->item(row, 0)->data(Qt::UserRole).toInt() == worst) frames_->selectRow(row);
    ShowFrame(worst);
  }
  Q_EMIT calibrationFinished(QString());
}

void CalibratePanel::FillTable() {
  filling_ = true;
  frames_->clear();
  frames_->setRowCount(0);
  if (!run_) {
    frames_->setColumnCount(0);
    filling_ = false;
    return;
  }
  const CalibrationResult& r = run_->summary.result;
  QStringList header = {tr("frame")};
  for (const std::string& v : run_->view_names) header << tr("%1 px").arg(Q(v));
  header << tr("status");
  frames_->setColumnCount(int(header.size()));
  frames_->setHorizontalHeaderLabels(header);
  std::map<int, const FrameReport*> report;
  for (const FrameReport& f : r.frames) report[f.frame] = &f;
  const std::set<int> excluded(run_->options.exclude_frames.begin(), run_->options.exclude_frames.end());
  const std::set<int> no_board(r.frames_without_board.begin(), r.frames_without_board.end());
  const auto& detections = run_->summary.detections;
  frames_->setRowCount(int(detections.size()));
  for (int row = 0; row < int(detections.size()); ++row) {
    const FrameDetections& d = detections[row];
    auto* frame = new QTableWidgetItem(QString::number(d.frame));
    frame->setData(Qt::UserRole, d.frame);
    frame->setFlags(Qt::ItemIsEnabled | Qt::ItemIsSelectable | Qt::ItemIsUserCheckable);
    frame->setCheckState(excluded.count(d.frame) ? Qt::Unchecked : Qt::Checked);
    frames_->setItem(row, 0, frame);
    const auto rep = report.find(d.frame);
    for (int v = 0; v < int(run_->view_names.size()); ++v) {
      QString cell = QStringLiteral("—");
      if (rep != report.end() && rep->second->rms_px.count(run_->view_names[v]))
        cell = Px(rep->second->rms_px.at(run_->view_names[v]));
      else if (d.views.count(v))
        cell = tr("seen");
      auto* item = new QTableWidgetItem(cell);
      item->setTextAlignment(Qt::AlignRight | Qt::AlignVCenter);
      frames_->setItem(row, kFirstViewColumn + v, item);
    }
    QString status;
    QColor tint;
    if (excluded.count(d.frame)) status = tr("left out"), tint = QColor(150, 150, 150);
    else if (no_board.count(d.frame) || d.views.empty()) status = tr("no board");
    else if (rep == report.end()) status = tr("not used");
    else if (rep->second->dropped) status = tr("dropped: %1").arg(Q(rep->second->why_dropped)), tint = QColor(230, 140, 40);
    else status = tr("used");
    frames_->setItem(row, int(header.size()) - 1, new QTableWidgetItem(status));
    if (tint.isValid())
      for (int col = 0; col < frames_->columnCount(); ++col) frames_->item(row, col)->setForeground(tint);
  }
  frames_->resizeColumnsToContents();
  frames_->horizontalHeader()->setStretchLastSection(true);
  filling_ = false;
}

bool CalibratePanel::ShowFrame(int frame) {
  if (!run_) return false;
  const auto& detections = run_->summary.detections;
  const auto it = std::find_if(detections.begin(), detections.end(),
                               [frame](const FrameDetections& d) { return d.frame == frame; });
  if (it == detections.end()) return false;
  cv::Mat image;
  try {
    if (!run_->frames) {
      ReplayOptions replay;
      replay.allow_numbering_gaps = true;  // as the job reads board photos
      run_->frames = OpenReplay(run_->options.input, replay);
    }
    image = run_->frames->Read(frame).image;
  } catch (const std::exception& e) {
    corners_->SetImage({}, tr("frame %1 cannot be read: %2").arg(frame).arg(e.what()));
    return false;
  }
  image = ToBgr8(image).clone();  // drawn on: never on the source's own buffer
  const double scale = std::max(1.0, image.cols / 1000.0);  // marks readable on large frames
  QStringList caption;
  for (int v = 0; v < int(run_->view_names.size()); ++v) {
    const auto d = it->views.find(v);
    if (d == it->views.end()) {
      caption << tr("%1 —").arg(Q(run_->view_names[v]));
      continue;
    }
    const cv::Scalar colour = kViewColours[v % 4];
    const auto& px = d->second.px;
    for (size_t i = 0; i < px.size(); ++i)
      cv::circle(image, cv::Point(cvRound(px[i].x * 16), cvRound(px[i].y * 16)),
                 cvRound((i == 0 ? 5 : 3) * scale * 16), colour, i == 0 ? 2 : 1, cv::LINE_AA, 4);
    if (!px.empty())
      cv::putText(image, run_->view_names[v], cv::Point(cvRound(px[0].x + 8 * scale), cvRound(px[0].y - 8 * scale)),
                  cv::FONT_HERSHEY_SIMPLEX, 0.6 * scale, colour, std::max(1, int(scale)), cv::LINE_AA);
    caption << tr("%1 %2").arg(Q(run_->view_names[v])).arg(px.size());
  }
  shown_frame_ = frame;
  corners_->SetImage(BgrToQImage(image),
                     tr("frame %1 — corners: %2").arg(frame).arg(caption.join(QStringLiteral(", "))));
  return true;
}

}  // namespace mirrorcap::ui
