#pragma once
// A job (jobs/*.h) on a worker thread for a panel of the window: the work runs there with a
// JobContext of its own; the GUI thread polls the context (no Qt object crosses threads) and
// emits progress and, once, finished. Cancel() asks the job to stop at its next safe point.
// Destroying the runner cancels a running job and waits for it. Thread-safety: GUI thread.

#include <functional>
#include <memory>

#include <QObject>
#include <QString>

#include "mirrorcap/jobs/job.h"

class QTimer;

namespace mirrorcap::ui {

class JobRunner : public QObject {
  Q_OBJECT
 public:
  // Runs on the worker: returns "" when the job's output is usable, else one line saying why
  // not (exceptions are caught and become that line). Results go through the closure's
  // captures, read once finished() came.
  using Work = std::function<std::string(JobContext&)>;

  explicit JobRunner(QObject* parent = nullptr);
  ~JobRunner() override;

  bool Start(Work work);  // false if one is running
  bool running() const;
  void Cancel();
  // Tests and the screenshot script: the progress poll period.
  int poll_ms() const { return poll_ms_; }

 Q_SIGNALS:
  void progressed(const QString& stage, int done, int total);
  // `error` empty: usable output; `cancelled`: stopped on request.
  void finished(const QString& error, bool cancelled);

 private:
  struct Run;
  void Poll();
  std::unique_ptr<Run> run_;
  QTimer* timer_;
  int poll_ms_ = 30;
};

}  // namespace mirrorcap::ui
