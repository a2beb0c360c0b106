#include "mirrorcap/ui/widgets.h"

#include <algorithm>
#include <cmath>

#include <QEvent>
#include <QHBoxLayout>
#include <QKeySequence>
#include <QLabel>
#include <QMouseEvent>
#include <QPainter>
#include <QPainterPath>
#include <QSlider>
#include <QVBoxLayout>
#include <QWheelEvent>

#include "mirrorcap/ui/presenter.h"
#include "mirrorcap/ui/shortcuts.h"

namespace mirrorcap::ui {

namespace {
constexpr int kStatusCount = static_cast<int>(TrackStatus::kPartial) + 1;
const QColor kPaneBackground(24, 25, 28);
const QColor kAccent(61, 143, 214);
const QColor kSuspect(224, 64, 251);  // likely label swap (winding kept in a mirror)
constexpr int kResidualLaneH = 12;    // timeline lane of the frame's worst residual, px
constexpr double kResidualGoodPx = 0.5, kResidualBadPx = 2.0;  // colour ramp of residuals

// Green below kResidualGoodPx, red from kResidualBadPx, yellow between.
QColor ResidualColor(double px) {
  if (px <= kResidualGoodPx) return QColor(102, 187, 106);
  if (px >= kResidualBadPx) return QColor(239, 83, 80);
  return QColor(255, 202, 40);
}
constexpr double kPickRadius = 8;  // widget px: a click this close to a marker picks it

QString Q(const std::string& s) { return QString::fromStdString(s); }

// Statuses in legend order.
const TrackStatus kLegend[] = {TrackStatus::kTracked,   TrackStatus::kManual,
                               TrackStatus::kInterpolated, TrackStatus::kPredicted,
                               TrackStatus::kAmbiguous, TrackStatus::kJumped,
                               TrackStatus::kPartial,   TrackStatus::kLost,
                               TrackStatus::kOccluded};
}  // namespace

QColor StatusColor(TrackStatus status) {
  switch (status) {
    case TrackStatus::kTracked: return QColor(102, 187, 106);
    case TrackStatus::kManual: return QColor(41, 182, 246);
    case TrackStatus::kInterpolated: return QColor(179, 157, 219);
    case TrackStatus::kPredicted: return QColor(255, 167, 38);
    case TrackStatus::kOccluded: return QColor(120, 124, 130);
    case TrackStatus::kLost: return QColor(239, 83, 80);
    case TrackStatus::kAmbiguous: return QColor(236, 64, 122);
    case TrackStatus::kJumped: return QColor(255, 238, 88);
    case TrackStatus::kPartial: return QColor(255, 112, 67);
  }
  return Qt::white;
}

// ---------------------------------------------------------------------------------------------
// ViewPane

ViewPane::ViewPane(SessionPresenter* presenter, int view, QWidget* parent)
    : QWidget(parent), presenter_(presenter), view_(view) {
  setFocusPolicy(Qt::ClickFocus);
  setMouseTracking(false);
  setMinimumSize(160, 200);
  setAttribute(Qt::WA_OpaquePaintEvent);
  const ViewRegion& region = presenter_->layout().views[view];
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (const cv::Point2d& p : region.polygon) {
    x0 = std::min(x0, p.x), y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
  }
  // Pixel edges: pixel i covers [i - 0.5, i + 0.5] (OpenCV's centre convention).
  roi_ = QRectF(QPointF(std::floor(x0) - 0.5, std::floor(y0) - 0.5),
                QPointF(std::ceil(x1) + 0.5, std::ceil(y1) + 0.5));
  mirror_ = region.mirror;
  auto repaint = [this] { update(); };
  connect(presenter_, &SessionPresenter::frameChanged, this, repaint);
  connect(presenter_, &SessionPresenter::imageReady, this, repaint);
  connect(presenter_, &SessionPresenter::tracksChanged, this, repaint);
  connect(presenter_, &SessionPresenter::selectionChanged, this, repaint);
  connect(presenter_, &SessionPresenter::activeViewChanged, this, repaint);
}

void ViewPane::SetUnmirrored(bool unmirrored) {
  unmirrored_ = unmirrored;
  pan_.setX(-pan_.x());
  update();
}

void ViewPane::ResetZoom() {
  zoom_ = 1.0;
  pan_ = {};
  update();
}

QTransform ViewPane::ImageToWidget() const {
  constexpr double kHeader = 22;
  const double fit = std::min(width() / roi_.width(), (height() - kHeader) / roi_.height()) * 0.97;
  const double s = fit * zoom_;
  QTransform t;
  t.translate(width() / 2.0 + pan_.x(), kHeader + (height() - kHeader) / 2.0 + pan_.y());
  t.scale(mirror_ && unmirrored_ ? -s : s, s);
  t.translate(-roi_.center().x(), -roi_.center().y());
  return t;
}

QPointF ViewPane::ToWidget(cv::Point2d image_px) const {
  return ImageToWidget().map(QPointF(image_px.x, image_px.y));
}

QPointF ViewPane::ToImage(QPointF widget) const {
  return ImageToWidget().inverted().map(widget);
}

std::string ViewPane::MarkerAt(QPointF widget) const {
  if (!presenter_->IsOpen()) return {};
  std::string best;
  double best_d = kPickRadius;
  for (const std::string& label : presenter_->labels()) {
    const Observation* o = presenter_->At(view_, label);
    if (!o || !HasPosition(o->status)) continue;
    const QPointF w = ToWidget({o->u_px, o->v_px});
    const double d = std::hypot(w.x() - widget.x(), w.y() - widget.y());
    if (d < best_d) best_d = d, best = label;
  }
  return best;
}

void ViewPane::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), kPaneBackground);
  if (!presenter_->IsOpen()) return;
  const QTransform t = ImageToWidget();
  const bool active = presenter_->active_view() == view_;

  // The frame (only this view's box of it).
  if (presenter_->image_frame() == presenter_->frame() && !presenter_->image().isNull()) {
    p.save();
    p.setTransform(t);
    // Smooth only while an image pixel covers fewer than 3 device pixels (HiDPI: the painter
    // draws the full-resolution image at device pixels, so 200 % stays as sharp as 100 %).
    p.setRenderHint(QPainter::SmoothPixmapTransform, std::abs(t.m22()) * devicePixelRatioF() < 3);
    // Only the view's box of the image (pixel i covers [i - 0.5, i + 0.5]): the painter
    // then transforms a third of the frame, not all of it.
    const QRectF source = roi_.translated(0.5, 0.5).intersected(QRectF(presenter_->image().rect()));
    p.drawImage(source.translated(-0.5, -0.5), presenter_->image(), source);
    p.restore();
    painted_frame_ = presenter_->frame();
  } else {
    p.setPen(QColor(140, 140, 140));
    p.drawText(rect(), Qt::AlignCenter, tr("loading frame %1 ...").arg(presenter_->frame()));
  }

  p.setRenderHint(QPainter::Antialiasing);
  const std::string& sel = presenter_->selected();

  // Mirror geometry of the selected marker: its epipolar curve from the active view, and its
  // position predicted from the other views.
  if (!sel.empty() && presenter_->rig()) {
    const int from = presenter_->active_view();
    const Observation* src = presenter_->At(from, sel);
    if (from != view_ && src && HasPosition(src->status)) {
      const auto curve = presenter_->EpipolarCurve(from, {src->u_px, src->v_px}, view_);
      if (curve.size() >= 2) {
        QPainterPath path;
        path.moveTo(ToWidget(curve[0]));
        for (size_t i = 1; i < curve.size(); ++i) path.lineTo(ToWidget(curve[i]));
        p.save();
        p.setClipRect(t.mapRect(roi_));
        p.setPen(QPen(QColor(255, 214, 0, 170), 1.2, Qt::DashLine));
        p.drawPath(path);
        p.restore();
      }
    }
    if (auto pred = presenter_->PredictedPosition(view_, sel)) {
      const QPointF w = ToWidget(*pred);
      p.setPen(QPen(QColor(255, 255, 255, 220), 1.2));
      p.drawLine(w + QPointF(-9, 0), w + QPointF(-3, 0));
      p.drawLine(w + QPointF(3, 0), w + QPointF(9, 0));
      p.drawLine(w + QPointF(0, -9), w + QPointF(0, -3));
      p.drawLine(w + QPointF(0, 3), w + QPointF(0, 9));
    }
  }

  // Markers.
  QFont small = font();
  small.setPointSizeF(std::max(6.5, small.pointSizeF() - 1.5));
  QFont bold = small;
  bold.setBold(true);
  const bool labels = zoom_ >= 1.5 || width() > 600;
  for (const std::string& label : presenter_->labels()) {
    const Observation* o = presenter_->At(view_, label);
    if (!o || !HasPosition(o->status)) continue;
    cv::Point2d at(o->u_px, o->v_px);
    if (drag_ == Drag::kMove && label == drag_marker_) at = drag_to_;
    const QPointF w = ToWidget(at);
    const QColor c = StatusColor(o->status);
    const bool selected = label == sel;
    if (selected) {
      p.setPen(QPen(QColor(255, 255, 255), 2.2));
      p.setBrush(Qt::NoBrush);
      p.drawEllipse(w, 9, 9);
    }
    p.setPen(QPen(c, selected ? 2.2 : 1.6));
    p.setBrush(Qt::NoBrush);
    p.drawEllipse(w, 5, 5);
    p.setPen(Qt::NoPen);
    p.setBrush(c);
    p.drawEllipse(w, 1.2, 1.2);
    const bool suspect = mirror_ && presenter_->SwapSuspect(view_, label);
    if (suspect) {  // a likely left/right label swap: a dashed magenta square around it
      p.setPen(QPen(kSuspect, 1.6, Qt::DashLine));
      p.setBrush(Qt::NoBrush);
      p.drawRect(QRectF(w - QPointF(12, 12), QSizeF(24, 24)));
    }
    if (labels || selected || suspect) {
      p.setFont(selected ? bold : small);
      p.setPen(selected ? QColor(255, 255, 255) : suspect ? kSuspect : c.lighter(115));
      p.drawText(w + QPointF(7, -5), suspect ? Q(label) + QStringLiteral(" ⇄?") : Q(label));
    }
  }

  if (drag_ == Drag::kMove) DrawLoupe(p, drag_to_);

  // Header: the view's name, whether it is mirrored, the active pane's accent.
  p.setRenderHint(QPainter::Antialiasing, false);
  p.fillRect(QRect(0, 0, width(), 22), QColor(36, 38, 42));
  p.setPen(active ? QColor(255, 255, 255) : QColor(170, 172, 178));
  QFont hf = font();
  hf.setBold(active);
  p.setFont(hf);
  const ViewRegion& region = presenter_->layout().views[view_];
  QString head = Q(region.name);
  if (region.mirror) head += unmirrored_ ? tr("  (mirror, un-mirrored)") : tr("  (mirror, as captured)");
  if (zoom_ != 1.0) head += QStringLiteral("  %1x").arg(zoom_, 0, 'f', 1);
  p.drawText(QRect(8, 0, width() - 16, 22), Qt::AlignVCenter | Qt::AlignLeft, head);
  if (active) {
    p.setPen(QPen(kAccent, 2));
    p.setBrush(Qt::NoBrush);
    p.drawRect(QRect(1, 1, width() - 2, height() - 2));
  }
}

