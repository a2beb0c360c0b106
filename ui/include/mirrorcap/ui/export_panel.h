#pragma once
// Export mode: the open session's 3D trajectories (CSV, C3D, TRC; smoothing, gap filling,
// camera or head-fixed frame) through RunReconstructJob, and its ratio image / normal map
// sequences through RunRatioSessionJob: the jobs and options `mirrorcap reconstruct` and
// `mirrorcap ratio` run, so the files are the CLI's byte for byte. The detail settings come
// from their option table (details_settings.h) and take `name=value` lines as `--set` does.
// A finished export says where it wrote and how many frames, and the equivalent command.
// Thread-safety: GUI thread; the jobs run on a worker (JobRunner).

#include <memory>

#include <QString>
#include <QWidget>

class QCheckBox;
class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QLineEdit;
class QPlainTextEdit;
class QProgressBar;
class QPushButton;
class QSpinBox;

namespace mirrorcap::ui {

class JobRunner;
class SessionPresenter;

class ExportPanel : public QWidget {
  Q_OBJECT
 public:
  explicit ExportPanel(SessionPresenter* presenter, QWidget* parent = nullptr);
  ~ExportPanel() override;

  // Start the exports with the form's values; false (and the reason in the result line) when
  // the form is invalid, nothing is open, or an export is running.
  bool ExportTrajectories();
  bool ExportSequences();
  void Cancel();
  bool running() const;
  QString result_text() const;
  // The command line of `mirrorcap` that writes the same files (the result shows it).
  QString TrajectoriesCommand() const;
  QString SequencesCommand() const;

 Q_SIGNALS:
  // An export ended: `error` empty when it wrote its files.
  void exportFinished(const QString& error);

 private:
  struct Forms;  // export_panel.cc: the detail settings' option form
  void SessionOpened();
  void FormatChanged();
  void Finished(const QString& error, bool cancelled);
  void SetRunning(bool running, const QString& what);
  QString WhyNotReady() const;      // empty when an export may start
  bool Refuse(const QString& why);  // says why in the panel and the signal; false
  QWidget* BuildTrajectories();
  QWidget* BuildSequences();

  SessionPresenter* presenter_;
  JobRunner* runner_;
  std::unique_ptr<Forms> forms_;
  QLineEdit* traj_out_ = nullptr;
  QComboBox* format_ = nullptr;
  QComboBox* frame_ = nullptr;
  QLineEdit* head_markers_ = nullptr;
  QDoubleSpinBox* smooth_hz_ = nullptr;
  QSpinBox* fill_gaps_ = nullptr;
  QPushButton* export_traj_ = nullptr;
  QLineEdit* seq_out_ = nullptr;
  QSpinBox* every_ = nullptr;
  QSpinBox* neutral_ = nullptr;
  QCheckBox* normals_ = nullptr;
  QCheckBox* previews_ = nullptr;
  QCheckBox* confidence_ = nullptr;
  QCheckBox* plain_ = nullptr;
  QCheckBox* interpolated_ = nullptr;
  QPlainTextEdit* settings_ = nullptr;
  QPushButton* export_seq_ = nullptr;
  QProgressBar* progress_ = nullptr;
  QPushButton* cancel_ = nullptr;
  QLabel* result_ = nullptr;
  QString default_traj_, default_seq_;  // the defaults last filled in (replaced on a new session)
  QString pending_;  // what the running export will say when it succeeds
};

}  // namespace mirrorcap::ui
