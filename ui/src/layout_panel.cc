#include "mirrorcap/ui/layout_panel.h"

#include <algorithm>
#include <cmath>

#include <QCheckBox>
#include <QDir>
#include <QFileDialog>
#include <QFileInfo>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QKeyEvent>
#include <QLabel>
#include <QLineEdit>
#include <QMouseEvent>
#include <QPainter>
#include <QPainterPath>
#include <QPushButton>
#include <QVBoxLayout>

#include <opencv2/imgproc.hpp>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/ui/image_tile.h"
#include "mirrorcap/ui/presenter.h"

namespace mirrorcap::ui {

namespace {
QString Q(const std::string& s) { return QString::fromStdString(s); }
constexpr double kHitPx = 8.0;   // a vertex is hit within this many screen px
constexpr double kEdgePx = 6.0;  // an edge is hit within this many screen px

QColor ViewColor(const ViewRegion& view, int index) {
  if (!view.mirror) return QColor(61, 180, 230);
  return index % 2 ? QColor(240, 160, 60) : QColor(120, 210, 110);
}

QImage CropImage(const ViewCrop& crop) {
  cv::Mat shown = crop.image.clone();
  cv::Mat dim;
  shown.convertTo(dim, -1, 0.35);
  dim.copyTo(shown, ~crop.mask);  // outside the polygon: kept for filters, shown dimmed
  cv::Mat bgra;
  cv::cvtColor(shown, bgra, cv::COLOR_BGR2BGRA);
  return QImage(bgra.data, bgra.cols, bgra.rows, int(bgra.step), QImage::Format_RGB32).copy();
}
}  // namespace

LayoutCanvas::LayoutCanvas(SessionPresenter* presenter, QWidget* parent)
    : QWidget(parent), presenter_(presenter) {
  setFocusPolicy(Qt::StrongFocus);
  setMouseTracking(true);
  setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Expanding);
  setMinimumSize(320, 200);
  connect(presenter_, &SessionPresenter::imageReady, this, [this] { update(); });
}

void LayoutCanvas::SetLayout(const ViewLayout& layout) {
  layout_ = layout;
  view_ = layout_.views.empty() ? -1 : 0;
  vertex_ = -1;
  dragging_ = false;
  update();
}

QTransform LayoutCanvas::ImageToWidget() const {
  const double w = std::max(1, layout_.image_size.width), h = std::max(1, layout_.image_size.height);
  const double margin = 8;
  const double s = std::min((width() - 2 * margin) / w, (height() - 2 * margin) / h);
  const double x0 = (width() - s * w) / 2, y0 = (height() - s * h) / 2;
  return QTransform(s, 0, 0, s, x0, y0);
}

QPointF LayoutCanvas::ToWidget(const cv::Point2d& p) const {
  return ImageToWidget().map(QPointF(p.x, p.y));
}

bool LayoutCanvas::VertexAt(QPointF widget, int* view, int* vertex) const {
  double best = kHitPx;
  bool found = false;
  for (int v = 0; v < int(layout_.views.size()); ++v)
    for (int i = 0; i < int(layout_.views[v].polygon.size()); ++i) {
      const QPointF d = ToWidget(layout_.views[v].polygon[i]) - widget;
      const double dist = std::hypot(d.x(), d.y());
      // The selected view's vertices win ties with a neighbour's (shared borders).
      if (dist < best || (found && dist <= best && v == view_)) {
        best = dist;
        *view = v;
        *vertex = i;
        found = true;
      }
    }
  return found;
}

bool LayoutCanvas::RemoveVertex(int view, int vertex) {
  if (view < 0 || view >= int(layout_.views.size())) return false;
  auto& poly = layout_.views[view].polygon;
  if (poly.size() <= 3 || vertex < 0 || vertex >= int(poly.size())) return false;
  poly.erase(poly.begin() + vertex);
  view_ = view;
  vertex_ = -1;
  update();
  Q_EMIT layoutEdited();
  return true;
}

