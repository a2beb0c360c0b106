#pragma once
// The job layer: every long piece of work the CLI and the GUI start (calibrate, track,
// retrack, reconstruct, ratio, transfer, process, record) is an options struct with Check()
// plus a run function `XxxJobSummary RunXxxJob(const XxxJobOptions&, JobContext&)`.
//
// A JobContext carries what a front end needs while a job runs: named stages with done/total
// (the stage names are what a person sees in a progress bar), a cancel flag, and log lines.
// The CLI runs a job on its main thread and prints the progress; the GUI runs it on a worker
// thread, polls Snapshot() or listens, and calls Cancel() from its own thread.
// Every summary says why the job ended (JobTermination) with a one-line message, and
// IsUsable(): whether its output can be used (a partial result may be).
// Thread-safety: JobContext is thread-safe (Cancel, Snapshot and the listener registration
// from any thread; the job reports from its own). Listeners run on the job's thread.

#include <atomic>
#include <functional>
#include <mutex>
#include <string>
#include <vector>

namespace mirrorcap {

enum class JobTermination {
  kCompleted,  // did everything asked
  kCancelled,  // stopped on request; the summary says what was kept
  kFailed,     // could not run or finish; `message` says why (nothing was written)
  kPartial,    // ended early on its own (e.g. tracking stopped at a sudden motion); the
               // output covers less than asked and says so
};
// Stable names: completed, cancelled, failed, partial.
const char* JobTerminationName(JobTermination t);

// What every job summary starts with.
struct JobResult {
  JobTermination termination = JobTermination::kCompleted;
  std::string message;  // one line: why it ended, what it left
  bool IsUsable() const {
    return termination == JobTermination::kCompleted || termination == JobTermination::kPartial;
  }
};

enum class JobLogLevel { kInfo, kWarning };

struct JobProgress {
  std::string stage;   // e.g. "tracking", "reconstruct", "ratio"
  int stage_index = 0; // 0-based index of the stage among those begun so far
  int done = 0, total = 0;
  bool cancel_requested = false;
};

class JobContext {
 public:
  using ProgressListener = std::function<void(const JobProgress&)>;
  using LogListener = std::function<void(JobLogLevel, const std::string&)>;

  JobContext() = default;
  JobContext(const JobContext&) = delete;
  JobContext& operator=(const JobContext&) = delete;

  // Job side. A stage of `total` steps (0: unknown) begins; Advance reports `done` of them and
  // returns false once cancellation was requested (the job then stops at the next safe point).
  void BeginStage(const std::string& name, int total);
  bool Advance(int done, int total = -1);  // total -1: keep the stage's total
  void Log(JobLogLevel level, const std::string& line);
  void Info(const std::string& line) { Log(JobLogLevel::kInfo, line); }
  void Warn(const std::string& line) { Log(JobLogLevel::kWarning, line); }

  // Front-end side.
  void Cancel() { cancel_.store(true); }
  bool cancelled() const { return cancel_.load(); }
  JobProgress Snapshot() const;
  std::vector<std::pair<JobLogLevel, std::string>> LogLines() const;
  void OnProgress(ProgressListener listener);  // set before the job starts
  void OnLog(LogListener listener);

  // Adapts a job's inner progress callback (done, total) -> keep going.
  std::function<bool(int, int)> StageCallback() {
    return [this](int done, int total) { return Advance(done, total); };
  }

 private:
  mutable std::mutex mu_;
  std::atomic<bool> cancel_{false};
  JobProgress progress_;
  int stages_begun_ = 0;
  std::vector<std::pair<JobLogLevel, std::string>> log_;
  ProgressListener progress_listener_;
  LogListener log_listener_;
};

}  // namespace mirrorcap
