#include "mirrorcap/ui/review_panel.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <vector>

#include <QAreaSeries>
#include <QChart>
#include <QChartView>
#include <QCheckBox>
#include <QComboBox>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QLineSeries>
#include <QMouseEvent>
#include <QProgressBar>
#include <QPushButton>
#include <QSpinBox>
#include <QSplitter>
#include <QValueAxis>
#include <QVBoxLayout>

#include "mirrorcap/jobs/reconstruct_job.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/ui/job_runner.h"
#include "mirrorcap/ui/marker_cloud_view.h"
#include "mirrorcap/ui/presenter.h"
#include "ui_text.h"

namespace mirrorcap::ui {

namespace {

const char* const kPlotTitles[4] = {"x (mm)", "y (mm)", "z (mm)", "reprojection RMS (px)"};

// A chart whose click says which frame (the x value) it was on.
class FramePlot : public QChartView {
 public:
  explicit FramePlot(QWidget* parent) : QChartView(new QChart, parent) {
    setRenderHint(QPainter::Antialiasing);
    chart()->legend()->hide();
    chart()->setMargins(QMargins(4, 2, 4, 2));
    chart()->setBackgroundBrush(QColor(34, 36, 40));
    chart()->setTitleBrush(QColor(200, 200, 200));
    setMinimumHeight(110);
  }
  std::function<void(int)> on_frame;