int LayoutCanvas::InsertVertexAt(QPointF widget) {
  const QTransform inv = ImageToWidget().inverted();
  double best = kEdgePx;
  int best_view = -1, best_edge = -1;
  QPointF best_point;
  for (int v = 0; v < int(layout_.views.size()); ++v) {
    const auto& poly = layout_.views[v].polygon;
    for (int i = 0; i < int(poly.size()); ++i) {
      const QPointF a = ToWidget(poly[i]), b = ToWidget(poly[(i + 1) % poly.size()]);
      const QPointF ab = b - a;
      const double len2 = QPointF::dotProduct(ab, ab);
      if (len2 <= 0) continue;
      const double t = std::clamp(QPointF::dotProduct(widget - a, ab) / len2, 0.0, 1.0);
      const QPointF on = a + t * ab;
      const double dist = std::hypot(on.x() - widget.x(), on.y() - widget.y());
      if (dist < best && t > 0.01 && t < 0.99) {
        best = dist;
        best_view = v;
        best_edge = i;
        best_point = on;
      }
    }
  }
  if (best_view < 0) return -1;
  const QPointF img = inv.map(best_point);
  auto& poly = layout_.views[best_view].polygon;
  poly.insert(poly.begin() + best_edge + 1, cv::Point2d(img.x(), img.y()));
  view_ = best_view;
  vertex_ = best_edge + 1;
  update();
  Q_EMIT layoutEdited();
  Q_EMIT selectionChanged();
  return vertex_;
}

void LayoutCanvas::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), QColor(22, 23, 26));
  const QTransform t = ImageToWidget();
  const QImage& image = presenter_->image();
  if (!image.isNull()) {
    p.setRenderHint(QPainter::SmoothPixmapTransform, t.m11() < 1.0);
    p.drawImage(t.mapRect(QRectF(0, 0, image.width(), image.height())), image);
  }
  p.setRenderHint(QPainter::Antialiasing, true);
  for (int v = 0; v < int(layout_.views.size()); ++v) {
    const ViewRegion& view = layout_.views[v];
    QPolygonF poly;
    for (const auto& q : view.polygon) poly << ToWidget(q);
    const QColor c = ViewColor(view, v);
    QColor fill = c;
    fill.setAlpha(v == view_ ? 55 : 28);
    p.setBrush(fill);
    p.setPen(QPen(c, v == view_ ? 2.5 : 1.5));
    p.drawPolygon(poly);
    // Vertices: squares, the selected one filled white.
    for (int i = 0; i < poly.size(); ++i) {
      const bool sel = v == view_ && i == vertex_;
      p.setPen(QPen(sel ? Qt::white : c, 1.5));
      p.setBrush(sel ? QBrush(Qt::white) : QBrush(QColor(22, 23, 26)));
      p.drawRect(QRectF(poly[i] - QPointF(3, 3), QSizeF(6, 6)));
    }
    if (!poly.isEmpty()) {
      // The name on a dark plate inside the polygon, a fifth down from its top: at the box's
      // corner it sat on the sloping mirror edges' vertices (seen in the screenshots).
      QFont f = font();
      f.setBold(true);
      p.setFont(f);
      const QRectF box = poly.boundingRect();
      const QString label = Q(view.name) + (view.mirror ? tr(" (mirror)") : QString());
      const QFontMetrics fm(f);
      QRectF plate(0, 0, fm.horizontalAdvance(label) + 12, fm.height() + 4);
      plate.moveCenter(QPointF(box.center().x(), box.top() + box.height() * 0.2));
      p.setPen(Qt::NoPen);
      p.setBrush(QColor(10, 11, 13, 190));
      p.drawRoundedRect(plate, 3, 3);
      p.setPen(c);
      p.drawText(plate, Qt::AlignCenter, label);
    }
  }
}

void LayoutCanvas::mousePressEvent(QMouseEvent* e) {
  setFocus();
  int v = -1, i = -1;
  const bool hit = VertexAt(e->position(), &v, &i);
  if (e->button() == Qt::RightButton) {
    if (hit) RemoveVertex(v, i);
    return;
  }
  if (e->button() != Qt::LeftButton) return;
  if (hit) {
    view_ = v;
    vertex_ = i;
    dragging_ = true;
  } else {
    // A click inside a polygon selects its view.
    const QPointF img = ImageToWidget().inverted().map(e->position());
    vertex_ = -1;
    for (int k = 0; k < int(layout_.views.size()); ++k) {
      QPolygonF poly;
      for (const auto& q : layout_.views[k].polygon) poly << QPointF(q.x, q.y);
      if (poly.containsPoint(img, Qt::OddEvenFill)) view_ = k;
    }
  }
  update();
  Q_EMIT selectionChanged();
}