void ViewPane::DrawLoupe(QPainter& p, cv::Point2d at) {
  const QImage& img = presenter_->image();
  if (img.isNull() || presenter_->image_frame() != presenter_->frame()) return;
  constexpr int kHalf = 12;  // image px around the point
  constexpr int kSide = 150;  // widget px
  const QRect target(width() - kSide - 8, 30, kSide, kSide);
  const QRectF source(at.x + 0.5 - kHalf, at.y + 0.5 - kHalf, 2 * kHalf, 2 * kHalf);
  p.save();
  p.setRenderHint(QPainter::SmoothPixmapTransform, false);
  p.fillRect(target, Qt::black);
  QImage patch = img.copy(source.toAlignedRect());
  if (mirror_ && unmirrored_) patch = patch.mirrored(true, false);
  p.drawImage(QRectF(target), patch);
  p.setPen(QPen(QColor(255, 255, 255), 1));
  p.drawRect(target);
  const QPointF c = QRectF(target).center();
  p.setPen(QPen(QColor(255, 214, 0), 1));
  p.drawLine(c + QPointF(-10, 0), c + QPointF(10, 0));
  p.drawLine(c + QPointF(0, -10), c + QPointF(0, 10));
  p.restore();
}

void ViewPane::wheelEvent(QWheelEvent* e) {
  const QPointF cursor = e->position();
  const QPointF image_pt = ToImage(cursor);
  const double steps = e->angleDelta().y() / 120.0;
  zoom_ = std::clamp(zoom_ * std::pow(1.25, steps), 0.5, 64.0);
  const QPointF moved = ImageToWidget().map(image_pt);
  pan_ += cursor - moved;  // the image point under the cursor stays there
  update();
  e->accept();
}

