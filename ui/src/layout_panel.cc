#include "mirrorcap/ui/layout_panel.h"

#include <algorithm>
#include <cmath>

#include <QApplication>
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
#include <QShortcut>
#include <QSpinBox>
#include <QVBoxLayout>

#include <opencv2/imgproc.hpp>

#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/ui/image_tile.h"
#include "mirrorcap/ui/new_session_dialog.h"
#include "mirrorcap/ui/presenter.h"
#include "ui_text.h"

namespace mirrorcap::ui {

namespace {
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
  return BgrToQImage(shown);
}

// A starting layout for a take without one: the usual rig, the front view in the middle third
// and a mirror on each side, as rectangles a few pixels apart (the operator drags them onto
// the mirrors' edges).
ViewLayout ThreeViewLayout(cv::Size size) {
  ViewLayout l;
  l.image_size = size;
  const double w = size.width, h = size.height, gap = std::max(2.0, w * 0.005);
  auto rect = [&](double x0, double x1) {
    return std::vector<cv::Point2d>{{x0, 1}, {x1, 1}, {x1, h - 1}, {x0, h - 1}};
  };
  l.views.push_back({"left", true, rect(1, w * 0.3 - gap)});
  l.views.push_back({"front", false, rect(w * 0.3 + gap, w * 0.7 - gap)});
  l.views.push_back({"right", true, rect(w * 0.7 + gap, w - 1)});
  return l;
}

bool SameLayout(const ViewLayout& a, const ViewLayout& b) {
  if (a.image_size != b.image_size || a.views.size() != b.views.size()) return false;
  for (size_t v = 0; v < a.views.size(); ++v)
    if (a.views[v].name != b.views[v].name || a.views[v].mirror != b.views[v].mirror ||
        a.views[v].polygon != b.views[v].polygon)
      return false;
  return true;
}
}  // namespace

LayoutCanvas::LayoutCanvas(QWidget* parent) : QWidget(parent) {
  setFocusPolicy(Qt::StrongFocus);
  setMouseTracking(true);
  setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Expanding);
  setMinimumSize(320, 200);
}

void LayoutCanvas::SetImage(const QImage& image) {
  image_ = image;
  update();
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
  Q_EMIT editCommitted();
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
  Q_EMIT editCommitted();
  Q_EMIT selectionChanged();
  return vertex_;
}

void LayoutCanvas::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), QColor(22, 23, 26));
  const QTransform t = ImageToWidget();
  const QImage& image = image_;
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
    moved_ = false;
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
  moved_ = true;
  update();
  Q_EMIT layoutEdited();
}

