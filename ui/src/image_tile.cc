#include "mirrorcap/ui/image_tile.h"

#include <opencv2/imgproc.hpp>

#include <QPainter>

#include "ui_text.h"

namespace mirrorcap::ui {

// Format_RGB32 (bytes B, G, R, 0xff: what cv::COLOR_BGR2BGRA writes) is the raster paint
// engine's native format: painting it converts nothing, where an RGB888 image is converted
// whole on every drawImage (measured: the largest cost of a cached scrub step).
cv::Mat ToBgr8(const cv::Mat& frame) {
  cv::Mat out = frame;
  if (out.depth() != CV_8U) out.convertTo(out, CV_8U, 1.0 / 256.0);
  if (out.channels() == 1) cv::cvtColor(out, out, cv::COLOR_GRAY2BGR);
  return out;
}

QImage BgrToQImage(const cv::Mat& bgr) {
  cv::Mat src = bgr;
  if (src.depth() == CV_16U) src.convertTo(src, CV_8U, 1.0 / 256.0);
  QImage out(src.cols, src.rows, QImage::Format_RGB32);
  cv::Mat dst(src.rows, src.cols, CV_8UC4, out.bits(), size_t(out.bytesPerLine()));
  if (src.channels() == 1)
    cv::cvtColor(src, dst, cv::COLOR_GRAY2BGRA);
  else if (src.channels() == 4)
    src.copyTo(dst);
  else
    cv::cvtColor(src, dst, cv::COLOR_BGR2BGRA);
  return out;
}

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
    p.drawText(area, Qt::AlignCenter | Qt::TextWordWrap,
               placeholder_.isEmpty() ? tr("not computed") : placeholder_);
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
