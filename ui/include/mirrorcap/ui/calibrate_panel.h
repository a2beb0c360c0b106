#pragma once
// Calibration mode: a board take (image folder or video) and its layout through
// RunCalibrateJob — the job and options `mirrorcap calibrate` runs, so rig.json is the CLI's
// for the same frames and options. While it runs: the stage and its progress, and Cancel.
// Then: the camera and per-view RMS, a table of every frame (RMS per view, used / dropped as
// an outlier / no board / excluded, a check box to leave the frame out), the detected corners
// of the selected frame drawn per view, the residual plot, and the rig drawn in 3D
// (rig_sketch.h). Unchecking frames and running again is `--exclude-frames`.
// Not tied to a session: it is the step before one. Thread-safety: GUI thread; the job runs on
// a worker (JobRunner).

#include <memory>

#include <QList>
#include <QString>
#include <QWidget>

class QCheckBox;
class QLabel;
class QLineEdit;
class QProgressBar;
class QPushButton;
class QTableWidget;

namespace mirrorcap::ui {

class ImageTile;
class JobRunner;
class RigSketch;

class CalibratePanel : public QWidget {
  Q_OBJECT
 public:
  explicit CalibratePanel(QWidget* parent = nullptr);
  ~CalibratePanel() override;

  // Fills the form (the window's "calibrate from this take", tests). Empty `layout`:
  // intrinsics only (the whole image is one view), as the CLI without --layout.
  void SetInput(const QString& board_take, const QString& layout, const QString& target,
                const QString& rig_out);
  // Runs the calibration with the form's values, leaving out the frames unchecked in the
  // table; false (and why, in the result line) if the form is invalid or a run is going on.
  bool Calibrate();
  void Cancel();
  bool running() const;
  QString result_text() const;
  // The `mirrorcap calibrate` line that writes the same rig.json.
  QString Command() const;
  // The rig.json the last successful run wrote; empty before one.
  QString written_rig() const;

  // The frame table (valid after a run): leave a frame out of the next run, or take it back.
  bool SetFrameExcluded(int frame, bool excluded);
  QList<int> excluded_frames() const;
  int frame_rows() const;
  // Shows frame `frame` with its detected corners (after a run); false if it has no row.
  bool ShowFrame(int frame);
  int shown_frame() const { return shown_frame_; }
  const ImageTile* corners_tile() const { return corners_; }
  const ImageTile* residual_tile() const { return residuals_; }
  RigSketch* rig_sketch() const { return sketch_; }

 Q_SIGNALS:
  // A run ended: `error` empty when rig.json was written.
  void calibrationFinished(const QString& error);

 private:
  struct Run;  // calibrate_panel.cc: the last run's summary and its frames
  void Finished(const QString& error, bool cancelled);
  void FillTable();
  void InputChanged();
  QString Browse(QLineEdit* edit, const QString& title, bool save, bool folder_or_file);

  JobRunner* runner_;
  std::shared_ptr<Run> run_;      // the last finished run (null before one)
  std::shared_ptr<Run> pending_;  // the running one
  QLineEdit* input_ = nullptr;
  QLineEdit* layout_ = nullptr;
  QLineEdit* target_ = nullptr;
  QLineEdit* intrinsics_ = nullptr;
  QCheckBox* fix_intrinsics_ = nullptr;
  QCheckBox* fix_distortion_ = nullptr;
  QCheckBox* fix_k3_ = nullptr;
  QLineEdit* out_ = nullptr;
  QPushButton* calibrate_ = nullptr;
  QPushButton* cancel_ = nullptr;
  QProgressBar* progress_ = nullptr;
  QLabel* result_ = nullptr;
  QTableWidget* frames_ = nullptr;
  ImageTile* corners_ = nullptr;
  ImageTile* residuals_ = nullptr;
  RigSketch* sketch_ = nullptr;
  int shown_frame_ = -1;
  bool filling_ = false;  // the table is being refilled: its item changes are not the operator's
};

}  // namespace mirrorcap::ui