void ViewPane::mousePressEvent(QMouseEvent* e) {
  presenter_->SetActiveView(view_);
  press_pos_ = last_pos_ = e->position();
  if (e->button() == Qt::MiddleButton) {
    drag_ = Drag::kPan;
    return;
  }
  if (e->button() != Qt::LeftButton) return;
  const std::string hit = MarkerAt(e->position());
  if (!hit.empty()) {
    presenter_->Select(hit);
    const Observation* o = presenter_->At(view_, hit);
    const QPointF img = ToImage(e->position());
    drag_marker_ = hit;
    drag_offset_ = {o->u_px - img.x(), o->v_px - img.y()};
    drag_to_ = {o->u_px, o->v_px};
    drag_ = Drag::kMove;
    return;
  }
  drag_ = Drag::kPending;
}

void ViewPane::mouseMoveEvent(QMouseEvent* e) {
  const QPointF pos = e->position();
  if (drag_ == Drag::kPending && (pos - press_pos_).manhattanLength() > 4) drag_ = Drag::kPan;
  if (drag_ == Drag::kPan) {
    pan_ += pos - last_pos_;
    update();
  } else if (drag_ == Drag::kMove) {
    const QPointF img = ToImage(pos);
    drag_to_ = {img.x() + drag_offset_.x, img.y() + drag_offset_.y};
    update();
  }
  last_pos_ = pos;
}

