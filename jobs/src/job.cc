#include "mirrorcap/jobs/job.h"

namespace mirrorcap {

const char* JobTerminationName(JobTermination t) {
  switch (t) {
    case JobTermination::kCompleted: return "completed";
    case JobTermination::kCancelled: return "cancelled";
    case JobTermination::kFailed: return "failed";
    case JobTermination::kPartial: return "partial";
  }
  return "unknown";
}

void JobContext::BeginStage(const std::string& name, int total) {
  ProgressListener listener;
  JobProgress p;
  {
    std::lock_guard<std::mutex> lock(mu_);
    progress_.stage = name;
    progress_.stage_index = stages_begun_++;
    progress_.done = 0;
    progress_.total = total;
    progress_.cancel_requested = cancelled();
    p = progress_;
    listener = progress_listener_;
  }
  if (listener) listener(p);
}

bool JobContext::Advance(int done, int total) {
  ProgressListener listener;
  JobProgress p;
  {
    std::lock_guard<std::mutex> lock(mu_);
    progress_.done = done;
    if (total >= 0) progress_.total = total;
    progress_.cancel_requested = cancelled();
    p = progress_;
    listener = progress_listener_;
  }
  if (listener) listener(p);
  return !cancelled();
}

void JobContext::Log(JobLogLevel level, const std::string& line) {
  LogListener listener;
  {
    std::lock_guard<std::mutex> lock(mu_);
    log_.emplace_back(level, line);
    listener = log_listener_;
  }
  if (listener) listener(level, line);
}

JobProgress JobContext::Snapshot() const {
  std::lock_guard<std::mutex> lock(mu_);
  JobProgress p = progress_;
  p.cancel_requested = cancelled();
  return p;
}

std::vector<std::pair<JobLogLevel, std::string>> JobContext::LogLines() const {
  std::lock_guard<std::mutex> lock(mu_);
  return log_;
}

void JobContext::OnProgress(ProgressListener listener) {
  std::lock_guard<std::mutex> lock(mu_);
  progress_listener_ = std::move(listener);
}

void JobContext::OnLog(LogListener listener) {
  std::lock_guard<std::mutex> lock(mu_);
  log_listener_ = std::move(listener);
}

}  // namespace mirrorcap
