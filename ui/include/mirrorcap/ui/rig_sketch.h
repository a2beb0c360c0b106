#pragma once
// The calibrated rig drawn in 3D for the calibration mode: the real camera (a frustum at the
// origin with its axes), each mirror plane as a translucent rectangle where the boards were
// reflected, each mirror's virtual camera (the real one reflected in that plane), and the
// board of every frame the adjustment used. Orbit by dragging, zoom with the wheel, reset
// with a double-click. Drawn with QPainter in a perspective of our own (no OpenGL context is
// needed, so it works on the offscreen platform and under Xvfb alike). GUI thread only.

#include <memory>

#include <QWidget>

namespace mirrorcap {
struct CalibrationResult;
struct TargetSpec;
}  // namespace mirrorcap

namespace mirrorcap::ui {

struct OrbitView;

class RigSketch : public QWidget {
  Q_OBJECT
 public:
  explicit RigSketch(QWidget* parent = nullptr);
  ~RigSketch() override;

  // Takes the rig, the board poses and the board's shape; Clear() forgets them.
  void SetCalibration(const CalibrationResult& result, const TargetSpec& target);
  void Clear();
  bool has_rig() const;
  int mirrors_drawn() const;
  int boards_drawn() const;

  // The point of view: turn about the vertical axis and tilt, degrees; zoom 1 = all in view.
  double yaw_deg() const;
  double pitch_deg() const;
  double zoom() const;
  void SetView(double yaw_deg, double pitch_deg, double zoom);
  void ResetView();

  QSize sizeHint() const override { return {420, 360}; }
  QSize minimumSizeHint() const override { return {200, 160}; }

 protected:
  void paintEvent(QPaintEvent*) override;
  void mousePressEvent(QMouseEvent*) override;
  void mouseMoveEvent(QMouseEvent*) override;
  void mouseDoubleClickEvent(QMouseEvent*) override;
  void wheelEvent(QWheelEvent*) override;

 private:
  struct Scene;  // rig_sketch.cc: the geometry in camera-frame mm
  std::unique_ptr<Scene> scene_;
  std::unique_ptr<OrbitView> view_;  // orbit_projection.h
  QPoint drag_from_;
};

}  // namespace mirrorcap::ui