void ViewPane::mouseReleaseEvent(QMouseEvent* e) {
  const Drag drag = drag_;
  drag_ = Drag::kNone;
  const QPointF pos = e->position();
  if (drag == Drag::kMove) {
    if ((pos - press_pos_).manhattanLength() > 2) {
      const QPointF img = ToImage(pos);
      presenter_->Move(view_, drag_marker_,
                       QPointF(img.x() + drag_offset_.x, img.y() + drag_offset_.y));
    }
    update();
    return;
  }
  if (drag != Drag::kPending || e->button() != Qt::LeftButton) {
    update();
    return;
  }
  // A click on empty space.
  const std::string& sel = presenter_->selected();
  const Observation* o = sel.empty() ? nullptr : presenter_->At(view_, sel);
  if (!sel.empty() && (!o || !HasPosition(o->status))) {
    const QPointF img = ToImage(pos);
    const bool snap = !(e->modifiers() & Qt::ShiftModifier);
    if (!o) {
      presenter_->Add(view_, sel, img, snap);
    } else {  // a row without a position (occluded, lost): give it one
      cv::Point2d at(img.x(), img.y());
      if (snap)
        if (auto s = presenter_->SnapToDetection(view_, at)) at = *s;
      presenter_->Move(view_, sel, QPointF(at.x, at.y));
    }
  } else {
    presenter_->Select("");
  }
  update();
}

// ---------------------------------------------------------------------------------------------
// TimelineWidget

TimelineWidget::TimelineWidget(SessionPresenter* presenter, QWidget* parent)
    : QWidget(parent), presenter_(presenter) {
  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(8, 4, 8, 4);
  layout->setSpacing(2);
  lane_ = new QWidget(this);
  lane_->setMinimumHeight(34 + kResidualLaneH + 4);
  lane_->setCursor(Qt::PointingHandCursor);
  lane_->installEventFilter(this);
  lane_->setToolTip(tr("Top: flagged observations per frame (colour = status), magenta dots: "
                       "likely label swaps, cyan: frames the last re-track changed (white: "
                       "for the selected marker). Bottom: the frame's worst reprojection "
                       "residual (green < 0.5 px, yellow, red > 2 px). Click to jump"));
  auto* row = new QHBoxLayout;
  slider_ = new QSlider(Qt::Horizontal, this);
  slider_->setFocusPolicy(Qt::NoFocus);  // the window's shortcuts own the arrow keys
  label_ = new QLabel(this);
  label_->setMinimumWidth(150);
  label_->setAlignment(Qt::AlignRight | Qt::AlignVCenter);
  row->addWidget(slider_, 1);
  row->addWidget(label_);
  layout->addWidget(lane_);
  layout->addLayout(row);
  connect(slider_, &QSlider::valueChanged, presenter_, [this](int v) { presenter_->SetFrame(v); });
  connect(presenter_, &SessionPresenter::frameChanged, this, [this] { Sync(); });
  connect(presenter_, &SessionPresenter::sessionOpened, this, [this] { Sync(); });
  connect(presenter_, &SessionPresenter::tracksChanged, this, [this] { Sync(); });
  connect(presenter_, &SessionPresenter::checksUpdated, lane_, [this] { lane_->update(); });
  connect(presenter_, &SessionPresenter::selectionChanged, lane_, [this] { lane_->update(); });
}

