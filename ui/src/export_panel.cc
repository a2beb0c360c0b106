#include "mirrorcap/ui/export_panel.h"

#include <QCheckBox>
#include <QComboBox>
#include <QDir>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QFileInfo>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QPlainTextEdit>
#include <QProgressBar>
#include <QPushButton>
#include <QSpinBox>
#include <QVBoxLayout>

#include "mirrorcap/details/details_settings.h"
#include "mirrorcap/jobs/details_jobs.h"
#include "mirrorcap/jobs/reconstruct_job.h"
#include "mirrorcap/ui/job_runner.h"
#include "mirrorcap/ui/presenter.h"
#include "option_form.h"
#include "ui_text.h"

namespace mirrorcap::ui {

namespace {
QString Num(double x) { return QString::number(x, 'g', 15); }

QStringList SettingLines(const QPlainTextEdit* edit) {
  QStringList out;
  for (const QString& line : edit->toPlainText().split('\n')) {
    const QString t = line.trimmed();
    if (!t.isEmpty() && !t.startsWith('#')) out << t;
  }
  return out;
}
}  // namespace

struct ExportPanel::Forms {
  OptionForm<RatioJobOptions> details{DetailSettings()};
  std::shared_ptr<std::string> outcome;  // the finished export's line, from the worker
};

ExportPanel::ExportPanel(SessionPresenter* presenter, QWidget* parent)
    : QWidget(parent), presenter_(presenter), runner_(new JobRunner(this)),
      forms_(std::make_unique<Forms>()) {
  auto* v = new QVBoxLayout(this);
  v->setContentsMargins(12, 12, 12, 12);
  auto* title = new QLabel(tr("Export"), this);
  QFont tf = title->font();
  tf.setPointSizeF(tf.pointSizeF() * 1.5);
  tf.setBold(true);
  title->setFont(tf);
  auto* sub = new QLabel(tr("The same jobs and options as `mirrorcap reconstruct` and `mirrorcap "
                            "ratio`: the files written here are the command's, byte for byte. "
                            "Corrections are saved before an export reads the session."),
                         this);
  sub->setWordWrap(true);
  sub->setStyleSheet("color: #a8abb2");
  v->addWidget(title);
  v->addWidget(sub);
  auto* row = new QHBoxLayout;
  row->addWidget(BuildTrajectories(), 1);
  row->addWidget(BuildSequences(), 1);
  v->addLayout(row);

  auto* job = new QHBoxLayout;
  progress_ = new QProgressBar(this);
  progress_->setObjectName("export_progress");
  progress_->setRange(0, 1);
  progress_->setValue(0);
  cancel_ = new QPushButton(tr("Cancel"), this);
  cancel_->setObjectName("export_cancel");
  cancel_->setEnabled(false);
  connect(cancel_, &QPushButton::clicked, this, &ExportPanel::Cancel);
  job->addWidget(progress_, 1);
  job->addWidget(cancel_);
  v->addLayout(job);
  result_ = new QLabel(tr("Nothing exported yet."), this);
  result_->setObjectName("export_result");
  result_->setWordWrap(true);
  result_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  result_->setAlignment(Qt::AlignTop | Qt::AlignLeft);
  result_->setMinimumHeight(result_->fontMetrics().lineSpacing() * 4);
  v->addWidget(result_);
  v->addStretch(1);

  connect(presenter_, &SessionPresenter::sessionOpened, this, &ExportPanel::SessionOpened);
  connect(runner_, &JobRunner::progressed, this, [this](const QString& stage, int done, int total) {
    progress_->setRange(0, std::max(0, total));
    progress_->setValue(std::max(0, done));
    progress_->setFormat(total > 0 ? stage + QStringLiteral(" %v / %m") : stage);
  });
  connect(runner_, &JobRunner::finished, this, &ExportPanel::Finished);
}

ExportPanel::~ExportPanel() = default;

QWidget* ExportPanel::BuildTrajectories() {
  auto* box = new QGroupBox(tr("3D trajectories"), this);
  auto* form = new QFormLayout(box);
  form->setFieldGrowthPolicy(QFormLayout::AllNonFixedFieldsGrow);
  traj_out_ = new QLineEdit(box);
  traj_out_->setObjectName("traj_out");
  auto* browse = new QPushButton(tr("..."), box);
  browse->setToolTip(tr("Choose the output file"));
  connect(browse, &QPushButton::clicked, this, [this] {
    const QString f = QFileDialog::getSaveFileName(this, tr("Trajectories file"), traj_out_->text(),
                                                   tr("Trajectories (*.csv *.c3d *.trc)"));
    if (!f.isEmpty()) traj_out_->setText(f);
  });
  auto* out_row = new QHBoxLayout;
  out_row->addWidget(traj_out_, 1);
  out_row->addWidget(browse);
  format_ = new QComboBox(box);
  format_->setObjectName("format");
  format_->addItem(tr("CSV (.csv)"), "csv");
  format_->addItem(tr("C3D (.c3d)"), "c3d");
  format_->addItem(tr("TRC (.trc, OpenSim)"), "trc");
  connect(format_, &QComboBox::currentIndexChanged, this, &ExportPanel::FormatChanged);
  frame_ = new QComboBox(box);
  frame_->setObjectName("frame");
  frame_->addItem(tr("camera"));
  frame_->addItem(tr("head-fixed"));
  frame_->setToolTip(tr("camera: millimetres in the real camera's frame; head-fixed: in the "
                        "frame of three or more markers that move with the skull"));
  head_markers_ = new QLineEdit(box);
  head_markers_->setObjectName("head_markers");
  head_markers_->setPlaceholderText(tr("3+ stable markers, e.g. M01,M02,M03"));
  head_markers_->setEnabled(false);
  connect(frame_, &QComboBox::currentIndexChanged, this,
          [this](int i) { head_markers_->setEnabled(i == 1); });
  smooth_hz_ = new QDoubleSpinBox(box);
  smooth_hz_->setObjectName("smooth_hz");
  smooth_hz_->setRange(0, 1000);
  smooth_hz_->setDecimals(2);
  smooth_hz_->setSuffix(tr(" Hz"));
  smooth_hz_->setSpecialValueText(tr("none"));
  smooth_hz_->setToolTip(tr("Zero-phase low-pass cut-off (--smooth); none: unsmoothed"));
  fill_gaps_ = new QSpinBox(box);
  fill_gaps_->setObjectName("fill_gaps");
  fill_gaps_->setRange(0, 100000);
  fill_gaps_->setSuffix(tr(" frames"));
  fill_gaps_->setSpecialValueText(tr("none"));
  fill_gaps_->setToolTip(tr("Fill gaps up to this many frames, flagged interpolated (--fill-gaps)"));
  export_traj_ = new QPushButton(tr("Export trajectories"), box);
  export_traj_->setObjectName("export_trajectories");
  export_traj_->setMinimumHeight(32);
  connect(export_traj_, &QPushButton::clicked, this, [this] { ExportTrajectories(); });
  form->addRow(tr("output file"), out_row);
  form->addRow(tr("format"), format_);
  form->addRow(tr("frame"), frame_);
  form->addRow(tr("head markers"), head_markers_);
  form->addRow(tr("smoothing"), smooth_hz_);
  form->addRow(tr("fill gaps up to"), fill_gaps_);
  form->addRow(export_traj_);
  return box;
}

QWidget* ExportPanel::BuildSequences() {
  auto* box = new QGroupBox(tr("Ratio images and normal maps"), this);
  auto* form = new QFormLayout(box);
  form->setFieldGrowthPolicy(QFormLayout::AllNonFixedFieldsGrow);
  seq_out_ = new QLineEdit(box);
  seq_out_->setObjectName("seq_out");
  auto* browse = new QPushButton(tr("..."), box);
  browse->setToolTip(tr("Choose the output folder"));
  connect(browse, &QPushButton::clicked, this, [this] {
    const QString d = QFileDialog::getExistingDirectory(this, tr("Output folder"), seq_out_->text());
    if (!d.isEmpty()) seq_out_->setText(d);
  });
  auto* out_row = new QHBoxLayout;
  out_row->addWidget(seq_out_, 1);
  out_row->addWidget(browse);
  form->addRow(tr("output folder"), out_row);
  every_ = new QSpinBox(box);
  every_->setObjectName("every");
  every_->setRange(1, 10000);
  every_->setValue(RatioJobOptions{}.every);
  every_->setToolTip(tr("Keyframe spacing, frames (--every); the in-betweens are cosine-"
                        "interpolated (the paper: 5)"));
  form->addRow(tr("keyframe step"), every_);
  neutral_ = new QSpinBox(box);
  neutral_->setObjectName("neutral");
  neutral_->setRange(-1, 1000000);
  neutral_->setValue(-1);
  neutral_->setSpecialValueText(tr("the session's"));
  neutral_->setToolTip(tr("Neutral frame index (--neutral)"));
  form->addRow(tr("neutral frame"), neutral_);
  forms_->details.Add(form, "rbf.k_px", tr("RBF k"));
  forms_->details.Add(form, "rbf.kernel", tr("RBF kernel (plain warp)"), {"exp", "matern32"});
  forms_->details.Add(form, "ratio.smooth_sigma_px", tr("ratio smoothing σ"));
  forms_->details.Add(form, "ratio.marker_radius_px", tr("marker radius (0: estimate)"));
  normals_ = new QCheckBox(tr("normal maps (normal/)"), box);
  normals_->setObjectName("normals");
  normals_->setChecked(true);
  form->addRow(normals_);
  forms_->details.Add(form, "normal.strength", tr("normal strength"));
  forms_->details.Add(form, "normal.directx", tr("DirectX normals (+y down)"));
  previews_ = new QCheckBox(tr("16-bit PNG previews"), box);
  previews_->setObjectName("previews");
  confidence_ = new QCheckBox(tr("confidence maps"), box);
  confidence_->setObjectName("confidence");
  plain_ = new QCheckBox(tr("plain RBF warp (the paper's)"), box);
  plain_->setObjectName("plain");
  interpolated_ = new QCheckBox(tr("use interpolated markers"), box);
  interpolated_->setObjectName("use_interpolated");
  auto* f1 = new QHBoxLayout;
  f1->addWidget(previews_);
  f1->addWidget(confidence_);
  auto* f2 = new QHBoxLayout;
  f2->addWidget(plain_);
  f2->addWidget(interpolated_);
  form->addRow(f1);
  form->addRow(f2);
  settings_ = new QPlainTextEdit(box);
  settings_->setObjectName("settings");
  settings_->setPlaceholderText(tr("more settings, one name=value a line (as --set; `mirrorcap "
                                   "settings` lists them)"));
  settings_->setToolTip(Q(DetailSettings().Describe()));
  settings_->setTabChangesFocus(true);
  settings_->setFixedHeight(settings_->fontMetrics().lineSpacing() * 3 + 12);
  form->addRow(tr("settings"), settings_);
  export_seq_ = new QPushButton(tr("Export sequences"), box);
  export_seq_->setObjectName("export_sequences");
  export_seq_->setMinimumHeight(32);
  connect(export_seq_, &QPushButton::clicked, this, [this] { ExportSequences(); });
  form->addRow(export_seq_);
  return box;
}

void ExportPanel::SessionOpened() {
  const QString dir = QDir(Q(presenter_->session()->dir().string())).absolutePath();
  const QFileInfo info(dir);
  const QString base = info.absolutePath() + "/" + info.fileName();
  const QString traj = base + "_trajectories." + format_->currentData().toString();
  const QString seq = base + "_details";
  if (traj_out_->text().isEmpty() || traj_out_->text() == default_traj_) traj_out_->setText(traj);
  if (seq_out_->text().isEmpty() || seq_out_->text() == default_seq_) seq_out_->setText(seq);
  default_traj_ = traj;
  default_seq_ = seq;
}

void ExportPanel::FormatChanged() {
  // The extension follows the format (the job picks the writer by extension).
  QString path = traj_out_->text().trimmed();
  const QString ext = format_->currentData().toString();
  const QFileInfo info(path);
  if (path.isEmpty()) return;
  const QString suffix = info.suffix().toLower();
  if (suffix == "csv" || suffix == "c3d" || suffix == "trc")
    path.chop(suffix.size() + 1);
  const bool was_default = traj_out_->text() == default_traj_;
  traj_out_->setText(path + "." + ext);
  if (was_default) default_traj_ = traj_out_->text();
}

bool ExportPanel::running() const { return runner_->running(); }
void ExportPanel::Cancel() { runner_->Cancel(); }
QString ExportPanel::result_text() const { return result_->text(); }

QString ExportPanel::TrajectoriesCommand() const {
  QStringList c = {"mirrorcap", "reconstruct"};
  if (presenter_->IsOpen()) c << "--session" << ShellWord(Q(presenter_->session()->dir().string()));
  c << "--out" << ShellWord(traj_out_->text().trimmed());
  if (frame_->currentIndex() == 1)
    c << "--frame" << ShellWord("head:" + head_markers_->text().simplified().remove(' '));
  if (smooth_hz_->value() > 0) c << "--smooth" << Num(smooth_hz_->value());
  if (fill_gaps_->value() > 0) c << "--fill-gaps" << QString::number(fill_gaps_->value());
  return c.join(' ');
}

QString ExportPanel::SequencesCommand() const {
  QStringList c = {"mirrorcap", "ratio"};
  if (presenter_->IsOpen()) c << "--session" << ShellWord(Q(presenter_->session()->dir().string()));
  c << "--out" << ShellWord(seq_out_->text().trimmed());
  if (every_->value() != 1) c << "--every" << QString::number(every_->value());
  if (neutral_->value() >= 0) c << "--neutral" << QString::number(neutral_->value());
  RatioJobOptions job, defaults;
  forms_->details.Apply(&job);
  if (job.details.rbf.k_px != defaults.details.rbf.k_px) c << "--k" << Num(job.details.rbf.k_px);
  if (job.details.rbf.kernel != defaults.details.rbf.kernel)
    c << "--set" << ShellWord(QStringLiteral("rbf.kernel=") + RbfKernelName(job.details.rbf.kernel));
  if (job.details.ratio.smooth_sigma_px != defaults.details.ratio.smooth_sigma_px)
    c << "--smooth" << Num(job.details.ratio.smooth_sigma_px);
  if (job.details.ratio.marker_radius_px != 0)
    c << "--marker-radius" << Num(job.details.ratio.marker_radius_px);
  if (normals_->isChecked()) c << "--normals";
  if (job.normal.strength != 8.0) c << "--strength" << Num(job.normal.strength);
  if (job.normal.directx) c << "--directx";
  if (previews_->isChecked()) c << "--previews";
  if (confidence_->isChecked()) c << "--confidence";
  if (plain_->isChecked()) c << "--plain";
  if (interpolated_->isChecked()) c << "--use-interpolated";
  for (const QString& s : SettingLines(settings_)) c << "--set" << ShellWord(s);
  return c.join(' ');
}

void ExportPanel::SetRunning(bool running, const QString& what) {
  export_traj_->setEnabled(!running);
  export_seq_->setEnabled(!running);
  cancel_->setEnabled(running);
  if (running) {
    progress_->setRange(0, 0);
    progress_->setFormat(what);
    result_->setText(what + " ...");
  }
}

QString ExportPanel::WhyNotReady() const {
  if (runner_->running()) return tr("an export is running");
  if (!presenter_->IsOpen()) return tr("no session is open");
  if (presenter_->job_state() != SessionPresenter::JobState::kIdle)
    return tr("a re-track is running: export when it has finished");
  return {};
}

bool ExportPanel::Refuse(const QString& why) {
  result_->setText(QStringLiteral("⚠ ") + why);
  Q_EMIT exportFinished(why);
  return false;
}

bool ExportPanel::ExportTrajectories() {
  if (const QString why = WhyNotReady(); !why.isEmpty()) return Refuse(why);
  ReconstructJobOptions o;
  o.session = presenter_->session()->dir();
  o.out = S(traj_out_->text().trimmed());
  if (frame_->currentIndex() == 1)
    o.frame = "head:" + S(head_markers_->text().simplified().remove(' '));
  o.smooth_hz = smooth_hz_->value();
  o.fill_gaps_max_frames = fill_gaps_->value();
  std::string why;
  if (!o.Check(&why)) return Refuse(Q(why));
  presenter_->session()->Flush();  // the job reads the session from disk
  auto outcome = std::make_shared<std::string>();
  forms_->outcome = outcome;
  pending_ = TrajectoriesCommand();
  SetRunning(true, tr("exporting trajectories"));
  runner_->Start([o, outcome](JobContext& ctx) -> std::string {
    const ReconstructJobSummary s = RunReconstructJob(o, ctx);
    if (!s.IsUsable()) return s.message;
    const Trajectories& t = s.result.trajectories;
    *outcome = "wrote " + o.out.string() + ": " + std::to_string(t.frame_count) + " frames, " +
               std::to_string(t.marker_count()) + " markers (" +
               std::to_string(s.result.triangulation.points_measured) + " points measured), " +
               t.frame_name + " frame";
    return "";
  });
  return true;
}

bool ExportPanel::ExportSequences() {
  if (const QString why = WhyNotReady(); !why.isEmpty()) return Refuse(why);
  RatioSessionJobOptions o;
  o.session = presenter_->session()->dir();
  o.out = S(seq_out_->text().trimmed());
  o.job.every = every_->value();
  o.neutral_frame = neutral_->value();
  o.job.normals = normals_->isChecked();
  o.job.previews = previews_->isChecked();
  o.job.confidence_maps = confidence_->isChecked();
  o.plain = plain_->isChecked();
  o.use_interpolated = interpolated_->isChecked();
  const std::string form_error = forms_->details.Apply(&o.job);
  if (!form_error.empty()) return Refuse(Q(form_error));
  try {
    for (const QString& s : SettingLines(settings_))
      DetailSettings().SetFromText(&o.job, S(s), "settings");
  } catch (const std::exception& e) {
    return Refuse(Q(e.what()));
  }
  std::string why;
  if (!o.Check(&why)) return Refuse(Q(why));
  presenter_->session()->Flush();
  auto outcome = std::make_shared<std::string>();
  forms_->outcome = outcome;
  pending_ = SequencesCommand();
  SetRunning(true, tr("exporting ratio images"));
  runner_->Start([o, outcome](JobContext& ctx) -> std::string {
    const RatioSessionJobSummary s = RunRatioSessionJob(o, ctx);
    const RatioJobSummary& r = s.ratio;
    std::string what = "ratio images (ratio/)";
    if (o.job.normals) what += ", normal maps (normal/)";
    if (o.job.confidence_maps) what += ", confidence maps";
    if (o.job.previews) what += ", previews";
    *outcome = "wrote " + o.out.string() + ": " + std::to_string(r.frames_written) +
               " frames (" + std::to_string(r.keyframes) + " keyframes, neutral frame " +
               std::to_string(s.neutral_frame) + ") of " + what;
    if (s.termination == JobTermination::kPartial) *outcome += "; " + s.message;
    if (!s.IsUsable()) return s.message.empty() ? std::string("nothing written") : s.message;
    return "";
  });
  return true;
}

void ExportPanel::Finished(const QString& error, bool cancelled) {
  SetRunning(false, {});
  progress_->setRange(0, 1);
  progress_->setValue(error.isEmpty() ? 1 : 0);
  progress_->setFormat(error.isEmpty() ? tr("done") : cancelled ? tr("cancelled") : tr("failed"));
  const QString outcome = forms_->outcome ? Q(*forms_->outcome) : QString();
  if (error.isEmpty())
    result_->setText(outcome + "\n" + tr("the same as: ") + pending_);
  else if (cancelled)
    result_->setText(tr("cancelled: %1").arg(outcome.isEmpty() ? error : outcome + " (kept)"));
  else
    result_->setText(QStringLiteral("⚠ ") + error);
  Q_EMIT exportFinished(error);
}

}  // namespace mirrorcap::ui