 protected:
  void mousePressEvent(QMouseEvent* e) override {
    const QPointF item = chart()->mapFromScene(mapToScene(e->position().toPoint()));
    if (e->button() == Qt::LeftButton && chart()->plotArea().contains(item) && on_frame)
      on_frame(int(std::lround(chart()->mapToValue(item).x())));
    QChartView::mousePressEvent(e);
  }
};

QValueAxis* Axis(double lo, double hi, QChart* chart, Qt::Alignment where) {
  auto* a = new QValueAxis(chart);
  a->setRange(lo, hi);
  a->setLabelsColor(QColor(170, 170, 170));
  a->setGridLineColor(QColor(60, 62, 68));
  a->setLabelFormat(std::abs(hi - lo) < 5 ? "%.2f" : "%.0f");
  chart->addAxis(a, where);
  return a;
}

}  // namespace

struct ReviewPanel::Result {
  ReconstructJobOptions options;
  ReconstructJobSummary summary;
  std::shared_ptr<const Trajectories> trajectories;
};

ReviewPanel::ReviewPanel(SessionPresenter* presenter, QWidget* parent)
    : QWidget(parent), presenter_(presenter), runner_(new JobRunner(this)) {
  setObjectName("review_panel");
  auto* outer = new QHBoxLayout(this);
  auto* split = new QSplitter(Qt::Horizontal, this);
  outer->addWidget(split);

  auto* left = new QWidget(split);
  auto* lv = new QVBoxLayout(left);
  auto* box = new QGroupBox(tr("3D review"), left);
  auto* form = new QFormLayout(box);
  frame_ = new QComboBox(box);
  frame_->setObjectName("review_frame");
  frame_->addItems({tr("camera frame"), tr("head-fixed frame")});
  head_markers_ = new QLineEdit(box);
  head_markers_->setObjectName("review_head_markers");
  head_markers_->setPlaceholderText(tr("3+ stable markers, e.g. M01,M02,M03"));
  head_markers_->setEnabled(false);
  trail_ = new QSpinBox(box);
  trail_->setObjectName("review_trail");
  trail_->setRange(0, 500);
  trail_->setValue(10);
  trail_->setSuffix(tr(" frames"));
  trail_->setToolTip(tr("Trail: the frames before the current one drawn behind each marker"));
  labels_ = new QCheckBox(tr("all labels"), box);
  form->addRow(tr("Frame"), frame_);
  form->addRow(tr("Head markers"), head_markers_);
  form->addRow(tr("Trail"), trail_);
  form->addRow(QString(), labels_);
  lv->addWidget(box);
  reconstruct_ = new QPushButton(tr("Reconstruct"), left);
  reconstruct_->setObjectName("reconstruct");
  lv->addWidget(reconstruct_);
  progress_ = new QProgressBar(left);
  progress_->setRange(0, 1);
  progress_->setValue(0);
  progress_->setFormat(tr("idle"));
  lv->addWidget(progress_);
  status_ = new QLabel(left);
  status_->setObjectName("review_status");
  status_->setWordWrap(true);
  status_->setAlignment(Qt::AlignTop | Qt::AlignLeft);
  status_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  lv->addWidget(status_, 1);

  cloud_ = new MarkerCloudView(split);
  auto* plots = new QWidget(split);
  auto* pv = new QVBoxLayout(plots);
  pv->setContentsMargins(0, 0, 0, 0);
  for (int i = 0; i < 4; ++i) {
    auto* p = new FramePlot(plots);
    p->setObjectName(QStringLiteral("review_plot_%1").arg(i));
    p->on_frame = [this](int frame) {
      if (!result_) return;
      const int last = result_->trajectories->frame_count - 1;
      Q_EMIT jumpRequested(std::clamp(frame, 0, std::max(0, last)), plotted_);
    };
    plots_[i] = p;
    pv->addWidget(p, 1);
  }
  left->setMinimumWidth(240);
  left->setMaximumWidth(380);
  plots->setMinimumWidth(340);
  split->setStretchFactor(0, 0);
  split->setStretchFactor(1, 3);
  split->setStretchFactor(2, 2);
  split->setSizes({280, 900, 560});

  connect(reconstruct_, &QPushButton::clicked, this, [this] { Reconstruct(); });
  connect(frame_, &QComboBox::currentIndexChanged, this,
          [this](int i) { head_markers_->setEnabled(i == 1); });
  connect(trail_, &QSpinBox::valueChanged, cloud_, &MarkerCloudView::SetTrailFrames);
  connect(labels_, &QCheckBox::toggled, cloud_, &MarkerCloudView::SetLabelsShown);
  connect(cloud_, &MarkerCloudView::markerClicked, this, [this](const QString& m) {
    presenter_->Select(m.toStdString());
    Q_EMIT jumpRequested(presenter_->frame(), m);
  });
  connect(runner_, &JobRunner::progressed, this, [this](const QString& stage, int done, int total) {
    progress_->setRange(0, std::max(0, total));
    progress_->setValue(std::max(0, done));
    progress_->setFormat(total > 0 ? stage + QStringLiteral(" %v / %m") : stage);
  });
  connect(runner_, &JobRunner::finished, this, &ReviewPanel::Finished);
  connect(presenter_, &SessionPresenter::sessionOpened, this, &ReviewPanel::SessionOpened);
  connect(presenter_, &SessionPresenter::frameChanged, this, [this](int f) {
    cloud_->SetFrame(f);
    MoveCursor();
  });
  connect(presenter_, &SessionPresenter::selectionChanged, this, [this] {
    const QString m = Q(presenter_->selected());
    cloud_->SetSelected(m);
    if (!m.isEmpty() && m != plotted_) PlotMarker(m);
  });
  connect(presenter_, &SessionPresenter::tracksChanged, this, [this] {
    if (!result_ || stale_) return;
    stale_ = true;
    status_->setText(status_->text() + "\n" +
                     tr("⚠ the tracks changed since: Reconstruct (or enter the mode again) to update"));
  });
  cloud_->SetTrailFrames(trail_->value());
  status_->setText(tr("Open a session, then Reconstruct."));
}

ReviewPanel::~ReviewPanel() = default;

bool ReviewPanel::running() const { return runner_->running(); }
bool ReviewPanel::has_result() const { return result_ != nullptr; }
QString ReviewPanel::result_text() const { return status_->text(); }

void ReviewPanel::SessionOpened() {
  result_.reset();
  stale_ = true;
  plotted_.clear();
  cloud_->SetTrajectories(nullptr);
  for (QChartView* p : plots_) p->chart()->removeAllSeries();
  status_->setText(tr("Reconstruct to see the session in 3D."));
}

void ReviewPanel::Entered() {
  if (presenter_->IsOpen() && !runner_->running() && (stale_ || !result_)) Reconstruct();
}

bool ReviewPanel::Reconstruct() {
  auto refuse = [this](const QString& why) {
    status_->setText(QStringLiteral("⚠ ") + why);
    Q_EMIT reconstructed(why);
    return false;
  };
  if (runner_->running()) return refuse(tr("a reconstruction is running"));
  if (!presenter_->IsOpen()) return refuse(tr("no session is open"));
  if (presenter_->job_state() != SessionPresenter::JobState::kIdle)
    return refuse(tr("a re-track is running: reconstruct when it has finished"));
  if (!presenter_->rig()) return refuse(tr("the session has no rig: calibrate first"));
  auto r = std::make_shared<Result>();
  r->options.session = presenter_->session()->dir();
  if (frame_->currentIndex() == 1)
    r->options.frame = "head:" + S(head_markers_->text().simplified().remove(' '));
  presenter_->session()->Flush();  // the job reads the session from disk
  pending_ = r;
  stale_ = false;  // edits from here on make the new result stale
  reconstruct_->setEnabled(false);
  progress_->setRange(0, 0);
  progress_->setFormat(tr("reconstructing"));
  runner_->Start([r](JobContext& ctx) -> std::string {
    r->summary = RunReconstructReviewJob(r->options, ctx);
    if (!r->summary.IsUsable()) return r->summary.message;
    r->trajectories = std::make_shared<Trajectories>(r->summary.result.trajectories);
    return "";
  });
  return true;
}

void ReviewPanel::Finished(const QString& error, bool cancelled) {
  std::shared_ptr<Result> r = std::move(pending_);
  reconstruct_->setEnabled(true);
  progress_->setRange(0, 1);
  progress_->setValue(error.isEmpty() && !cancelled ? 1 : 0);
  progress_->setFormat(cancelled ? tr("cancelled") : error.isEmpty() ? tr("done") : tr("failed"));
  if (cancelled || !error.isEmpty()) {
    stale_ = true;
    status_->setText(QStringLiteral("⚠ ") + (cancelled ? tr("cancelled") : error));
    Q_EMIT reconstructed(cancelled ? tr("cancelled") : error);
    return;
  }
  result_ = r;
  const Trajectories& t = *r->trajectories;
  status_->setText(tr("%1 markers over %2 frames, %3 frame: %4.\n%5.\n"
                      "Click a point to select its marker and correct it; click a plot to go "
                      "to that frame.")
                       .arg(t.marker_count())
                       .arg(t.frame_count)
                       .arg(Q(t.frame_name))
                       .arg(Q(r->summary.message))
                       .arg(Q(DescribeCalibrationUncertainty(r->summary.result.calibration))));
  cloud_->SetTrajectories(r->trajectories);
  cloud_->SetFrame(presenter_->frame());
  const QString sel = Q(presenter_->selected());
  cloud_->SetSelected(sel);
  plotted_.clear();
  PlotMarker(!sel.isEmpty() ? sel : t.markers.empty() ? QString() : Q(t.markers.front()));
  Q_EMIT reconstructed(QString());
}

void ReviewPanel::PlotMarker(const QString& marker) {
  plotted_ = marker;
  cloud_->SetSelected(marker);  // the plotted marker is the one ringed in the view
  stretches_ = gaps_ = 0;
  if (!result_) return;
  const Trajectories& t = *result_->trajectories;
  const int m = t.MarkerIndex(S(marker));
  for (int i = 0; i < 4; ++i) {
    QChart* chart = plots_[i]->chart();
    chart->removeAllSeries();
    for (QAbstractAxis* a : chart->axes()) {
      chart->removeAxis(a);
      delete a;
    }
    chart->setTitle(m < 0 ? QString() : tr("%1 — %2").arg(marker, kPlotTitles[i]));
    if (m < 0) continue;
    auto value = [&](int f) -> double {
      const Point3D& p = t.at(f, m);
      if (!p.valid()) return std::numeric_limits<double>::quiet_NaN();
      return i < 3 ? p.position_mm[i] : p.rms_px;
    };
    double lo = 1e300, hi = -1e300;
    for (int f = 0; f < t.frame_count; ++f)
      if (const double v = value(f); std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
    if (lo > hi) lo = 0, hi = 1;
    const double pad = std::max(0.05 * (hi - lo), i < 3 ? 0.5 : 0.05);
    lo -= pad, hi += pad;
    if (i == 3) lo = std::max(0.0, lo);
    QValueAxis* ax = Axis(0, std::max(1, t.frame_count - 1), chart, Qt::AlignBottom);
    ax->setLabelFormat("%.0f");
    QValueAxis* ay = Axis(lo, hi, chart, Qt::AlignLeft);
    auto attach = [&](QAbstractSeries* s) {
      chart->addSeries(s);
      s->attachAxis(ax);
      s->attachAxis(ay);
    };
    // One line per continuous stretch; the missing ones shaded (a missing point is never drawn
    // as a straight line across the gap).
    QLineSeries* line = nullptr;
    int gap_start = -1;
    auto close_gap = [&](int end) {
      auto* upper = new QLineSeries;
      auto* lower = new QLineSeries;
      upper->append(gap_start - 0.5, hi), upper->append(end + 0.5, hi);
      lower->append(gap_start - 0.5, lo), lower->append(end + 0.5, lo);
      auto* band = new QAreaSeries(upper, lower);
      band->setBrush(QColor(200, 70, 70, 60));
      band->setPen(Qt::NoPen);
      band->setName(tr("missing"));
      attach(band);
      if (i == 0) ++gaps_;
    };
    for (int f = 0; f < t.frame_count; ++f) {
      const double v = value(f);
      if (std::isfinite(v)) {
        if (gap_start >= 0) close_gap(f - 1), gap_start = -1;
        if (!line) {
          line = new QLineSeries;
          line->setPen(QPen(i == 3 ? QColor(230, 160, 70) : QColor(110, 180, 240), 1.6));
          line->setPointsVisible(t.frame_count <= 60);
          attach(line);
          if (i == 0) ++stretches_;
        }
        line->append(f, v);
      } else {
        line = nullptr;
        if (gap_start < 0) gap_start = f;
      }
    }
    if (gap_start >= 0) close_gap(t.frame_count - 1);
  }
  // (Counted on the x plot: the residual's has no value at interpolated points.)
  MoveCursor();
}

void ReviewPanel::MoveCursor() {
  if (!result_ || plotted_.isEmpty()) return;
  const int f = presenter_->frame();
  for (QChartView* v : plots_) {
    QChart* chart = v->chart();
    QLineSeries* cursor = nullptr;
    for (QAbstractSeries* s : chart->series())
      if (s->objectName() == "cursor") cursor = static_cast<QLineSeries*>(s);
    const auto axes = chart->axes(Qt::Vertical);
    if (axes.isEmpty()) continue;
    const auto* ay = static_cast<QValueAxis*>(axes.front());
    if (!cursor) {
      cursor = new QLineSeries;
      cursor->setObjectName("cursor");
      cursor->setPen(QPen(QColor(255, 220, 80), 1.2, Qt::DashLine));
      chart->addSeries(cursor);
      cursor->attachAxis(chart->axes(Qt::Horizontal).front());
      cursor->attachAxis(axes.front());
    }
    cursor->replace(QList<QPointF>{{double(f), ay->min()}, {double(f), ay->max()}});
  }
}

}  // namespace mirrorcap::ui