void TimelineWidget::Sync() {
  if (!presenter_->IsOpen()) return;
  const QSignalBlocker block(slider_);
  slider_->setRange(presenter_->FirstFrame(), presenter_->LastFrame());
  slider_->setValue(presenter_->frame());
  slider_->setPageStep(10);
  QString text = tr("frame %1 of %2..%3 · %4 flagged")
                     .arg(presenter_->frame())
                     .arg(presenter_->FirstFrame())
                     .arg(presenter_->LastFrame())
                     .arg(presenter_->FlaggedTotal());
  if (presenter_->rig()) {
    presenter_->ResidualPx("");  // computes this frame's checks
    const double worst = presenter_->WorstResidualAt(presenter_->frame());
    if (std::isfinite(worst)) text += tr(" · worst residual %1 px").arg(worst, 0, 'f', 2);
  }
  label_->setText(text);
  lane_->update();
}

int TimelineWidget::FrameAtLaneX(int x) const {
  const int n = presenter_->LastFrame() - presenter_->FirstFrame() + 1;
  if (n <= 0 || lane_->width() <= 0) return presenter_->FirstFrame();
  const int i = std::clamp(int(double(x) / lane_->width() * n), 0, n - 1);
  return presenter_->FirstFrame() + i;
}

bool TimelineWidget::eventFilter(QObject* watched, QEvent* event) {
  if (watched != lane_) return QWidget::eventFilter(watched, event);
  switch (event->type()) {
    case QEvent::Paint:
      PaintLane();
      return true;
    case QEvent::MouseButtonPress:
    case QEvent::MouseMove: {
      auto* m = static_cast<QMouseEvent*>(event);
      if (m->buttons() & Qt::LeftButton) presenter_->SetFrame(FrameAtLaneX(int(m->position().x())));
      return true;
    }
    default:
      return QWidget::eventFilter(watched, event);
  }
}

void TimelineWidget::PaintLane() {
  QPainter p(lane_);
  p.fillRect(lane_->rect(), kPaneBackground);
  if (!presenter_->IsOpen()) return;
  const int first = presenter_->FirstFrame(), n = presenter_->LastFrame() - first + 1;
  const double w = double(lane_->width()) / n;
  const int h = lane_->height() - kResidualLaneH - 4;  // the flagged lane; residuals below
  int peak = 1;
  for (int f = first; f < first + n; ++f) {
    int sum = 0;
    for (int c : presenter_->FlaggedAt(f)) sum += c;
    peak = std::max(peak, sum);
  }
  // Frame ticks.
  p.setPen(QColor(48, 50, 55));
  if (w >= 4)
    for (int i = 0; i <= n; ++i) p.drawLine(QPointF(i * w, 0), QPointF(i * w, lane_->height()));
  const double bar_h = h - 8;
  const double inset = std::min(1.0, w * 0.1), bar_w = std::max(1.0, w - 2 * inset);
  for (int i = 0; i < n; ++i) {
    const std::vector<int>& counts = presenter_->FlaggedAt(first + i);
    double y = h - 5;
    for (int s = 0; s < kStatusCount; ++s) {
      if (counts[s] == 0) continue;
      const double seg = std::max(3.0, bar_h * counts[s] / peak);
      p.fillRect(QRectF(i * w + inset, y - seg, bar_w, seg), StatusColor(static_cast<TrackStatus>(s)));
      y -= seg;
    }
  }
  // Likely label swaps: a magenta dot at the top of the frame.
  p.setRenderHint(QPainter::Antialiasing);
  for (int i = 0; i < n; ++i)
    if (presenter_->SwapSuspectsAt(first + i) > 0) {
      p.setPen(Qt::NoPen);
      p.setBrush(kSuspect);
      p.drawEllipse(QPointF(i * w + w / 2, 4), 2.5, 2.5);
    }
  p.setRenderHint(QPainter::Antialiasing, false);
  // Frames the last re-track changed: a cyan strip at the bottom; the selected marker's own
  // re-tracked frames brighter above it.
  for (int f : presenter_->RetrackedFrames())
    if (f >= first && f < first + n)
      p.fillRect(QRectF((f - first) * w, h - 3, std::max(1.0, w), 3), QColor(0, 229, 255));
  if (!presenter_->selected().empty())
    for (int f : presenter_->RetrackedFrames(presenter_->selected()))
      if (f >= first && f < first + n)
        p.fillRect(QRectF((f - first) * w, h - 6, std::max(1.0, w), 3), QColor(255, 255, 255));
  // The frame's worst reprojection residual: bar height on a 0 .. max(2 px, peak) scale.
  const QRectF res_lane(0, h + 2, lane_->width(), kResidualLaneH);
  p.fillRect(res_lane, QColor(30, 31, 35));
  double res_peak = kResidualBadPx;
  for (int i = 0; i < n; ++i) {
    const double r = presenter_->WorstResidualAt(first + i);
    if (std::isfinite(r)) res_peak = std::max(res_peak, r);
  }
  for (int i = 0; i < n; ++i) {
    const double r = presenter_->WorstResidualAt(first + i);
    if (!std::isfinite(r)) continue;
    const double bh = std::max(1.5, res_lane.height() * r / res_peak);
    p.fillRect(QRectF(i * w + inset, res_lane.bottom() - bh, bar_w, bh), ResidualColor(r));
  }
  // The current frame.
  const double x = (presenter_->frame() - first) * w;
  p.setPen(QPen(QColor(255, 255, 255), 1.5));
  p.setBrush(QColor(255, 255, 255, 40));
  p.drawRect(QRectF(x, 0.75, std::max(2.0, w), lane_->height() - 1.5));
}

