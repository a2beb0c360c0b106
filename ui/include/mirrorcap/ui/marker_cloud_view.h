#pragma once
// The 3D review's view: the reconstructed markers of one frame as points (filled: measured,
// coloured by their reprojection RMS; hollow: interpolated), with trails over the frames before
// it, the selected marker ringed and labelled, and the frame's axes. Drag to orbit, Shift+drag
// or the right button to pan, wheel to zoom, double-click to reset; a click on a point emits
// markerClicked. Drawn with QPainter in its own perspective (orbit_projection.h): no OpenGL
// context needed. The framing is fixed over the take (all its points), so a frame change does
// not move the camera. GUI thread only.

#include <memory>

#include <QPointF>
#include <QString>
#include <QWidget>

namespace mirrorcap {
struct Trajectories;
}

namespace mirrorcap::ui {

struct OrbitView;
class OrbitProjection;

class MarkerCloudView : public QWidget {
  Q_OBJECT
 public:
  explicit MarkerCloudView(QWidget* parent = nullptr);
  ~MarkerCloudView() override;

  void SetTrajectories(std::shared_ptr<const Trajectories> trajectories);  // null: none
  void SetFrame(int frame);
  void SetTrailFrames(int frames);   // 0: no trails
  void SetSelected(const QString& marker);
  void SetLabelsShown(bool shown);
  void ResetView();

  int frame() const { return frame_; }
  int trail_frames() const { return trail_frames_; }
  int points_drawn() const { return points_drawn_; }  // at the last paint
  // Where `marker` is drawn at the current frame (widget px); nullopt-like: (-1,-1) if not.
  QPointF ScreenPosition(const QString& marker) const;
  double yaw_deg() const;
  double pitch_deg() const;

  QSize sizeHint() const override { return {600, 480}; }

 Q_SIGNALS:
  void markerClicked(const QString& marker);

 protected:
  void paintEvent(QPaintEvent*) override;
  void mousePressEvent(QMouseEvent*) override;
  void mouseMoveEvent(QMouseEvent*) override;
  void mouseReleaseEvent(QMouseEvent*) override;
  void mouseDoubleClickEvent(QMouseEvent*) override;
  void wheelEvent(QWheelEvent*) override;

 private:
  struct Scene;  // marker_cloud_view.cc: framing of the take
  OrbitProjection Projection() const;  // needs scene_
  QPointF ScreenPosition(const QString& marker, const OrbitProjection& project) const;
  std::shared_ptr<const Trajectories> trajectories_;
  std::unique_ptr<Scene> scene_;
  std::unique_ptr<OrbitView> view_;
  int frame_ = 0, trail_frames_ = 10, points_drawn_ = 0;
  QString selected_;
  bool labels_ = false;
  QPoint press_at_, drag_from_;
  bool dragged_ = false;
};

}  // namespace mirrorcap::ui
