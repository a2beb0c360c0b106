#include "mirrorcap/ui/image_tile.h"

#include <QPainter>

namespace mirrorcap::ui {

ImageTile::ImageTile(const QString& title, QWidget* parent) : QWidget(parent), title_(title) {
  setMinimumSize(160, 140);
  setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Expanding);
  setFocusPolicy(Qt::ClickFocus);  // a click takes the keys back from the settings form
}

void ImageTile::SetImage(const QImage& image, const QString& caption) {
  image_ = image;
  caption_ = caption;
  update();
}

void ImageTile::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), QColor(22, 23, 26));
  const int line = fontMetrics().height() + 4;
  QFont bold = font();
  bold.setBold(true);
  p.setFont(bold);
  p.setPen(QColor(226, 228, 232));
  p.drawText(QRect(6, 2, width() - 12, line), Qt::AlignLeft | Qt::AlignVCenter, title_);
  p.setFont(font());
  p.setPen(QColor(168, 171, 178));
  p.drawText(QRect(6, height() - line, width() - 12, line), Qt::AlignLeft | Qt::AlignVCenter,
             caption_);
  const QRect area(4, line + 2, width() - 8, height() - 2 * line - 4);
  if (image_.isNull() || area.width() < 4 || area.height() < 4) {
    p.drawText(area, Qt::AlignCenter, tr("not computed"));
    return;
  }
  const QSize s = image_.size().scaled(area.size(), Qt::KeepAspectRatio);
  const QRect target(area.x() + (area.width() - s.width()) / 2,
                     area.y() + (area.height() - s.height()) / 2, s.width(), s.height());
  // Sharp pixels when enlarged (the operator looks for single-pixel creases), smooth when shrunk.
  p.setRenderHint(QPainter::SmoothPixmapTransform, s.width() < image_.width());
  p.drawImage(target, image_);
}

}  // namespace mirrorcap::ui