// ---------------------------------------------------------------------------------------------
// MarkerTableModel

MarkerTableModel::MarkerTableModel(SessionPresenter* presenter, QObject* parent)
    : QAbstractTableModel(parent), presenter_(presenter) {
  connect(presenter_, &SessionPresenter::sessionOpened, this, [this] { Rebuild(); });
  connect(presenter_, &SessionPresenter::sessionClosed, this, [this] { Rebuild(); });
  connect(presenter_, &SessionPresenter::tracksChanged, this, [this] { Rebuild(); });
  connect(presenter_, &SessionPresenter::frameChanged, this, [this] { FrameChanged(); });
}

void MarkerTableModel::Rebuild() {
  std::vector<std::string> labels;
  if (presenter_->IsOpen()) labels = presenter_->labels();
  std::vector<double> measured(labels.size(), 0.0);
  if (presenter_->IsOpen()) {
    // Of the marker's rows where it should be seen (every row but occluded), the share
    // tracked or placed by hand.
    std::map<std::string, std::pair<int, int>> count;  // (measured, visible)
    for (int f = presenter_->FirstFrame(); f <= presenter_->LastFrame(); ++f)
      for (const Observation& o : presenter_->tracks().AtFrame(f)) {
        if (o.status == TrackStatus::kOccluded) continue;
        auto& [measured_rows, visible_rows] = count[o.marker];
        ++visible_rows;
        if (IsObserved(o.status)) ++measured_rows;
      }
    for (size_t i = 0; i < labels.size(); ++i) {
      const auto [m, n] = count[labels[i]];
      measured[i] = n > 0 ? double(m) / n : 0.0;
    }
  }
  if (labels != labels_) {
    beginResetModel();
    labels_ = std::move(labels);
    measured_ = std::move(measured);
    endResetModel();
  } else {
    measured_ = std::move(measured);
    if (!labels_.empty())
      Q_EMIT dataChanged(index(0, 0), index(rowCount() - 1, columnCount() - 1));
  }
}

void MarkerTableModel::FrameChanged() {
  // The per-frame columns: the statuses and the residual (not the share measured).
  if (!labels_.empty())
    Q_EMIT dataChanged(index(0, 1), index(rowCount() - 1, columnCount() - 2));
}

int MarkerTableModel::rowCount(const QModelIndex& parent) const {
  return parent.isValid() ? 0 : int(labels_.size());
}

int MarkerTableModel::columnCount(const QModelIndex& parent) const {
  if (parent.isValid() || !presenter_->IsOpen()) return 0;
  return int(presenter_->layout().views.size()) + 3;  // marker, views, residual, measured
}

double MarkerTableModel::MeasuredShare(const std::string& marker) const {
  const int row = RowOf(marker);
  return row < 0 ? 0.0 : measured_[row];
}

int MarkerTableModel::RowOf(const std::string& marker) const {
  const auto it = std::find(labels_.begin(), labels_.end(), marker);
  return it == labels_.end() ? -1 : int(it - labels_.begin());
}