void LayoutCanvas::mouseMoveEvent(QMouseEvent* e) {
  int v = -1, i = -1;
  setCursor(dragging_ || VertexAt(e->position(), &v, &i) ? Qt::SizeAllCursor : Qt::ArrowCursor);
  if (!dragging_) return;
  const QPointF img = ImageToWidget().inverted().map(e->position());
  // Vertices stay on the image (a polygon must lie inside it).
  const double x = std::clamp(img.x(), 0.0, double(layout_.image_size.width));
  const double y = std::clamp(img.y(), 0.0, double(layout_.image_size.height));
  layout_.views[view_].polygon[vertex_] = cv::Point2d(std::round(x * 10) / 10, std::round(y * 10) / 10);
  update();
  Q_EMIT layoutEdited();
}

void LayoutCanvas::mouseReleaseEvent(QMouseEvent*) { dragging_ = false; }

void LayoutCanvas::mouseDoubleClickEvent(QMouseEvent* e) {
  if (e->button() == Qt::LeftButton) InsertVertexAt(e->position());
}

void LayoutCanvas::keyPressEvent(QKeyEvent* e) {
  if ((e->key() == Qt::Key_Delete || e->key() == Qt::Key_Backspace) && vertex_ >= 0) {
    RemoveVertex(view_, vertex_);
    return;
  }
  QWidget::keyPressEvent(e);
}

LayoutPanel::LayoutPanel(SessionPresenter* presenter, QWidget* parent)
    : QWidget(parent), presenter_(presenter) {
  auto* h = new QHBoxLayout(this);
  h->setContentsMargins(4, 4, 4, 4);
  auto* left = new QVBoxLayout;
  canvas_ = new LayoutCanvas(presenter_, this);
  canvas_->setObjectName("layout_canvas");
  left->addWidget(canvas_, 3);
  crops_host_ = new QWidget(this);
  auto* crops = new QHBoxLayout(crops_host_);
  crops->setContentsMargins(0, 0, 0, 0);
  left->addWidget(crops_host_, 1);
  h->addLayout(left, 1);

  auto* side = new QWidget(this);
  side->setMinimumWidth(280);
  side->setMaximumWidth(360);
  auto* sv = new QVBoxLayout(side);
  sv->setContentsMargins(4, 0, 0, 0);
  auto* help = new QLabel(tr("Drag a vertex to move it. Double-click an edge to add a vertex; "
                             "right-click a vertex, or select it and press Delete, to remove it."),
                          side);
  help->setWordWrap(true);
  help->setStyleSheet("color: #a8abb2");
  sv->addWidget(help);
  auto* views = new QGroupBox(tr("Views"), side);
  views_box_ = new QVBoxLayout(views);
  sv->addWidget(views);
  status_ = new QLabel(side);
  status_->setObjectName("layout_status");
  status_->setWordWrap(true);
  sv->addWidget(status_);
  path_ = new QLineEdit(side);
  path_->setObjectName("layout_out");
  auto* browse = new QPushButton(tr("..."), side);
  connect(browse, &QPushButton::clicked, this, [this] {
    const QString f = QFileDialog::getSaveFileName(this, tr("Save layout"), path_->text(),
                                                   tr("Layout (*.json)"));
    if (!f.isEmpty()) path_->setText(f);
  });
  auto* path_row = new QHBoxLayout;
  path_row->addWidget(path_, 1);
  path_row->addWidget(browse);
  sv->addWidget(new QLabel(tr("save as"), side));
  sv->addLayout(path_row);
  auto* buttons = new QHBoxLayout;
  save_ = new QPushButton(tr("Save layout.json"), side);
  save_->setObjectName("save_layout");
  save_->setMinimumHeight(32);
  connect(save_, &QPushButton::clicked, this, [this] { Save(); });
  auto* revert = new QPushButton(tr("Revert"), side);
  revert->setObjectName("revert_layout");
  revert->setToolTip(tr("Back to the session's layout"));
  connect(revert, &QPushButton::clicked, this, &LayoutPanel::Revert);
  buttons->addWidget(save_, 1);
  buttons->addWidget(revert);
  sv->addLayout(buttons);
  sv->addStretch(1);
  h->addWidget(side);

  connect(canvas_, &LayoutCanvas::layoutEdited, this, &LayoutPanel::Edited);
  connect(presenter_, &SessionPresenter::sessionOpened, this, [this] {
    Revert();
    const QFileInfo info(QDir(Q(presenter_->session()->dir().string())).absolutePath());
    path_->setText(info.absolutePath() + "/" + info.fileName() + "_layout.json");
  });
  connect(presenter_, &SessionPresenter::imageReady, this, [this] { UpdateCrops(); });
}

