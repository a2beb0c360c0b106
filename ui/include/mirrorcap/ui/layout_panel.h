#pragma once
// Layout editor mode: the view polygons over the current frame. Drag a vertex to move it,
// double-click an edge to add a vertex there, right-click a vertex (or select it and press
// Delete) to remove it (a polygon keeps 3); each view's mirror flag; the crops each view cuts
// out (ExtractView, as the tracker sees them); the layout checked as the CLI checks a
// layout.json (ValidateLayout, and the frame size) on every change, and saved atomically
// (SaveLayout) only when it passes. Thread-safety: GUI thread only.

#include <vector>

#include <QPointF>
#include <QString>
#include <QTransform>
#include <QWidget>

#include "mirrorcap/capture/view_layout.h"

class QCheckBox;
class QLabel;
class QLineEdit;
class QPushButton;
class QVBoxLayout;

namespace mirrorcap::ui {

class ImageTile;
class SessionPresenter;

// The frame with the editable polygons.
class LayoutCanvas : public QWidget {
  Q_OBJECT
 public:
  LayoutCanvas(SessionPresenter* presenter, QWidget* parent = nullptr);
  void SetLayout(const ViewLayout& layout);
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
  SessionPresenter* presenter_;
  ViewLayout layout_;
  int view_ = -1, vertex_ = -1;
  bool dragging_ = false;
};

class LayoutPanel : public QWidget {
  Q_OBJECT
 public:
  explicit LayoutPanel(SessionPresenter* presenter, QWidget* parent = nullptr);
  LayoutCanvas* canvas() const { return canvas_; }
  // The check the CLI makes of a layout.json: "" when valid, else the one-line reason.
  QString Problem() const;
  bool Save();  // to the path in the form; false (and why) when invalid or not written
  void Revert();  // back to the session's layout
  QString status_text() const;

 Q_SIGNALS:
  void saved(const QString& path);

 private:
  void Edited();
  void RebuildViews();
  void UpdateCrops();
  SessionPresenter* presenter_;
  LayoutCanvas* canvas_;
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