QVariant MarkerTableModel::data(const QModelIndex& index, int role) const {
  if (!index.isValid() || index.row() >= int(labels_.size()) || !presenter_->IsOpen()) return {};
  const std::string& label = labels_[index.row()];
  const int views = int(presenter_->layout().views.size());
  const int col = index.column();
  if (col == 0) {
    if (role == Qt::DisplayRole) return Q(label);
    return {};
  }
  if (col == views + 1) {  // the reprojection residual at this frame, computed in the core
    const double r = presenter_->ResidualPx(label);
    if (role == Qt::DisplayRole) return std::isfinite(r) ? QString::number(r, 'f', 2) : QStringLiteral("–");
    if (role == Qt::TextAlignmentRole) return int(Qt::AlignRight | Qt::AlignVCenter);
    if (role == Qt::ForegroundRole) return std::isfinite(r) ? ResidualColor(r) : QColor(110, 110, 110);
    if (role == Qt::UserRole) return r;
    if (role == Qt::ToolTipRole)
      return std::isfinite(r) ? tr("largest reprojection residual over the views at this frame: %1 px").arg(r, 0, 'f', 3)
                              : tr("no residual: no rig, or fewer than two views with a position");
    return {};
  }
  if (col == views + 2) {
    if (role == Qt::DisplayRole) return QStringLiteral("%1 %").arg(measured_[index.row()] * 100, 0, 'f', 0);
    if (role == Qt::TextAlignmentRole) return int(Qt::AlignRight | Qt::AlignVCenter);
    if (role == Qt::UserRole) return measured_[index.row()];
    return {};
  }
  const Observation* o = presenter_->At(col - 1, label);
  const bool suspect = o && presenter_->SwapSuspect(col - 1, label);
  if (role == Qt::DisplayRole) {
    if (!o) return QStringLiteral("–");
    const QString name = QString::fromUtf8(TrackStatusName(o->status));
    return suspect ? name + QStringLiteral(" ⇄?") : name;
  }
  if (role == Qt::ForegroundRole) return o ? StatusColor(o->status) : QColor(110, 110, 110);
  if (role == Qt::BackgroundRole && suspect) return QColor(kSuspect.red(), kSuspect.green(), kSuspect.blue(), 60);
  if (role == Qt::UserRole) return suspect;
  if (role == Qt::ToolTipRole && o && HasPosition(o->status))
    return QStringLiteral("%1 at %2, %3 px%4").arg(QString::fromUtf8(TrackStatusName(o->status)))
        .arg(o->u_px, 0, 'f', 2).arg(o->v_px, 0, 'f', 2)
        .arg(suspect ? tr("\nlikely left/right label swap: marker triples with it keep their "
                          "winding in this mirror (a reflection reverses it)")
                     : QString());
  return {};
}

QVariant MarkerTableModel::headerData(int section, Qt::Orientation o, int role) const {
  if (o != Qt::Horizontal || !presenter_->IsOpen()) return {};
  const int views = int(presenter_->layout().views.size());
  if (role == Qt::ToolTipRole) {
    if (section == views + 1) return tr("reprojection residual at this frame, largest over the views, px");
    if (section == views + 2) return tr("share of the marker's rows (not occluded) tracked or placed by hand");
    return {};
  }
  if (role != Qt::DisplayRole) return {};
  if (section == 0) return tr("marker");
  if (section == views + 1) return tr("res. px");
  if (section == views + 2) return tr("meas.");
  if (section >= 1 && section <= views) return Q(presenter_->layout().views[section - 1].name);
  return {};
}

// ---------------------------------------------------------------------------------------------
// HistoryModel

HistoryModel::HistoryModel(SessionPresenter* presenter, QObject* parent)
    : QAbstractListModel(parent), presenter_(presenter) {
  auto reset = [this] {
    beginResetModel();
    endResetModel();
  };
  connect(presenter_, &SessionPresenter::sessionOpened, this, reset);
  connect(presenter_, &SessionPresenter::sessionClosed, this, reset);
  connect(presenter_, &SessionPresenter::tracksChanged, this, reset);
}

int HistoryModel::rowCount(const QModelIndex& parent) const {
  if (parent.isValid() || !presenter_->IsOpen()) return 0;
  const CorrectionModel& m = presenter_->session()->model();
  return int(m.undo_stack().size() + m.redo_stack().size());
}

QVariant HistoryModel::data(const QModelIndex& index, int role) const {
  if (!index.isValid() || !presenter_->IsOpen()) return {};
  const CorrectionModel& m = presenter_->session()->model();
  const int undo = int(m.undo_stack().size());
  const int row = index.row();
  const bool done = row < undo;
  const Edit& e = done ? m.undo_stack()[row] : m.redo_stack()[m.redo_stack().size() - 1 - (row - undo)];
  switch (role) {
    case Qt::DisplayRole:
      return QStringLiteral("%1. %2").arg(row + 1).arg(Q(e.description));
    case Qt::ForegroundRole:
      return done ? QVariant() : QVariant(QColor(120, 120, 120));
    case Qt::FontRole: {
      QFont f;
      f.setItalic(!done);
      f.setBold(done && row == undo - 1);
      return f;
    }
    case Qt::ToolTipRole:
      return QStringLiteral("%1 · %2 observations%3")
          .arg(QString::fromUtf8(EditKindName(e.kind)))
          .arg(e.changes.size())
          .arg(done ? QString() : tr(" · undone (redo brings it back)"));
    default:
      return {};
  }
}

