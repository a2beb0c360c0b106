#pragma once
// Small text and image helpers shared by the mode panels (private to ui/). GUI thread.

#include <string>

#include <QImage>
#include <QString>

namespace cv {
class Mat;
}

namespace mirrorcap::ui {

inline QString Q(const std::string& s) { return QString::fromStdString(s); }
inline std::string S(const QString& s) { return s.toStdString(); }

// One shell word (single-quoted when it holds anything but safe characters), for the
// "same as `mirrorcap ...`" lines the panels show.
inline QString ShellWord(const QString& s) {
  static const QString safe = QStringLiteral(
      "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-./=:,+@%");
  bool plain = !s.isEmpty();
  for (QChar c : s) plain = plain && safe.contains(c);
  if (plain) return s;
  QString q = s;
  q.replace('\'', QStringLiteral("'\\''"));
  return '\'' + q + '\'';
}

// "1 frame", "3 frames": English plurals without a translator (tr's %n needs one).
inline QString Count(long long n, const QString& one, const QString& many) {
  return QString::number(n) + ' ' + (n == 1 ? one : many);
}

// A frame as 8-bit BGR for drawing on (16-bit scaled down, grey made BGR); 8-bit BGR is
// returned as it is, not copied.
cv::Mat ToBgr8(const cv::Mat& frame);

// A copy of an 8-bit BGR or grey image (16-bit is scaled down) as a QImage.
QImage BgrToQImage(const cv::Mat& bgr);

}  // namespace mirrorcap::ui
