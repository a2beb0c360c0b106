#include "mirrorcap/ui/marker_cloud_view.h"

#include <algorithm>
#include <cmath>

#include <QMouseEvent>
#include <QPainter>
#include <QWheelEvent>

#include "mirrorcap/trajectories/trajectories.h"
#include "orbit_projection.h"

namespace mirrorcap::ui {

namespace {
constexpr double kDefaultYawDeg = 25, kDefaultPitchDeg = 15;
constexpr double kPickRadiusPx = 10;

// Reprojection RMS as a colour: green (good) through yellow to red (1.5 px and worse).
QColor ResidualColour(double rms_px) {
  if (!std::isfinite(rms_px)) return QColor(180, 180, 180);
  const double t = std::clamp(rms_px / 1.5, 0.0, 1.0);
  return t < 0.5 ? QColor(int(80 + 2 * t * 160), 210, 80) : QColor(240, int(210 - (t - 0.5) * 2 * 150), 70);
}
}  // namespace

struct MarkerCloudView::Scene {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double extent = 100;
  std::vector<Eigen::Vector3d> fit;  // a sample of the take's points, for the framing
};

MarkerCloudView::MarkerCloudView(QWidget* parent)
    : QWidget(parent), view_(std::make_unique<OrbitView>()) {
  setObjectName("marker_cloud");
  setMinimumSize(240, 200);
  setMouseTracking(false);
  setToolTip(tr("Drag: orbit · Shift+drag or right button: pan · wheel: zoom · double-click: "
                "reset · click a marker: select it"));
  ResetView();
}

MarkerCloudView::~MarkerCloudView() = default;

void MarkerCloudView::SetTrajectories(std::shared_ptr<const Trajectories> t) {
  trajectories_ = std::move(t);
  scene_.reset();
  if (trajectories_) {
    auto s = std::make_unique<Scene>();
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
    const size_t n = trajectories_->points.size();
    const size_t stride = std::max<size_t>(1, n / 4000);  // enough to frame, cheap to project
    for (size_t i = 0; i < n; ++i) {
      const Point3D& p = trajectories_->points[i];
      if (!p.valid()) continue;
      lo = lo.cwiseMin(p.position_mm), hi = hi.cwiseMax(p.position_mm);
      if (i % stride == 0) s->fit.push_back(p.position_mm);
    }
    if (!s->fit.empty()) {
      s->centre = (lo + hi) / 2;
      s->extent = std::max(10.0, (hi - lo).norm() / 2);
      // The box corners too: the framing holds every point of the take.
      for (int c = 0; c < 8; ++c)
        s->fit.emplace_back(c & 1 ? hi.x() : lo.x(), c & 2 ? hi.y() : lo.y(), c & 4 ? hi.z() : lo.z());
      scene_ = std::move(s);
    }
  }
  update();
}

void MarkerCloudView::SetFrame(int frame) {
  frame_ = frame;
  update();
}
void MarkerCloudView::SetTrailFrames(int frames) {
  trail_frames_ = std::max(0, frames);
  update();
}
void MarkerCloudView::SetSelected(const QString& marker) {
  selected_ = marker;
  update();
}
void MarkerCloudView::SetLabelsShown(bool shown) {
  labels_ = shown;
  update();
}
void MarkerCloudView::ResetView() {
  *view_ = OrbitView{};
  view_->Turn(kDefaultYawDeg, kDefaultPitchDeg);
  update();
}
double MarkerCloudView::yaw_deg() const { return view_->yaw_deg; }
double MarkerCloudView::pitch_deg() const { return view_->pitch_deg; }

OrbitProjection MarkerCloudView::Projection() const {
  return OrbitProjection(*view_, size(), scene_->centre, scene_->extent, scene_->fit);
}

QPointF MarkerCloudView::ScreenPosition(const QString& marker) const {
  if (!scene_ || !trajectories_) return {-1, -1};
  return ScreenPosition(marker, Projection());
}

QPointF MarkerCloudView::ScreenPosition(const QString& marker, const OrbitProjection& project) const {
  const Trajectories& t = *trajectories_;
  const int m = t.MarkerIndex(marker.toStdString());
  if (m < 0 || frame_ < 0 || frame_ >= t.frame_count || !t.at(frame_, m).valid()) return {-1, -1};
  const auto pt = project(t.at(frame_, m).position_mm);
  return pt ? *pt : QPointF(-1, -1);
}

void MarkerCloudView::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.setRenderHint(QPainter::Antialiasing);
  p.fillRect(rect(), QColor(30, 32, 36));
  points_drawn_ = 0;
  if (!scene_ || !trajectories_) {
    p.setPen(QColor(170, 170, 170));
    p.drawText(rect(), Qt::AlignCenter, tr("No 3D points yet: reconstruct the session."));
    return;
  }
  const Trajectories& t = *trajectories_;
  const OrbitProjection project = Projection();