// ---------------------------------------------------------------------------------------------
// LegendWidget

LegendWidget::LegendWidget(QWidget* parent) : QWidget(parent) {
  setToolTip(tr("Marker status colours (docs/tracking.md); predicted, ambiguous, jumped, "
                "partial and lost need review"));
}

QSize LegendWidget::sizeHint() const {
  int w = 8;
  for (TrackStatus s : kLegend) w += fontMetrics().horizontalAdvance(TrackStatusName(s)) + 30;
  return {w, fontMetrics().height() + 8};
}

void LegendWidget::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.setRenderHint(QPainter::Antialiasing);
  int x = 8;
  const int cy = height() / 2;
  for (TrackStatus s : kLegend) {
    const QColor c = StatusColor(s);
    p.setPen(QPen(c, 1.6));
    p.setBrush(Qt::NoBrush);
    p.drawEllipse(QPointF(x + 5, cy), 5, 5);
    p.setPen(palette().color(QPalette::WindowText));
    const QString name = QString::fromUtf8(TrackStatusName(s));
    p.drawText(QPoint(x + 14, cy + fontMetrics().ascent() / 2 - 1), name);
    x += fontMetrics().horizontalAdvance(name) + 30;
  }
}

// ---------------------------------------------------------------------------------------------
// HelpOverlay

HelpOverlay::HelpOverlay(QWidget* parent) : QWidget(parent) {
  setAttribute(Qt::WA_NoSystemBackground);
  hide();
}

void HelpOverlay::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), QColor(10, 11, 13, 225));
  QFont title = font();
  title.setPointSizeF(title.pointSizeF() + 4);
  title.setBold(true);
  p.setFont(title);
  p.setPen(Qt::white);
  p.drawText(QRect(0, 16, width(), 40), Qt::AlignHCenter, tr("Keyboard shortcuts"));
  QFont body = font();
  QFont head = font();
  head.setBold(true);
  const int line = fontMetrics().height() + 4;
  // Keys as a person reads them: Shift+Tab arrives as Backtab.
  auto key_text = [](const ShortcutSpec& s) {
    QStringList keys;
    for (const std::string& k : s.keys) {
      QString t = QKeySequence(Q(k)).toString(QKeySequence::NativeText);
      if (t == QLatin1String("Backtab") || t == QLatin1String("Shift+Backtab"))
        t = QStringLiteral("Shift+Tab");
      if (!keys.contains(t)) keys << t;
    }
    return keys.join(QStringLiteral(", "));
  };
  int key_w = 0, text_w = 0;
  for (const ShortcutSpec& s : ShortcutTable()) {
    key_w = std::max(key_w, fontMetrics().horizontalAdvance(key_text(s)));
    text_w = std::max(text_w, fontMetrics().horizontalAdvance(Q(s.text)));
  }
  key_w += 18;
  // Columns of groups, as many as fit.
  const int col_w = key_w + text_w + 36;
  const int cols = std::max(1, std::min(3, (width() - 40) / col_w));
  const int x0 = std::max(10, (width() - cols * col_w) / 2);
  int col = 0, y = 70;
  const int y_max = height() - 30;
  std::string group;
  for (const ShortcutSpec& s : ShortcutTable()) {
    if (s.group != group) {
      if (y + 3 * line > y_max) {
        ++col;
        y = 70;
      }
      if (!group.empty() && y != 70) y += line / 2;
      group = s.group;
      p.setFont(head);
      p.setPen(kAccent.lighter(130));
      p.drawText(QPoint(x0 + col * col_w, y), Q(group));
      y += line;
    }
    p.setFont(body);
    p.setPen(QColor(255, 214, 0));
    p.drawText(QPoint(x0 + col * col_w, y), key_text(s));
    p.setPen(QColor(230, 230, 230));
    p.drawText(QPoint(x0 + col * col_w + key_w, y), Q(s.text));
    y += line;
    if (y > y_max) {
      ++col;
      y = 70;
    }
  }
  p.setPen(QColor(160, 160, 160));
  p.drawText(QRect(0, height() - 28, width(), 20), Qt::AlignHCenter,
             tr("? or a click closes this"));
}

void HelpOverlay::mousePressEvent(QMouseEvent*) { hide(); }

}  // namespace mirrorcap::ui
