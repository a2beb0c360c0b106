#include "mirrorcap/ui/job_runner.h"

#include <atomic>
#include <exception>
#include <string>
#include <thread>

#include <QTimer>

namespace mirrorcap::ui {

struct JobRunner::Run {
  JobContext context;
  std::thread worker;
  std::atomic<bool> done{false};
  std::string error;  // written by the worker before `done`
};

JobRunner::JobRunner(QObject* parent) : QObject(parent), timer_(new QTimer(this)) {
  connect(timer_, &QTimer::timeout, this, &JobRunner::Poll);
}

JobRunner::~JobRunner() {
  if (run_) {
    run_->context.Cancel();
    run_->worker.join();
  }
}

bool JobRunner::Start(Work work) {
  if (run_) return false;
  run_ = std::make_unique<Run>();
  Run* run = run_.get();
  run->worker = std::thread([run, work = std::move(work)] {
    try {
      run->error = work(run->context);
    } catch (const std::exception& e) {
      run->error = e.what();
    }
    run->done.store(true);
  });
  timer_->start(poll_ms_);
  return true;
}

bool JobRunner::running() const { return run_ != nullptr; }

void JobRunner::Cancel() {
  if (run_) run_->context.Cancel();
}

void JobRunner::Poll() {
  if (!run_) return;
  const JobProgress p = run_->context.Snapshot();
  Q_EMIT progressed(QString::fromStdString(p.stage), p.done, p.total);
  if (!run_->done.load()) return;
  timer_->stop();
  std::unique_ptr<Run> run = std::move(run_);
  run->worker.join();
  Q_EMIT finished(QString::fromStdString(run->error), run->context.cancelled());
}

}  // namespace mirrorcap::ui
