#pragma once
// Layout editor mode: the view polygons over a frame — the open session's current frame, or,
// with no session (before the first track: right after capture), a frame of a take (video or
// image folder) opened here, starting from the layout.json beside it or a three-view default.
// Drag a vertex to move it, double-click an edge to add a vertex there, right-click a vertex
// (or select it and press Delete) to remove it (a polygon keeps 3); each view's mirror flag;
// undo / redo (Ctrl+Z, Ctrl+Shift+Z) of every edit; the crops each view cuts out (ExtractView,
// as the tracker sees them); the layout checked as the CLI checks a layout.json
// (ValidateLayout, and the frame size) on every change, and saved atomically (SaveLayout) only
// when it passes. Thread-safety: GUI thread only.

#include <memory>
#include <vector>

#include <QImage>

#include <QPointF>
#include <QString>
#include <QTransform>
#include <QWidget>

#include <opencv2/core/mat.hpp>

#include "mirrorcap/capture/view_layout.h"

class QCheckBox;
class QLabel;
class QLineEdit;
class QPushButton;
class QSpinBox;
class QVBoxLayout;

namespace mirrorcap {
class FrameSource;
}

namespace mirrorcap::ui {

class ImageTile;
class SessionPresenter;

// The frame with the editable polygons.
class LayoutCanvas : public QWidget {
  Q_OBJECT
 public:
  explicit LayoutCanvas(QWidget* parent = nullptr);
  void SetLayout(const ViewLayout& layout);
  void SetImage(const QImage& image);  // the frame drawn under the polygons
  const ViewLayout& layout() const { return layout_; }
  ViewLayout& mutable_layout() { return layout_; }
  int selected_view() const { return view_; }
  int selected_vertex() const { return vertex_; }
  QTransform ImageToWidget() const;
  QPointF ToWidget(const cv::Point2d& p) const;
  bool RemoveVertex(int view, int vertex);  // false when it would leave fewer than 3
  // Inserts a vertex on the edge nearest `image_px` (within 6 screen px); its index, or -1.
  int InsertVertexAt(QPointF widget);

 Q_SIGNALS:
  void layoutEdited();     // a vertex moved, was added or removed
  void editCommitted();    // an edit is complete (a drag released, a vertex added/removed)
  void selectionChanged();

 protected:
  void paintEvent(QPaintEvent*) override;
  void mousePressEvent(QMouseEvent*) override;
  void mouseMoveEvent(QMouseEvent*) override;
  void mouseReleaseEvent(QMouseEvent*) override;
  void mouseDoubleClickEvent(QMouseEvent*) override;
  void keyPressEvent(QKeyEvent*) override;

 private:
  bool VertexAt(QPointF widget, int* view, int* vertex) const;
  QImage image_;
  ViewLayout layout_;
  int view_ = -1, vertex_ = -1;
  bool dragging_ = false, moved_ = false;
};

class LayoutPanel : public QWidget {
  Q_OBJECT
 public:
  explicit LayoutPanel(SessionPresenter* presenter, QWidget* parent = nullptr);
  ~LayoutPanel() override;
  LayoutCanvas* canvas() const { return canvas_; }
  // Edits over a frame of `take` (video or image folder) instead of the session's: from the
  // layout.json beside it, else a three-view default; saved beside the take by default.
  // False (and why in the status line) if it cannot be read.
  bool OpenTake(const QString& take);
  bool ShowTakeFrame(int frame);  // a frame of the opened take
  bool OpenLayout(const QString& path);  // a layout.json to edit (an undoable step)
  // The check the CLI makes of a layout.json: "" when valid, else the one-line reason.
  QString Problem() const;
  bool Save();  // to the path in the form; false (and why) when invalid or not written
  void Revert();  // back to the session's layout (or the take's as opened); undoable
  bool Undo();
  bool Redo();
  int undo_depth() const { return int(undo_.size()); }
  int redo_depth() const { return int(redo_.size()); }
  QString status_text() const;
  QString source_text() const;  // what the frame is: the session's, or the take's

 Q_SIGNALS:
  void saved(const QString& path);

 private:
  void Edited();
  void Commit();  // records the edit just made as one undo step
  void Restore(const ViewLayout& layout);  // shows `layout` (undo, redo, revert, open)
  void UseFrame(const cv::Mat& bgr);
  void UpdateSource();
  void RebuildViews();
  void UpdateCrops();
  SessionPresenter* presenter_;
  LayoutCanvas* canvas_;
  std::unique_ptr<FrameSource> take_;  // the take opened here (null: the session's frames)
  QString take_path_;
  ViewLayout take_layout_;             // the take's layout as opened (Revert's target)
  cv::Mat frame_bgr_;                  // the frame under the polygons
  int take_frame_ = 0;
  ViewLayout committed_;               // the layout after the last undo step
  std::vector<ViewLayout> undo_, redo_;
  QLabel* source_ = nullptr;
  QSpinBox* frame_spin_ = nullptr;
  QPushButton* undo_button_ = nullptr;
  QPushButton* redo_button_ = nullptr;
  QVBoxLayout* views_box_ = nullptr;
  QWidget* views_host_ = nullptr;
  std::vector<QCheckBox*> mirror_;
  std::vector<ImageTile*> crops_;
  QWidget* crops_host_ = nullptr;
  QLabel* status_ = nullptr;
  QLineEdit* path_ = nullptr;
  QPushButton* save_ = nullptr;
};

}  // namespace mirrorcap::ui
