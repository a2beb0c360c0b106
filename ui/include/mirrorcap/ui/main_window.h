#pragma once
// The operator application's main window: a start page (open a session, recent sessions, the
// bundled example) and, once a session is open, its modes: the correction workspace (three
// view panes, the marker table, the timeline, the history, the re-track progress), the 3D
// review (review_panel.h), expression details (details_panel.h), the layout editor
// (layout_panel.h) and export (export_panel.h), switched from the mode bar or Ctrl+1..4, 7.
// Calibration (calibrate_panel.h, Ctrl+5) and capture (capture_panel.h, Ctrl+6; built with the
// live module) come before a session and need none: a recorded take opens in the new-session
// dialog, a calibrated rig is offered there. Every action comes from the shortcut table
// (shortcuts.h); the presenter (presenter.h) does the work. Thread-safety: GUI thread only.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <QMainWindow>

class QAction;
class QLabel;
class QListView;
class QListWidget;
class QProgressBar;
class QProgressDialog;
class QPushButton;
class QStackedWidget;
class QTableView;
class QToolBar;

namespace mirrorcap::ui {

class CalibratePanel;
class CapturePanel;
class DetailsPanel;
class ExportPanel;
class HelpOverlay;
class LayoutPanel;
class ReviewPanel;
class NewSessionDialog;
class HistoryModel;
class MarkerTableModel;
class SessionPresenter;
class TimelineWidget;
class ViewPane;

// The dark Fusion theme the application uses (image panes are dark in any case).
void ApplyTheme();

class MainWindow : public QMainWindow {
  Q_OBJECT
 public:
  explicit MainWindow(QWidget* parent = nullptr);
  ~MainWindow() override;

  // Opens a session folder; a dialog names the problem when it cannot (`quiet`: only the
  // status bar, for tests and scripts). Returns whether it opened.
  bool OpenSession(const QString& dir, bool quiet = false);
  // A session folder opens; a take (video file or image folder) without one opens the new-
  // session dialog (returned; null otherwise), which runs the track job and opens the result.
  // False when the path is neither.
  bool OpenPath(const QString& path, bool quiet = false);
  NewSessionDialog* StartNewSession(const QString& take);
  // Runs the track job (jobs/track_job.h) on a worker thread with a progress dialog and
  // Cancel; opens the session when it succeeds. False if one is already running.
  bool StartTrackJob(const QString& input, const QString& layout, const QString& rig,
                     const QString& session, const QString& what);
  bool TrackJobRunning() const { return track_ != nullptr; }
  QProgressDialog* track_progress() const;
  void CancelTrackJob();

  // The modes. The session's (the correction workspace is the one a session opens in; without
  // a session it is the start page) and the two before a session (calibrate, capture), which
  // need none. Outside the workspace its correction, selection and re-track actions are
  // disabled; frame navigation stays. False for a session mode when no session is open, and
  // for capture without the live module.
  enum class Mode { kCorrect, kDetails, kLayout, kExport, kCalibrate, kCapture, kReview };
  bool SetMode(Mode mode);
  Mode mode() const { return mode_; }
  CalibratePanel* calibrate_panel() const { return calibrate_; }
  ReviewPanel* review_panel() const { return review_; }
  CapturePanel* capture_panel() const { return capture_; }  // null without the live module
  ExportPanel* export_panel() const { return export_; }
  DetailsPanel* details_panel() const { return details_; }
  LayoutPanel* layout_panel() const { return layout_; }

  SessionPresenter* presenter() const { return presenter_; }
  QAction* action(const std::string& id) const;  // from the shortcut table; null if unknown
  const std::vector<ViewPane*>& panes() const { return panes_; }
  QTableView* marker_table() const { return table_; }
  MarkerTableModel* marker_model() const { return marker_model_; }
  QListView* history_view() const { return history_; }
  TimelineWidget* timeline() const { return timeline_; }
  QProgressBar* job_progress() const { return progress_; }
  HelpOverlay* help_overlay() const { return help_; }
  QWidget* start_page() const { return start_page_; }
  void SetUnmirrored(bool unmirrored);

  // The dialog-driven corrections, with their answers (the dialogs call these).
  bool RelabelSelected(const QString& to);
  bool MergeIntoSelected(const QString& absorbed, bool active_view_only);
  bool SwapSelected(const QString& other, int from, int to);
  bool Fill(bool spline, int max_gap, bool selected_only);

 Q_SIGNALS:
  // A track job ended: `error` empty when the session was written (and opened).
  void trackJobFinished(const QString& error);

 protected:
  void resizeEvent(QResizeEvent*) override;
  void closeEvent(QCloseEvent*) override;

 private:
  void BuildWorkspace();
  void BuildStartPage();
  void BuildActions();
  void Trigger(const std::string& id);
  void Nudge(double dx, double dy);
  void UpdateTitle();
  void UpdateModeActions();  // session modes need a session, capture the live module
  void UpdateStatus();
  void SyncTableSelection();
  void AddRecent(const QString& dir);
  void RefreshRecent();
  void OpenDialog();
  void OpenExample();
  void OnTrackJobDone();
  void RelabelDialog();
  void MergeDialog();
  void SwapDialog();
  void FillDialog();
  QStringList OtherMarkers() const;

  SessionPresenter* presenter_;
  QStackedWidget* stack_ = nullptr;
  QWidget* start_page_ = nullptr;
  QWidget* workspace_ = nullptr;
  QListWidget* recent_ = nullptr;
  std::vector<ViewPane*> panes_;
  QWidget* pane_row_ = nullptr;
  QTableView* table_ = nullptr;
  MarkerTableModel* marker_model_ = nullptr;
  QListView* history_ = nullptr;
  HistoryModel* history_model_ = nullptr;
  TimelineWidget* timeline_ = nullptr;
  QProgressBar* progress_ = nullptr;
  QPushButton* cancel_ = nullptr;
  QLabel* job_label_ = nullptr;
  QLabel* status_ = nullptr;
  HelpOverlay* help_ = nullptr;
  std::map<std::string, QAction*> actions_;
  std::map<std::string, std::string> action_group_;  // action id -> shortcut table group
  ExportPanel* export_ = nullptr;
  DetailsPanel* details_ = nullptr;
  LayoutPanel* layout_ = nullptr;
  CalibratePanel* calibrate_ = nullptr;
  ReviewPanel* review_ = nullptr;
  CapturePanel* capture_ = nullptr;
  QString last_rig_;  // the rig.json the calibration mode last wrote (offered for new sessions)
  QToolBar* mode_bar_ = nullptr;
  Mode mode_ = Mode::kCorrect;
  bool unmirrored_ = false;
  struct TrackRun;  // main_window.cc: the worker, its context, the progress dialog
  std::unique_ptr<TrackRun> track_;
};

}  // namespace mirrorcap::ui