void LayoutCanvas::mouseReleaseEvent(QMouseEvent*) {
  const bool drag = dragging_ && moved_;
  dragging_ = moved_ = false;
  if (drag) Q_EMIT editCommitted();  // one undo step per drag, not per mouse move
}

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
  canvas_ = new LayoutCanvas(this);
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
  // Where the frame comes from: the session, or a take opened here.
  source_ = new QLabel(side);
  source_->setObjectName("layout_source");
  source_->setWordWrap(true);
  sv->addWidget(source_);
  auto* open_row = new QHBoxLayout;
  auto* open_take = new QPushButton(tr("Open take ..."), side);
  open_take->setObjectName("layout_open_take");
  open_take->setToolTip(tr("Draw the layout over a frame of a video or an image folder "
                           "(no session needed: the step before tracking)"));
  connect(open_take, &QPushButton::clicked, this, [this] {
    QString take = QFileDialog::getExistingDirectory(this, tr("Image folder of a take"));
    if (take.isEmpty())
      take = QFileDialog::getOpenFileName(this, tr("Video of a take"), QString(),
                                          tr("Video (*.mkv *.mp4 *.avi *.mov);;All files (*)"));
    if (!take.isEmpty()) OpenTake(take);
  });
  auto* open_layout = new QPushButton(tr("Open layout ..."), side);
  open_layout->setObjectName("layout_open_file");
  connect(open_layout, &QPushButton::clicked, this, [this] {
    const QString f = QFileDialog::getOpenFileName(this, tr("Open layout"), path_->text(),
                                                   tr("Layout (*.json)"));
    if (!f.isEmpty()) OpenLayout(f);
  });
  open_row->addWidget(open_take);
  open_row->addWidget(open_layout);
  sv->addLayout(open_row);
  auto* frame_row = new QHBoxLayout;
  frame_row->addWidget(new QLabel(tr("take frame"), side));
  frame_spin_ = new QSpinBox(side);
  frame_spin_->setObjectName("layout_take_frame");
  frame_spin_->setEnabled(false);
  connect(frame_spin_, &QSpinBox::valueChanged, this, [this](int f) {
    if (take_ && f != take_frame_) ShowTakeFrame(f);
  });
  frame_row->addWidget(frame_spin_, 1);
  sv->addLayout(frame_row);
  auto* help = new QLabel(tr("Drag a vertex to move it. Double-click an edge to add a vertex; "
                             "right-click a vertex, or select it and press Delete, to remove it. "
                             "Ctrl+Z / Ctrl+Shift+Z: undo / redo."),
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
  revert->setToolTip(tr("Back to the session's layout (or the take's, as opened)"));
  connect(revert, &QPushButton::clicked, this, &LayoutPanel::Revert);
  buttons->addWidget(save_, 1);
  buttons->addWidget(revert);
  sv->addLayout(buttons);
  auto* history = new QHBoxLayout;
  undo_button_ = new QPushButton(tr("Undo"), side);
  undo_button_->setObjectName("layout_undo");
  redo_button_ = new QPushButton(tr("Redo"), side);
  redo_button_->setObjectName("layout_redo");
  connect(undo_button_, &QPushButton::clicked, this, [this] { Undo(); });
  connect(redo_button_, &QPushButton::clicked, this, [this] { Redo(); });
  history->addWidget(undo_button_);
  history->addWidget(redo_button_);
  sv->addLayout(history);
  sv->addStretch(1);
  h->addWidget(side);
  // The panel's own undo keys (the window's Ctrl+Z, the session's undo, is off outside the
  // correction workspace).
  for (const auto& [keys, fn] :
       {std::pair<QKeySequence, bool (LayoutPanel::*)()>{QKeySequence::Undo, &LayoutPanel::Undo},
        {QKeySequence(QStringLiteral("Ctrl+Shift+Z")), &LayoutPanel::Redo},
        {QKeySequence(QStringLiteral("Ctrl+Y")), &LayoutPanel::Redo}}) {
    auto* sc = new QShortcut(keys, this);
    sc->setContext(Qt::WidgetWithChildrenShortcut);
    connect(sc, &QShortcut::activated, this, [this, fn = fn] { (this->*fn)(); });
  }

  connect(canvas_, &LayoutCanvas::layoutEdited, this, &LayoutPanel::Edited);
  connect(canvas_, &LayoutCanvas::editCommitted, this, &LayoutPanel::Commit);
  connect(presenter_, &SessionPresenter::sessionOpened, this, [this] {
    take_.reset();  // the session's frames from now on
    take_path_.clear();
    frame_spin_->setEnabled(false);
    undo_.clear();
    redo_.clear();
    Restore(presenter_->layout());
    UseFrame(presenter_->image_bgr());
    const QFileInfo info(QDir(Q(presenter_->session()->dir().string())).absolutePath());
    path_->setText(info.absolutePath() + "/" + info.fileName() + "_layout.json");
  });
  connect(presenter_, &SessionPresenter::imageReady, this, [this] {
    if (!take_) UseFrame(presenter_->image_bgr());
  });
  UpdateSource();
  Edited();
}

LayoutPanel::~LayoutPanel() = default;

void LayoutPanel::UseFrame(const cv::Mat& bgr) {
  frame_bgr_ = bgr;
  canvas_->SetImage(bgr.empty() ? QImage() : BgrToQImage(bgr));
  UpdateSource();
  Edited();
}

void LayoutPanel::UpdateSource() {
  source_->setText(source_text());
  undo_button_->setEnabled(!undo_.empty());
  redo_button_->setEnabled(!redo_.empty());
}

QString LayoutPanel::source_text() const {
  if (take_)
    return tr("take %1, frame %2 of %3").arg(QFileInfo(take_path_).fileName()).arg(take_frame_)
        .arg(take_->FrameCount());
  if (presenter_->IsOpen())
    return tr("session %1, frame %2").arg(presenter_->SessionName()).arg(presenter_->frame());
  return tr("No frame: open a take (video or image folder) to draw its layout, or a session.");
}

