#include "mirrorcap/ui/rig_sketch.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <vector>

#include <QMouseEvent>
#include <QPainter>
#include <QPainterPath>
#include <QWheelEvent>

#include <Eigen/Geometry>

#include "mirrorcap/calib/calibration.h"
#include "mirrorcap/calib/target.h"
#include "orbit_projection.h"
#include "ui_text.h"

namespace mirrorcap::ui {

namespace {
constexpr double kDefaultYawDeg = -40, kDefaultPitchDeg = 28;
using Quad = std::array<Eigen::Vector3d, 4>;
}  // namespace

struct RigSketch::Scene {
  struct Camera {
    QString name;
    Eigen::Vector3d centre;
    Quad image;  // the frustum's far rectangle
  };
  struct Mirror {
    QString name;
    Quad rect;
  };
  std::vector<Camera> cameras;  // the real one first
  std::vector<Mirror> mirrors;
  std::vector<Quad> boards;
  Eigen::Vector3d axes[3];  // the real camera's x, y, z, scaled to the scene
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double extent = 1;        // largest distance from `centre`, mm
};

RigSketch::RigSketch(QWidget* parent) : QWidget(parent), view_(std::make_unique<OrbitView>()) {
  setObjectName("rig_sketch");
  setMinimumSize(200, 160);
  setToolTip(tr("The calibrated rig: camera, mirror planes, virtual cameras and the boards used.\n"
                "Drag to orbit, wheel to zoom, double-click to reset the view."));
  ResetView();
}

RigSketch::~RigSketch() = default;

void RigSketch::SetCalibration(const CalibrationResult& result, const TargetSpec& target) {
  auto s = std::make_unique<Scene>();
  const Rig& rig = result.rig;
  // The boards' outlines: the outermost corners of the grid.
  const int per_row = target.CornersPerRow(), last = target.CornerCount() - 1;
  const int outline[4] = {0, per_row - 1, last, last - per_row + 1};
  Eigen::Vector3d board_mean = Eigen::Vector3d::Zero();
  for (const auto& pose : result.board_poses) {
    Quad q;
    for (int i = 0; i < 4; ++i) q[i] = pose.R * target.CornerPosition(outline[i]) + pose.t_mm;
    s->boards.push_back(q);
    board_mean += (q[0] + q[2]) / 2;
  }
  if (!s->boards.empty()) board_mean /= double(s->boards.size());
  else board_mean = {0, 0, 500};
  const double depth = std::max(100.0, board_mean.norm());
  const double frustum = 0.18 * depth;

  // The real camera's frustum from its intrinsics (the image rectangle at depth `frustum`).
  const double w = rig.image_size.width > 0 ? rig.image_size.width : 2 * rig.camera.cx;
  const double h = rig.image_size.height > 0 ? rig.image_size.height : 2 * rig.camera.cy;
  Quad image;
  const double us[4] = {0, w, w, 0}, vs[4] = {0, 0, h, h};
  for (int i = 0; i < 4; ++i)
    image[i] = frustum * Eigen::Vector3d((us[i] - rig.camera.cx) / rig.camera.fx,
                                         (vs[i] - rig.camera.cy) / rig.camera.fy, 1);
  s->cameras.push_back({tr("camera"), Eigen::Vector3d::Zero(), image});
  for (const RigView& v : rig.views) {
    if (!v.plane) continue;
    const Eigen::Vector3d n = v.plane->normal.normalized();
    const double d = v.plane->d_mm;
    // X' = X - 2 (n.X - d) n: the virtual camera is the real one seen in the mirror.
    auto reflect = [&](const Eigen::Vector3d& x) { return Eigen::Vector3d(x - 2 * (n.dot(x) - d) * n); };
    Scene::Camera virt{QString::fromStdString(v.name) + "'", reflect(Eigen::Vector3d::Zero()), {}};
    for (int i = 0; i < 4; ++i) virt.image[i] = reflect(image[i]);
    s->cameras.push_back(virt);
    // The plane around where the boards were reflected.
    const Eigen::Vector3d foot = board_mean - (n.dot(board_mean) - d) * n;
    Eigen::Vector3d u = n.cross(Eigen::Vector3d::UnitY());
    if (u.norm() < 1e-6) u = n.cross(Eigen::Vector3d::UnitX());
    u.normalize();
    const Eigen::Vector3d vv = n.cross(u).normalized();
    const double half = 0.3 * depth;
    s->mirrors.push_back({QString::fromStdString(v.name),
                          {foot - half * u - half * vv, foot + half * u - half * vv,
                           foot + half * u + half * vv, foot - half * u + half * vv}});
  }
  for (int i = 0; i < 3; ++i) s->axes[i] = 0.12 * depth * Eigen::Vector3d::Unit(i);

  // Centre and size of everything drawn, for the default framing.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
  auto grow = [&](const Eigen::Vector3d& p) { lo = lo.cwiseMin(p), hi = hi.cwiseMax(p); };
  for (const auto& c : s->cameras) {
    grow(c.centre);
    for (const auto& p : c.image) grow(p);
  }
  for (const auto& m : s->mirrors)
    for (const auto& p : m.rect) grow(p);
  for (const auto& b : s->boards)
    for (const auto& p : b) grow(p);
  s->centre = (lo + hi) / 2;
  s->extent = std::max(1.0, (hi - lo).norm() / 2);
  scene_ = std::move(s);
  update();
}

void RigSketch::Clear() {
  scene_.reset();
  update();
}

bool RigSketch::has_rig() const { return scene_ != nullptr; }
int RigSketch::mirrors_drawn() const { return scene_ ? int(scene_->mirrors.size()) : 0; }
int RigSketch::boards_drawn() const { return scene_ ? int(scene_->boards.size()) : 0; }

double RigSketch::yaw_deg() const { return view_->yaw_deg; }
double RigSketch::pitch_deg() const { return view_->pitch_deg; }
double RigSketch::zoom() const { return view_->zoom; }

void RigSketch::SetView(double yaw_deg, double pitch_deg, double zoom) {
  *view_ = OrbitView{};
  view_->Turn(yaw_deg, pitch_deg);
  view_->Zoom(zoom);
  update();
}

void RigSketch::ResetView() { SetView(kDefaultYawDeg, kDefaultPitchDeg, 1); }

void RigSketch::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.setRenderHint(QPainter::Antialiasing);
  p.fillRect(rect(), QColor(34, 36, 40));
  p.setPen(QColor(170, 170, 170));
  if (!scene_) {
    p.drawText(rect(), Qt::AlignCenter, tr("The rig appears here once calibrated."));
    return;
  }
  const Scene& s = *scene_;
  std::vector<Eigen::Vector3d> drawn;
  for (const auto& c : s.cameras) {
    drawn.push_back(c.centre);
    drawn.insert(drawn.end(), c.image.begin(), c.image.end());
  }
  for (const auto& m : s.mirrors) drawn.insert(drawn.end(), m.rect.begin(), m.rect.end());
  for (const auto& b : s.boards) drawn.insert(drawn.end(), b.begin(), b.end());
  const OrbitProjection project(*view_, size(), s.centre, s.extent, drawn);
  auto polygon = [&](const Quad& q, const QPen& pen, const QBrush& brush) {
    QPolygonF poly;
    for (const auto& x : q) {
      const auto pt = project(x);
      if (!pt) return;
      poly << *pt;
    }
    p.setPen(pen);
    p.setBrush(brush);
    p.drawPolygon(poly);
  };
  auto line = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, const QPen& pen) {
    const auto pa = project(a), pb = project(b);
    if (!pa || !pb) return;
    p.setPen(pen);
    p.drawLine(*pa, *pb);
  };
  auto label = [&](const Eigen::Vector3d& at, const QString& text, const QColor& colour) {
    if (const auto pt = project(at)) {
      p.setPen(colour);
      p.drawText(*pt + QPointF(6, -6), text);
    }
  };

  for (const auto& m : s.mirrors) {
    polygon(m.rect, QPen(QColor(110, 160, 230), 1.5), QColor(80, 140, 220, 55));
    label((m.rect[0] + m.rect[1]) / 2, tr("mirror %1").arg(m.name), QColor(140, 180, 240));
  }
  for (const auto& b : s.boards) polygon(b, QPen(QColor(235, 160, 60), 1), QColor(235, 160, 60, 40));
  for (size_t i = 0; i < s.cameras.size(); ++i) {
    const auto& c = s.cameras[i];
    const QColor colour = i == 0 ? QColor(240, 240, 240) : QColor(150, 200, 150);
    const QPen pen(colour, i == 0 ? 2.0 : 1.3, i == 0 ? Qt::SolidLine : Qt::DashLine);
    for (const auto& corner : c.image) line(c.centre, corner, pen);
    polygon(c.image, pen, Qt::NoBrush);
    label(c.centre, c.name, colour);
  }
  const QColor axis_colour[3] = {QColor(230, 80, 80), QColor(80, 200, 90), QColor(90, 140, 240)};
  const char* axis_name[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    line(Eigen::Vector3d::Zero(), s.axes[i], QPen(axis_colour[i], 2));
    label(s.axes[i], axis_name[i], axis_colour[i]);
  }
  p.setPen(QColor(150, 150, 150));
  p.drawText(rect().adjusted(8, 0, -8, -6), Qt::AlignBottom | Qt::AlignLeft,
             tr("%1 · drag: orbit · wheel: zoom · double-click: reset")
                 .arg(Count(long(s.boards.size()), tr("board"), tr("boards"))));
}

void RigSketch::mousePressEvent(QMouseEvent* e) { drag_from_ = e->position().toPoint(); }

void RigSketch::mouseMoveEvent(QMouseEvent* e) {
  if (!(e->buttons() & Qt::LeftButton)) return;
  const QPoint now = e->position().toPoint(), d = now - drag_from_;
  drag_from_ = now;
  view_->Turn(0.4 * d.x(), 0.4 * d.y());
  update();
}

void RigSketch::mouseDoubleClickEvent(QMouseEvent*) { ResetView(); }

void RigSketch::wheelEvent(QWheelEvent* e) {
  view_->Zoom(std::pow(1.0015, e->angleDelta().y()));
  update();
}

}  // namespace mirrorcap::ui
