#pragma once
// The perspective the 3D sketches (rig_sketch.h, review_panel.h) draw with: a viewer orbiting
// a scene's centre (turn about the vertical axis, then tilt; camera-frame mm, y down), framed
// so that a given set of points fills 90 % of the widget at zoom 1, centred on them, then
// panned by a pixel offset. QPainter-only: no OpenGL context needed. Private to ui/.

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include <QPointF>
#include <QSize>

#include <Eigen/Geometry>

namespace mirrorcap::ui {

struct OrbitView {
  double yaw_deg = 0, pitch_deg = 0, zoom = 1;
  QPointF pan_px;

  void Turn(double d_yaw_deg, double d_pitch_deg) {
    yaw_deg = std::remainder(yaw_deg + d_yaw_deg, 360.0);
    pitch_deg = std::clamp(pitch_deg + d_pitch_deg, -89.0, 89.0);
  }
  void Zoom(double factor) { zoom = std::clamp(zoom * factor, 0.2, 20.0); }
};

class OrbitProjection {
 public:
  // `fit`: the points to frame (empty: a unit box around `centre`).
  OrbitProjection(const OrbitView& view, QSize widget, const Eigen::Vector3d& centre,
                  double extent_mm, const std::vector<Eigen::Vector3d>& fit)
      : centre_(centre), eye_(3.0 * std::max(1.0, extent_mm)) {
    const double rad = M_PI / 180;
    rotation_ = (Eigen::AngleAxisd(-view.pitch_deg * rad, Eigen::Vector3d::UnitX()) *
                 Eigen::AngleAxisd(view.yaw_deg * rad, Eigen::Vector3d::UnitY()))
                    .toRotationMatrix();
    double lo_x = 1e30, hi_x = -1e30, lo_y = 1e30, hi_y = -1e30;
    for (const Eigen::Vector3d& x : fit) {
      const Eigen::Vector3d c = rotation_ * (x - centre_);
      const double z = c.z() + eye_;
      if (z < kNear * eye_) continue;
      lo_x = std::min(lo_x, c.x() / z), hi_x = std::max(hi_x, c.x() / z);
      lo_y = std::min(lo_y, c.y() / z), hi_y = std::max(hi_y, c.y() / z);
    }
    if (lo_x > hi_x) lo_x = lo_y = -0.3, hi_x = hi_y = 0.3;
    const double span_x = std::max(1e-9, hi_x - lo_x), span_y = std::max(1e-9, hi_y - lo_y);
    focal_ = 0.9 * view.zoom *
             std::min(std::max(1, widget.width() - 80) / span_x,
                      std::max(1, widget.height() - 40) / span_y);
    mid_ = QPointF(widget.width() / 2.0, widget.height() / 2.0) + view.pan_px -
           focal_ * QPointF((lo_x + hi_x) / 2, (lo_y + hi_y) / 2);
  }

  // Widget pixels of a scene point; nullopt behind (or too near) the viewer.
  std::optional<QPointF> operator()(const Eigen::Vector3d& x) const {
    const Eigen::Vector3d c = rotation_ * (x - centre_);
    const double z = c.z() + eye_;
    if (z < kNear * eye_) return std::nullopt;
    return mid_ + QPointF(focal_ * c.x() / z, focal_ * c.y() / z);
  }
  // Distance from the viewer along the view axis (larger = farther), for painting far first.
  double Depth(const Eigen::Vector3d& x) const { return (rotation_ * (x - centre_)).z(); }

 private:
  static constexpr double kNear = 0.05;
  Eigen::Vector3d centre_;
  double eye_;
  Eigen::Matrix3d rotation_;
  double focal_ = 1;
  QPointF mid_;
};

}  // namespace mirrorcap::ui
