#pragma once
// A titled image for the mode pages (expression details, layout crops). GUI thread only.

#include <QImage>
#include <QString>
#include <QWidget>

namespace mirrorcap::ui {

// An image with a title, scaled to fit (aspect kept; no smoothing when enlarged).
class ImageTile : public QWidget {
  Q_OBJECT
 public:
  ImageTile(const QString& title, QWidget* parent = nullptr);
  void SetImage(const QImage& image, const QString& caption);
  // What the tile says while it has no image (default "not computed").
  void SetPlaceholder(const QString& text) { placeholder_ = text; update(); }
  const QImage& image() const { return image_; }
  QSize sizeHint() const override { return {360, 300}; }

 protected:
  void paintEvent(QPaintEvent*) override;

 private:
  QString title_, caption_, placeholder_;
  QImage image_;
};

}  // namespace mirrorcap::ui
