#pragma once
// Expression details mode: for the current frame, the neutral frame, the warped frame (the
// ratio times the neutral frame: the frame in the neutral frame's pixel coordinates, as the
// division saw it), the ratio image and the normal map, cropped to the front view, with the
// confidence mask (pixels the registration does not trust, refilled) overlaid on demand.
// "Compute" runs the ratio job (RunRatioSessionJob, as `mirrorcap ratio`) on a worker over the
// keyframe interval holding the frame (keyframe step 1: the frame alone) with progress and
// Cancel, so the frame shown is the one an export with these settings writes. Settings: k,
// kernel and normal strength from the detail option table, the keyframe step.
// Thread-safety: GUI thread; the job runs on a worker (JobRunner).

#include <memory>

#include <string>

#include <QImage>
#include <QString>
#include <QWidget>

#include <opencv2/core/mat.hpp>

class QCheckBox;
class QLabel;
class QProgressBar;
class QPushButton;
class QSpinBox;

namespace mirrorcap::ui {

class ImageTile;
class JobRunner;
class SessionPresenter;

class DetailsPanel : public QWidget {
  Q_OBJECT
 public:
  explicit DetailsPanel(SessionPresenter* presenter, QWidget* parent = nullptr);
  ~DetailsPanel() override;

  bool Compute();  // false (and why in the result line) if it cannot start
  void Cancel();
  bool running() const;
  int computed_frame() const { return computed_frame_; }  // -1: none yet
  QString result_text() const;
  ImageTile* tile(int i) const { return tiles_[i]; }  // 0 neutral, 1 warped, 2 ratio, 3 normal
  void SetConfidenceOverlay(bool on);
  bool confidence_overlay() const;
  // What the last compute produced (null before one finished).
  struct Result {
    int frame = -1, neutral_frame = 0, first_frame = 0, last_frame = 0, keyframes = 0;
    cv::Mat ratio;       // CV_32FC3, full image, as read back from the job's ratio_%05d.exr
    cv::Mat confidence;  // CV_8U, full image (255: trusted)
    cv::Mat mask;        // CV_8U, full image, 255 inside the face mask
    cv::Rect crop;       // full-image px shown in the tiles (the mask's box, grown)
    QImage neutral, warped, ratio_image, normal, ratio_overlay, warped_overlay;
    double mask_fraction = 0, dropped_fraction = 0, refine_rms_px = 0, marker_radius_px = 0;
    std::string kernel;
  };
  const Result* result() const { return result_.get(); }
  // Tests: slow the job down per frame (to cancel one halfway).
  void SetFrameDelayForTesting(int ms) { delay_ms_ = ms; }

 Q_SIGNALS:
  void computeFinished(const QString& error);

 private:
  struct Forms;
  void Finished(const QString& error, bool cancelled);
  void ShowResult();
  void UpdateFrameLabel();

  SessionPresenter* presenter_;
  JobRunner* runner_;
  std::unique_ptr<Forms> forms_;
  std::shared_ptr<Result> result_, pending_;
  ImageTile* tiles_[4] = {};
  QSpinBox* every_ = nullptr;
  QCheckBox* overlay_ = nullptr;
  QPushButton* compute_ = nullptr;
  QPushButton* cancel_ = nullptr;
  QProgressBar* progress_ = nullptr;
  QLabel* frame_label_ = nullptr;
  QLabel* result_label_ = nullptr;
  int computed_frame_ = -1;
  int delay_ms_ = 0;
};

}  // namespace mirrorcap::ui