  // The frame's axes at the scene centre (camera frame: x right, y down, z forward).
  const QColor axis_colour[3] = {QColor(230, 80, 80), QColor(80, 200, 90), QColor(90, 140, 240)};
  const char* axis_name[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    const auto a = project(scene_->centre), b = project(scene_->centre + 0.25 * scene_->extent * Eigen::Vector3d::Unit(i));
    if (!a || !b) continue;
    p.setPen(QPen(axis_colour[i], 1.5));
    p.drawLine(*a, *b);
    p.drawText(*b + QPointF(4, -4), axis_name[i]);
  }
  if (frame_ < 0 || frame_ >= t.frame_count) return;

  // Trails: the frames before this one, fading, broken where the point is missing.
  if (trail_frames_ > 0) {
    const int first = std::max(0, frame_ - trail_frames_);
    for (int m = 0; m < t.marker_count(); ++m) {
      const bool sel = QString::fromStdString(t.markers[m]) == selected_;
      std::optional<QPointF> last;
      for (int f = first; f <= frame_; ++f) {
        const Point3D& pt = t.at(f, m);
        const auto here = pt.valid() ? project(pt.position_mm) : std::nullopt;
        if (here && last) {
          const double age = double(frame_ - f) / (trail_frames_ + 1);
          QColor c = sel ? QColor(255, 220, 80) : QColor(150, 170, 200);
          c.setAlphaF(0.85 * (1 - age));
          p.setPen(QPen(c, sel ? 2.0 : 1.0));
          p.drawLine(*last, *here);
        }
        last = here;
      }
    }
  }

  // The points, far ones first.
  std::vector<std::pair<double, int>> order;
  for (int m = 0; m < t.marker_count(); ++m)
    if (t.at(frame_, m).valid()) order.push_back({-project.Depth(t.at(frame_, m).position_mm), m});
  std::sort(order.begin(), order.end());
  for (const auto& [depth, m] : order) {
    const Point3D& pt = t.at(frame_, m);
    const auto at = project(pt.position_mm);
    if (!at) continue;
    ++points_drawn_;
    const QString label = QString::fromStdString(t.markers[m]);
    const bool sel = label == selected_;
    const QColor c = ResidualColour(pt.rms_px);
    const double r = sel ? 6 : 4;
    if (pt.status == PointStatus::kInterpolated) {
      p.setPen(QPen(c, 1.5));
      p.setBrush(Qt::NoBrush);
    } else {
      p.setPen(QPen(c.darker(160), 1));
      p.setBrush(c);
    }
    p.drawEllipse(*at, r, r);
    if (sel) {
      p.setPen(QPen(QColor(255, 220, 80), 2));
      p.setBrush(Qt::NoBrush);
      p.drawEllipse(*at, r + 4, r + 4);
    }
    if (sel || labels_) {
      p.setPen(sel ? QColor(255, 230, 120) : QColor(200, 200, 200));
      p.drawText(*at + QPointF(r + 4, -r - 2), label);
    }
  }
  p.setPen(QColor(150, 150, 150));
  p.drawText(rect().adjusted(8, 0, -8, -6), Qt::AlignBottom | Qt::AlignLeft,
             tr("frame %1 · %2 of %3 markers · %4 frame · filled: measured (colour: RMS, green "
                "good, red 1.5 px+), hollow: interpolated")
                 .arg(frame_)
                 .arg(points_drawn_)
                 .arg(t.marker_count())
                 .arg(QString::fromStdString(t.frame_name)));
}

void MarkerCloudView::mousePressEvent(QMouseEvent* e) {
  press_at_ = drag_from_ = e->position().toPoint();
  dragged_ = false;
}

void MarkerCloudView::mouseMoveEvent(QMouseEvent* e) {
  if (!(e->buttons() & (Qt::LeftButton | Qt::RightButton | Qt::MiddleButton))) return;
  const QPoint now = e->position().toPoint(), d = now - drag_from_;
  drag_from_ = now;
  if ((now - press_at_).manhattanLength() > 3) dragged_ = true;
  const bool pan = (e->buttons() & (Qt::RightButton | Qt::MiddleButton)) ||
                   (e->modifiers() & Qt::ShiftModifier);
  if (pan) view_->pan_px += QPointF(d);
  else view_->Turn(0.4 * d.x(), 0.4 * d.y());
  update();
}

void MarkerCloudView::mouseReleaseEvent(QMouseEvent* e) {
  if (dragged_ || e->button() != Qt::LeftButton || !trajectories_ || !scene_) return;
  // A click: the nearest marker drawn within the pick radius.
  const OrbitProjection project = Projection();
  QString best;
  double best_d = kPickRadiusPx;
  for (const std::string& m : trajectories_->markers) {
    const QPointF at = ScreenPosition(QString::fromStdString(m), project);
    if (at.x() < 0) continue;
    const double d = std::hypot(at.x() - e->position().x(), at.y() - e->position().y());
    if (d <= best_d) best_d = d, best = QString::fromStdString(m);
  }
  if (!best.isEmpty()) Q_EMIT markerClicked(best);
}

void MarkerCloudView::mouseDoubleClickEvent(QMouseEvent*) { ResetView(); }

void MarkerCloudView::wheelEvent(QWheelEvent* e) {
  view_->Zoom(std::pow(1.0015, e->angleDelta().y()));
  update();
}

}  // namespace mirrorcap::ui