bool LayoutPanel::OpenTake(const QString& take) {
  std::unique_ptr<FrameSource> source;
  cv::Mat frame;
  try {
    source = OpenReplay(S(take));
    frame = source->Read(0).image;
  } catch (const std::exception& e) {
    status_->setText(QStringLiteral("⚠ ") + Q(e.what()));
    return false;
  }
  frame = ToBgr8(frame);
  // The layout beside the take, if it reads and fits; else the three-view start.
  const TakeNeighbours beside = FindBesideTake(take);
  ViewLayout layout = ThreeViewLayout(frame.size());
  QString note = tr("a three-view start: drag the polygons onto the mirrors");
  if (!beside.layout.isEmpty()) {
    try {
      const ViewLayout found = LoadLayout(S(beside.layout));
      CheckLayoutMatchesFrame(found, frame.size(), S(beside.layout));
      layout = found;
      note = tr("from %1").arg(beside.layout);
    } catch (const std::exception& e) {
      note = tr("a three-view start (%1 was not usable: %2)").arg(beside.layout, Q(e.what()));
    }
  }
  take_ = std::move(source);
  take_path_ = take;
  take_frame_ = 0;
  take_layout_ = layout;
  undo_.clear();
  redo_.clear();
  {
    const QSignalBlocker block(frame_spin_);
    frame_spin_->setRange(0, std::max(0, take_->FrameCount() - 1));
    frame_spin_->setValue(0);
  }
  frame_spin_->setEnabled(true);
  const QFileInfo info(take);
  path_->setText(!beside.layout.isEmpty() ? beside.layout
                                          : QDir(info.isDir() ? info.absoluteFilePath() : info.absolutePath())
                                                .filePath("layout.json"));
  Restore(layout);
  UseFrame(frame);
  status_->setText(status_->text() + "\n" + tr("layout: %1").arg(note));
  return true;
}

bool LayoutPanel::ShowTakeFrame(int frame) {
  if (!take_ || frame < 0 || frame >= take_->FrameCount()) return false;
  cv::Mat image;
  try {
    image = take_->Read(frame).image;
  } catch (const std::exception& e) {
    status_->setText(QStringLiteral("⚠ ") + Q(e.what()));
    return false;
  }
  image = ToBgr8(image);
  take_frame_ = frame;
  {
    const QSignalBlocker block(frame_spin_);
    frame_spin_->setValue(frame);
  }
  UseFrame(image);
  return true;
}

bool LayoutPanel::OpenLayout(const QString& path) {
  ViewLayout layout;
  try {
    layout = LoadLayout(S(path));
  } catch (const std::exception& e) {
    status_->setText(QStringLiteral("⚠ ") + Q(e.what()));
    return false;
  }
  canvas_->SetLayout(layout);
  RebuildViews();
  Commit();
  path_->setText(path);
  Edited();
  return true;
}

void LayoutPanel::Restore(const ViewLayout& layout) {
  canvas_->SetLayout(layout);
  committed_ = layout;
  RebuildViews();
  UpdateSource();
  Edited();
}

void LayoutPanel::Commit() {
  const ViewLayout& now = canvas_->layout();
  if (SameLayout(now, committed_)) return;
  undo_.push_back(committed_);
  committed_ = now;
  redo_.clear();
  UpdateSource();
}

bool LayoutPanel::Undo() {
  if (undo_.empty()) return false;
  redo_.push_back(canvas_->layout());
  const ViewLayout back = undo_.back();
  undo_.pop_back();
  Restore(back);
  return true;
}

bool LayoutPanel::Redo() {
  if (redo_.empty()) return false;
  undo_.push_back(canvas_->layout());
  const ViewLayout next = redo_.back();
  redo_.pop_back();
  Restore(next);
  return true;
}

void LayoutPanel::Revert() {
  if (!take_ && !presenter_->IsOpen()) return;
  const ViewLayout target = take_ ? take_layout_ : presenter_->layout();
  if (SameLayout(target, canvas_->layout())) return;
  canvas_->SetLayout(target);
  RebuildViews();
  Commit();  // undoable like any edit
  Edited();
}

void LayoutPanel::RebuildViews() {
  const ViewLayout& now = canvas_->layout();
  if (mirror_.size() == now.views.size()) {
    // Same views (an undo, a revert): the check boxes stay, and so does the keyboard focus.
    for (size_t v = 0; v < mirror_.size(); ++v) {
      const QSignalBlocker block(mirror_[v]);
      mirror_[v]->setText(tr("%1: mirror view").arg(Q(now.views[v].name)));
      mirror_[v]->setChecked(now.views[v].mirror);
      crops_[v]->setObjectName(QStringLiteral("crop_%1").arg(v));
    }
    return;
  }
  const bool had_focus = isAncestorOf(QApplication::focusWidget());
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
      Commit();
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
  if (had_focus && !isAncestorOf(QApplication::focusWidget())) canvas_->setFocus();
}

QString LayoutPanel::Problem() const {
  if (!take_ && !presenter_->IsOpen()) return tr("no frame: open a take or a session");
  std::string why;
  if (!ValidateLayout(canvas_->layout(), &why)) return Q(why);
  try {
    if (!frame_bgr_.empty()) CheckLayoutMatchesFrame(canvas_->layout(), frame_bgr_.size(), "the frame");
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
  UpdateSource();
  UpdateCrops();
}

void LayoutPanel::UpdateCrops() {
  const cv::Mat& frame = frame_bgr_;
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
