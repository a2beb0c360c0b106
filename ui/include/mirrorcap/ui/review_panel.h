#pragma once
// 3D review mode: the open session reconstructed (RunReconstructReviewJob: the reconstruction
// `mirrorcap reconstruct` exports, nothing written) in the camera or a head-fixed frame; the
// current frame's markers in 3D with trails (marker_cloud_view.h); for the selected marker its
// x, y, z (mm) and reprojection RMS (px) over the take (Qt Charts), missing stretches shaded,
// the current frame marked. A click on a point selects that marker, a click on a plot goes to
// that frame; either asks the window to jump the correction workspace there (jumpRequested).
// The result goes stale when the tracks change (said in the panel); entering the mode again
// or Reconstruct brings it up to date. Thread-safety: GUI thread; the job runs on a worker.

#include <memory>

#include <QString>
#include <QWidget>

class QCheckBox;
class QChartView;
class QComboBox;
class QLabel;
class QLineEdit;
class QProgressBar;
class QPushButton;
class QSpinBox;

namespace mirrorcap::ui {

class JobRunner;
class MarkerCloudView;
class SessionPresenter;

class ReviewPanel : public QWidget {
  Q_OBJECT
 public:
  explicit ReviewPanel(SessionPresenter* presenter, QWidget* parent = nullptr);
  ~ReviewPanel() override;

  // Reconstructs the session as it is now (flushed first); false (and why in the result line)
  // when nothing is open, a re-track or a reconstruction runs, or the form is invalid.
  bool Reconstruct();
  // The window calls this on entering the mode: reconstructs when there is no result yet or
  // the tracks changed since.
  void Entered();
  bool running() const;
  bool stale() const { return stale_; }
  bool has_result() const;
  QString result_text() const;
  MarkerCloudView* cloud() const { return cloud_; }
  // The plots: 0 x, 1 y, 2 z (mm), 3 reprojection RMS (px), of plotted_marker().
  QChartView* plot(int i) const { return plots_[i]; }
  QString plotted_marker() const { return plotted_; }
  int plotted_stretches() const { return stretches_; }  // continuous measured runs
  int plotted_gaps() const { return gaps_; }            // missing stretches shaded

 Q_SIGNALS:
  // Go to the correction workspace at `frame` with `marker` selected ("" keeps the selection).
  void jumpRequested(int frame, const QString& marker);
  void reconstructed(const QString& error);  // a run ended; empty: a result is shown

 private:
  struct Result;  // review_panel.cc
  void Finished(const QString& error, bool cancelled);
  void PlotMarker(const QString& marker);
  void MoveCursor();
  void SessionOpened();

  SessionPresenter* presenter_;
  JobRunner* runner_;
  std::shared_ptr<Result> result_, pending_;
  MarkerCloudView* cloud_ = nullptr;
  QChartView* plots_[4] = {};
  QComboBox* frame_ = nullptr;
  QLineEdit* head_markers_ = nullptr;
  QSpinBox* trail_ = nullptr;
  QCheckBox* labels_ = nullptr;
  QPushButton* reconstruct_ = nullptr;
  QProgressBar* progress_ = nullptr;
  QLabel* status_ = nullptr;
  QString plotted_;
  int stretches_ = 0, gaps_ = 0;
  bool stale_ = true;
};

}  // namespace mirrorcap::ui
