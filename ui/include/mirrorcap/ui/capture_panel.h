#pragma once
// Capture mode: a live camera (V4L2 or libcamera, the enumeration `mirrorcap devices` uses),
// its format / size / frame rate, a live preview with the view polygons of an optional
// layout.json drawn over it and, optionally, the marker detector's dots and count per view;
// the exposure / gain / white-balance lock; Record and Stop through RunRecordJob (the job
// `mirrorcap record` runs) with elapsed time, frames, fps, drops and free disk space; and a
// banner when the camera goes away during a take (the recorder finalises the file; the
// panel says so and still hands the take on).
//
// The record job opens the camera itself (a V4L2 device streams to one reader), so the panel
// stops its own preview for a take and hands the preview's and the detector's consumers to
// the job (RecordJobOptions::preview_consumers): the view keeps showing the camera, the
// polygons and the detection while the take records, from dropping queues of their own that
// never cost the take a frame. The panel's preview resumes after the take if it ran before.
// Thread-safety: GUI thread. The preview runs on the live pipeline's threads and the take on
// a JobRunner worker; the panel polls both with timers (no Qt object crosses threads).

#include <cstdint>
#include <memory>
#include <vector>

#include <QImage>
#include <QString>
#include <QWidget>

class QCheckBox;
class QComboBox;
class QDoubleSpinBox;
class QElapsedTimer;
class QLabel;
class QLineEdit;
class QPushButton;
class QShowEvent;
class QTimer;

namespace mirrorcap::ui {

class JobRunner;
class CapturePreviewView;

class CapturePanel : public QWidget {
  Q_OBJECT
 public:
  explicit CapturePanel(QWidget* parent = nullptr);
  ~CapturePanel() override;  // stops the preview; a running take is stopped and finalised

  // Enumerates the cameras again (the device box keeps the chosen device when it is still
  // there).
  void RefreshDevices();
  // Opens the chosen device with the form's format, size and rate and starts the preview;
  // false (and the one-line reason in the status line) when it cannot.
  bool StartPreview();
  void StopPreview();
  // Starts a take with the form's values (stopping the panel's preview first; the view then
  // shows the take's frames); false and why when the form is invalid or a take is running. The take ends at the time limit, on Stop, or
  // when the camera goes away.
  bool StartRecording();
  // Ends the take; the file is finalised. An open-ended take ends normally; one with a time
  // limit is interrupted (take.json marks it incomplete), as Ctrl-C in `mirrorcap record`.
  void StopRecording();

  bool previewing() const;  // the panel's own preview pipeline runs (never during a take)
  bool recording() const;
  // What the operator reads, for tests and the window's status bar.
  QString status_text() const;     // the last action's result or error, one line
  QString stream_text() const;     // the negotiated stream and the preview's counters
  QString lock_text() const;       // what the exposure lock held (or could not)
  QString recording_text() const;  // elapsed, frames, fps, drops; then the take's summary
  QString disk_text() const;       // free disk space at the output's folder
  QString banner_text() const;     // empty while no banner is shown
  QString detection_text() const;  // markers found per view, empty when detection is off
  QString layout_text() const;     // the layout.json's views, or why it was not read
  QImage preview_image() const;    // the newest preview frame (RGB32), null before any
  // Preview frames shown since the preview (or the take) started, and the frames of that
  // stream it did not show (it shows the newest; display only, never the take's drops).
  int64_t preview_frames() const;
  int64_t preview_skipped() const;
  // Markers found per layout view in the newest detected frame; empty when none ran.
  std::vector<int> detection_counts() const;
  // Frames the running (or last) take has handed to the writer, from the job's status.
  int64_t recorded_frames() const;

 Q_SIGNALS:
  // A take was finalised and holds frames (also when the camera went away mid-take): the
  // window may open it in the correction workspace.
  void takeRecorded(const QString& take_path);
  // A take ended; `error` is empty when it ended as asked, else the one-line reason.
  void captureEnded(const QString& error);

 protected:
  void showEvent(QShowEvent* event) override;  // enumerates the cameras on first show

 private:
  struct Live;  // capture_panel.cc: camera, pipeline, consumers, the take's shared state
  void BuildUi();
  void DeviceChanged();
  void FormatChanged();
  void SizeChanged();
  void LayoutChanged();
  void RestartPreviewIfRunning();
  // New preview and (when asked) detector consumers in live_, counters reset, for the next
  // stream: the panel's preview pipeline or the record job's.
  void MakeViewers();
  void ShowLockIntent();  // the lock line before a stream reports what it held
  void PollPreview();
  void PollRecording();
  void RecordFinished(const QString& error, bool cancelled);
  void UpdateButtons();
  void SetStatus(const QString& text, bool error);
  void ShowBanner(const QString& text);
  void ProposeNextOutput();
  QString DeviceId() const;

  std::unique_ptr<Live> live_;
  JobRunner* runner_;
  QTimer* preview_timer_;
  QTimer* record_timer_;
  std::unique_ptr<QElapsedTimer> elapsed_;

  QComboBox* device_ = nullptr;
  QPushButton* refresh_ = nullptr;
  QComboBox* format_ = nullptr;
  QComboBox* size_ = nullptr;
  QComboBox* fps_ = nullptr;
  QLineEdit* layout_path_ = nullptr;
  QPushButton* layout_browse_ = nullptr;
  QCheckBox* lock_ = nullptr;
  QCheckBox* detect_ = nullptr;
  QLineEdit* marker_color_ = nullptr;
  QLineEdit* out_ = nullptr;
  QComboBox* codec_ = nullptr;
  QDoubleSpinBox* seconds_ = nullptr;
  QPushButton* preview_ = nullptr;
  QPushButton* record_ = nullptr;
  QPushButton* stop_ = nullptr;
  QLabel* banner_ = nullptr;
  QLabel* status_ = nullptr;
  QLabel* stream_ = nullptr;
  QLabel* lock_report_ = nullptr;
  QLabel* layout_status_ = nullptr;
  QLabel* recording_ = nullptr;
  QLabel* disk_ = nullptr;
  QLabel* detections_ = nullptr;
  CapturePreviewView* view_ = nullptr;
};

}  // namespace mirrorcap::ui
