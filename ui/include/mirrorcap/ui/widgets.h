#pragma once
// The workspace's widgets. Each shows the presenter's state and forwards the operator's intent
// to it (presenter.h); none changes the tracks itself. Thread-safety: GUI thread only.

#include <string>
#include <vector>

#include <QAbstractListModel>
#include <QAbstractTableModel>
#include <QColor>
#include <QPointF>
#include <QRectF>
#include <QTransform>
#include <QWidget>

#include <opencv2/core/types.hpp>

#include "mirrorcap/tracking/tracks.h"

class QSlider;
class QLabel;

namespace mirrorcap::ui {

class SessionPresenter;

// The colour a status is drawn in (panes, table, timeline, legend).
QColor StatusColor(TrackStatus status);

// One view of the frame (the bounding box of its layout polygon): the image, the markers with
// labels in status colours, the selection, the epipolar curve of the selected marker and its
// predicted position. Wheel zooms around the cursor; left-drag on empty space or middle-drag
// pans; left-drag on a marker moves it (one move edit on release, a loupe while dragging); a
// click on empty space places the selected marker when it has no position here (snapping to
// the detected dot unless Shift is held), otherwise clears the selection.
class ViewPane : public QWidget {
  Q_OBJECT
 public:
  ViewPane(SessionPresenter* presenter, int view, QWidget* parent = nullptr);
  int view() const { return view_; }
  // Mirror views drawn flipped left-right so they read like a camera image.
  void SetUnmirrored(bool unmirrored);
  bool unmirrored() const { return unmirrored_; }
  void ResetZoom();
  double zoom() const { return zoom_; }
  // Full-image px <-> widget coordinates.
  QTransform ImageToWidget() const;
  QPointF ToWidget(cv::Point2d image_px) const;
  QPointF ToImage(QPointF widget) const;
  // The marker drawn nearest `widget` (within 8 px), or "".
  std::string MarkerAt(QPointF widget) const;
  // The frame whose image the last paint drew (-1 none): the scrubbing benchmark's end mark.
  int painted_frame() const { return painted_frame_; }

  QSize sizeHint() const override { return {420, 560}; }

 protected:
  void paintEvent(QPaintEvent*) override;
  void wheelEvent(QWheelEvent*) override;
  void mousePressEvent(QMouseEvent*) override;
  void mouseMoveEvent(QMouseEvent*) override;
  void mouseReleaseEvent(QMouseEvent*) override;

 private:
  enum class Drag { kNone, kPending, kPan, kMove };
  void DrawLoupe(class QPainter& p, cv::Point2d at);

  SessionPresenter* presenter_;
  int view_;
  QRectF roi_;  // the polygon's bounding box, full-image px (pixel edges)
  bool mirror_ = false, unmirrored_ = false;
  double zoom_ = 1.0;
  QPointF pan_;
  Drag drag_ = Drag::kNone;
  QPointF press_pos_, last_pos_;
  std::string drag_marker_;
  cv::Point2d drag_offset_, drag_to_;
  int painted_frame_ = -1;
};

// Slider plus a lane painting, per frame, the flagged observations by status, the frames the
// last re-track changed and the current frame; a click or drag on the lane jumps there.
class TimelineWidget : public QWidget {
  Q_OBJECT
 public:
  explicit TimelineWidget(SessionPresenter* presenter, QWidget* parent = nullptr);
  QSlider* slider() const { return slider_; }
  QWidget* lane() const { return lane_; }
  int FrameAtLaneX(int x) const;

 protected:
  bool eventFilter(QObject* watched, QEvent* event) override;

 private:
  void PaintLane();
  void Sync();
  SessionPresenter* presenter_;
  QSlider* slider_;
  QWidget* lane_;
  QLabel* label_;
};

// The markers: label, status in each view at this frame (a likely label swap marked), the
// reprojection residual at this frame (px), share of measured rows.
class MarkerTableModel : public QAbstractTableModel {
  Q_OBJECT
 public:
  explicit MarkerTableModel(SessionPresenter* presenter, QObject* parent = nullptr);
  int rowCount(const QModelIndex& parent = {}) const override;
  int columnCount(const QModelIndex& parent = {}) const override;
  QVariant data(const QModelIndex& index, int role) const override;
  QVariant headerData(int section, Qt::Orientation o, int role) const override;
  int RowOf(const std::string& marker) const;
  const std::string& MarkerOf(int row) const { return labels_[row]; }
  // Measured share of `marker`: its tracked or manual rows / its rows that are not occluded.
  double MeasuredShare(const std::string& marker) const;

 private:
  void Rebuild();
  void FrameChanged();
  SessionPresenter* presenter_;
  std::vector<std::string> labels_;
  std::vector<double> measured_;
};

// The undo stack (oldest first), then the redo stack (greyed, next redo first).
class HistoryModel : public QAbstractListModel {
  Q_OBJECT
 public:
  explicit HistoryModel(SessionPresenter* presenter, QObject* parent = nullptr);
  int rowCount(const QModelIndex& parent = {}) const override;
  QVariant data(const QModelIndex& index, int role) const override;

 private:
  SessionPresenter* presenter_;
};

// The status colours, one swatch each.
class LegendWidget : public QWidget {
  Q_OBJECT
 public:
  explicit LegendWidget(QWidget* parent = nullptr);
  QSize sizeHint() const override;

 protected:
  void paintEvent(QPaintEvent*) override;
};

// The shortcut table over the workspace (`?` shows and hides it; a click hides it).
class HelpOverlay : public QWidget {
  Q_OBJECT
 public:
  explicit HelpOverlay(QWidget* parent);

 protected:
  void paintEvent(QPaintEvent*) override;
  void mousePressEvent(QMouseEvent*) override;
};

}  // namespace mirrorcap::ui