void LayoutPanel::Revert() {
  if (!presenter_->IsOpen()) return;
  canvas_->SetLayout(presenter_->layout());
  RebuildViews();
  Edited();
}

void LayoutPanel::RebuildViews() {
  for (QCheckBox* c : mirror_) delete c;
  mirror_.clear();
  for (ImageTile* t : crops_) delete t;
  crops_.clear();
  const ViewLayout& layout = canvas_->layout();
  for (int v = 0; v < int(layout.views.size()); ++v) {
    auto* c = new QCheckBox(tr("%1: mirror view").arg(Q(layout.views[v].name)), this);
    c->setObjectName(QStringLiteral("mirror_%1").arg(v));
    c->setChecked(layout.views[v].mirror);
    connect(c, &QCheckBox::toggled, this, [this, v](bool on) {
      canvas_->mutable_layout().views[v].mirror = on;
      canvas_->update();
      Edited();
    });
    views_box_->addWidget(c);
    mirror_.push_back(c);
    auto* tile = new ImageTile(Q(layout.views[v].name), crops_host_);
    tile->setObjectName(QStringLiteral("crop_%1").arg(v));
    tile->setMinimumSize(120, 100);
    crops_host_->layout()->addWidget(tile);
    crops_.push_back(tile);
  }
}

QString LayoutPanel::Problem() const {
  if (!presenter_->IsOpen()) return tr("no session is open");
  std::string why;
  if (!ValidateLayout(canvas_->layout(), &why)) return Q(why);
  const cv::Mat& frame = presenter_->image_bgr();
  try {
    if (!frame.empty()) CheckLayoutMatchesFrame(canvas_->layout(), frame.size(), "the frame");
  } catch (const std::exception& e) {
    return Q(e.what());
  }
  return {};
}

void LayoutPanel::Edited() {
  const QString problem = Problem();
  status_->setText(problem.isEmpty() ? tr("✓ valid: the CLI accepts this layout")
                                     : QStringLiteral("⚠ ") + problem);
  status_->setStyleSheet(problem.isEmpty() ? "color: #7fd17f" : "color: #f0a060");
  save_->setEnabled(problem.isEmpty());
  UpdateCrops();
}

void LayoutPanel::UpdateCrops() {
  const cv::Mat& frame = presenter_->image_bgr();
  const bool valid = Problem().isEmpty();
  const ViewLayout& layout = canvas_->layout();
  for (int v = 0; v < int(crops_.size()) && v < int(layout.views.size()); ++v) {
    if (!valid || frame.empty()) {
      crops_[v]->SetImage({}, valid ? tr("no frame yet") : tr("invalid layout"));
      continue;
    }
    const ViewCrop crop = ExtractView(frame, layout, v, false);
    crops_[v]->SetImage(CropImage(crop), tr("%1 x %2 px at (%3, %4)")
                                             .arg(crop.roi.width)
                                             .arg(crop.roi.height)
                                             .arg(crop.roi.x)
                                             .arg(crop.roi.y));
  }
}

QString LayoutPanel::status_text() const { return status_->text(); }

bool LayoutPanel::Save() {
  const QString problem = Problem();
  const QString path = path_->text().trimmed();
  if (!problem.isEmpty() || path.isEmpty()) {
    status_->setText(QStringLiteral("⚠ not saved: ") + (problem.isEmpty() ? tr("no file name") : problem));
    return false;
  }
  try {
    SaveLayout(path.toStdString(), canvas_->layout());
  } catch (const std::exception& e) {
    status_->setText(QStringLiteral("⚠ not saved: ") + Q(e.what()));
    return false;
  }
  status_->setText(tr("✓ saved %1 (%2 views)").arg(path).arg(canvas_->layout().views.size()));
  Q_EMIT saved(path);
  return true;
}

}  // namespace mirrorcap::ui
