#include "mirrorcap/live/capture_pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>

#include <pthread.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/live/pixel_convert.h"

namespace mirrorcap {

namespace {

int64_t ClockNs(clockid_t clock) {
  timespec ts{};
  clock_gettime(clock, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

}  // namespace

const cv::Mat& LiveFrame::Bgr() const {
  std::call_once(once_, [this] {
    if (!ConvertToBgr(data.data(), data.size(), fourcc, size, bytes_per_line, &bgr_, &error_))
      bgr_.release();
  });
  return bgr_;
}

const std::string& LiveFrame::BgrError() const {
  Bgr();
  return error_;
}

const char* CaptureEndName(CaptureEnd end) {
  switch (end) {
    case CaptureEnd::kRunning: return "running";
    case CaptureEnd::kStopRequested: return "stop_requested";
    case CaptureEnd::kInterrupted: return "interrupted";
    case CaptureEnd::kFrameLimit: return "frame_limit";
    case CaptureEnd::kDurationLimit: return "duration_limit";
    case CaptureEnd::kDeviceLost: return "device_lost";
    case CaptureEnd::kStalled: return "stalled";
    case CaptureEnd::kConsumerEnded: return "consumer_ended";
    case CaptureEnd::kError: return "error";
  }
  return "unknown";
}

bool CaptureSummary::IsComplete() const {
  if (end != CaptureEnd::kStopRequested && end != CaptureEnd::kFrameLimit &&
      end != CaptureEnd::kDurationLimit)
    return false;
  if (driver_dropped > 0 || frames_delivered == 0) return false;
  for (const ConsumerStats& c : consumers)
    if (!c.may_drop && c.dropped > 0) return false;
  return true;
}

bool PipelineOptions::Check(std::string* why) const {
  if (max_frames < 0 || max_seconds < 0) {
    *why = "frame and duration limits must not be negative";
    return false;
  }
  if (poll_periods < 1 || stall_timeout_s <= 0) {
    *why = "poll_periods must be >= 1 and stall_timeout_s > 0";
    return false;
  }
  if (warm_up_frames < 0) {
    *why = "warm_up_frames must not be negative";
    return false;
  }
  return true;
}

// ---- ConsumerQueue -------------------------------------------------------------------------

bool ConsumerQueue::WaitStart() {
  std::unique_lock lock(mutex_);
  cv_.wait(lock, [&] { return started_ || ended_; });
  return started_;
}

bool ConsumerQueue::Pop(LiveFramePtr* frame, uint64_t* lost_before) {
  std::unique_lock lock(mutex_);
  cv_.wait(lock, [&] { return !items_.empty() || ended_; });
  if (items_.empty()) return false;
  Item item = std::move(items_.front());
  items_.pop_front();
  bytes_ -= item.frame->data.size();
  *frame = std::move(item.frame);
  *lost_before = item.lost_before;
  return true;
}

void ConsumerQueue::EndCapture(const std::string& why) {
  if (end_capture_) end_capture_(why);
}

void PreviewConsumer::Consume(ConsumerQueue& queue) {
  if (!queue.WaitStart()) return;
  LiveFramePtr frame;
  uint64_t lost = 0;
  while (queue.Pop(&frame, &lost)) {
    const cv::Mat& bgr = frame->Bgr();
    if (bgr.empty()) {
      ++failures_;
      continue;
    }
    ++converted_;
    std::lock_guard lock(mutex_);
    bgr.copyTo(latest_);
    latest_index_ = frame->index;
  }
}

bool PreviewConsumer::Latest(cv::Mat* bgr, int64_t* index) const {
  std::lock_guard lock(mutex_);
  if (latest_.empty()) return false;
  latest_.copyTo(*bgr);
  if (index) *index = latest_index_;
  return true;
}

void CallbackConsumer::Consume(ConsumerQueue& queue) {
  if (!queue.WaitStart()) return;
  LiveFramePtr frame;
  uint64_t lost = 0;
  while (queue.Pop(&frame, &lost)) callback_(frame, lost);
}

// ---- CapturePipeline -----------------------------------------------------------------------

CapturePipeline::CapturePipeline(LiveCamera& camera, const PipelineOptions& options)
    : camera_(camera), options_(options) {
  std::string why;
  Require(options.Check(&why), "capture options", why);
}

CapturePipeline::~CapturePipeline() {
  if (started_ && !joined_) {
    RequestStop();
    Wait();
  }
}

void CapturePipeline::AddConsumer(FrameConsumer* consumer, const ConsumerOptions& options) {
  Require(!started_, "capture pipeline", "consumers must be added before Start()");
  Require(options.max_frames >= 1, "consumer " + options.name, "queue depth must be >= 1 frame");
  auto q = std::make_unique<ConsumerQueue>();
  q->options_ = options;
  q->stats_.name = options.name;
  q->stats_.may_drop = options.may_drop;
  q->end_capture_ = [this](const std::string& why) { EndFromConsumer(why); };
  consumers_.push_back(consumer);
  queues_.push_back(std::move(q));
}

void CapturePipeline::Start() {
  Require(!started_, "capture pipeline", "already started");
  camera_.Start();  // throws InputError: nothing is running yet
  started_ = true;
  for (size_t i = 0; i < consumers_.size(); ++i) {
    threads_.emplace_back([this, i] {
      if (int n = queues_[i]->options_.nice; n > 0)
        setpriority(PRIO_PROCESS, static_cast<id_t>(::syscall(SYS_gettid)), std::min(n, 19));
      try {
        consumers_[i]->Consume(*queues_[i]);
      } catch (const std::exception& e) {
        spdlog::error("consumer {} failed: {}", queues_[i]->options_.name, e.what());
        EndFromConsumer(queues_[i]->options_.name + " failed: " + e.what());
      }
      // A consumer that returns early must not block the capture: mark it ended.
      std::lock_guard lock(queues_[i]->mutex_);
      queues_[i]->ended_ = true;
      queues_[i]->items_.clear();
      queues_[i]->bytes_ = 0;
    });
  }
  capture_thread_ = std::thread([this] { CaptureLoop(); });
}

void CapturePipeline::RequestStop(CaptureEnd why) {
  stop_.store(static_cast<int>(why == CaptureEnd::kInterrupted ? why : CaptureEnd::kStopRequested));
}

void CapturePipeline::EndFromConsumer(const std::string& why) {
  {
    std::lock_guard lock(end_mutex_);
    if (consumer_end_message_.empty()) consumer_end_message_ = why;
  }
  consumer_ended_.store(true);
}

CaptureSummary CapturePipeline::Wait() {
  if (!started_ || joined_) return summary_;
  if (capture_thread_.joinable()) capture_thread_.join();
  for (std::thread& t : threads_) t.join();
  joined_ = true;
  return summary_;
}

CaptureProgress CapturePipeline::GetProgress() const {
  CaptureProgress p;
  {
    std::lock_guard lock(progress_mutex_);
    p.frames_delivered = summary_.frames_delivered;
    p.driver_dropped = summary_.driver_dropped;
    if (recent_ns_.size() > 1)
      p.fps = (recent_ns_.size() - 1) * 1e9 / (recent_ns_.back() - recent_ns_.front());
  }
  for (const auto& q : queues_) {
    std::lock_guard lock(q->mutex_);
    p.consumers.push_back(q->stats_);
    p.queue_frames.push_back(q->items_.size());
  }
  return p;
}

void CapturePipeline::Deliver(const LiveFramePtr& frame) {
  for (auto& q : queues_) {
    {
      std::lock_guard lock(q->mutex_);
      if (q->ended_) continue;
      const ConsumerOptions& o = q->options_;
      auto full = [&] {
        return q->items_.size() >= o.max_frames ||
               (o.max_bytes && q->bytes_ + frame->data.size() > o.max_bytes && !q->items_.empty());
      };
      if (o.may_drop) {
        while (full()) {  // keep the newest: drop the oldest
          q->bytes_ -= q->items_.front().frame->data.size();
          q->items_.pop_front();
          ++q->stats_.dropped;
        }
      } else if (full()) {
        ++q->stats_.dropped;
        ++q->lost_pending_;
        if (q->stats_.dropped == 1 || q->stats_.dropped % 100 == 0)
          spdlog::error("{}: queue full ({} frames, {} MiB): {} frame(s) lost so far", o.name,
                        q->items_.size(), q->bytes_ >> 20, q->stats_.dropped);
        continue;
      }
      q->items_.push_back({frame, q->lost_pending_});
      q->lost_pending_ = 0;
      q->bytes_ += frame->data.size();
      ++q->stats_.delivered;
      q->stats_.max_queue_frames = std::max(q->stats_.max_queue_frames, q->items_.size());
    }
    q->cv_.notify_one();
  }
}

void CapturePipeline::Finish(CaptureEnd end, const std::string& message) {
  camera_.Stop();
  {
    std::lock_guard lock(progress_mutex_);
    summary_.end = end;
    summary_.message = message;
    summary_.consumers.clear();
    for (auto& q : queues_) {
      std::lock_guard qlock(q->mutex_);
      summary_.consumers.push_back(q->stats_);
    }
  }
  for (auto& q : queues_) {
    {
      std::lock_guard lock(q->mutex_);
      q->summary_ = summary_;
      q->ended_ = true;
    }
    q->cv_.notify_all();
  }
}

void CapturePipeline::CaptureLoop() {
  // The capture thread must be scheduled within the buffer pool's slack: ask for real-time
  // priority, else a higher one; both need privileges (CAP_SYS_NICE) and may be refused.
  sched_param sp{};
  sp.sched_priority = 10;
  if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) != 0 &&
      setpriority(PRIO_PROCESS, static_cast<id_t>(::syscall(SYS_gettid)), -10) != 0)
    spdlog::debug("capture thread runs at normal priority (no CAP_SYS_NICE)");
  const StreamConfig& cfg = camera_.Config();
  const double period_s = cfg.fps > 0 ? 1.0 / cfg.fps : 1.0 / 30;
  const int timeout_ms = std::max(50, static_cast<int>(std::lround(options_.poll_periods * period_s * 1000)));
  const int64_t stall_ns = static_cast<int64_t>(options_.stall_timeout_s * 1e9);
  const int64_t limit_ns =
      options_.max_seconds > 0
          ? static_cast<int64_t>((options_.max_seconds - 0.5 * period_s) * 1e9)
          : 0;
  int warm_up_left = options_.warm_up_frames;
  bool lock_pending = options_.lock_exposure;
  int settle_left = 0;  // frames discarded after the lock while it takes effect
  bool have_last = false, started = false;
  uint32_t last_sequence = 0;
  uint32_t dropped_pending = 0;
  int64_t first_ns = 0, last_frame_wall = ClockNs(CLOCK_MONOTONIC);
  StreamInfo info;
  info.camera = camera_.Description();
  info.config = cfg;
  info.lock_requested = options_.lock_exposure;

  auto end_with = [&](CaptureEnd end, const std::string& message) { Finish(end, message); };

  while (true) {
    if (const int stop = stop_.load()) {
      const auto why = static_cast<CaptureEnd>(stop);
      return end_with(why, why == CaptureEnd::kInterrupted ? "interrupted (the process is stopping)"
                                                           : "stop requested");
    }
    if (consumer_ended_.load()) {
      std::lock_guard lock(end_mutex_);
      return end_with(CaptureEnd::kConsumerEnded, consumer_end_message_);
    }
    RawFrame raw;
    std::string why;
    const WaitStatus status = camera_.WaitFrame(timeout_ms, &raw, &why);
    const int64_t now = ClockNs(CLOCK_MONOTONIC);
    if (status == WaitStatus::kTimeout) {
      int stalls;
      {
        std::lock_guard lock(progress_mutex_);
        stalls = ++summary_.stalls;
      }
      if (stalls == 1 || stalls % 10 == 0)
        spdlog::warn("{}: no frame for {} ms", info.camera.id, (now - last_frame_wall) / 1000000);
      if (now - last_frame_wall > stall_ns) {
        char line[128];
        std::snprintf(line, sizeof line, "no frame from the camera for %.1f s",
                      (now - last_frame_wall) / 1e9);
        return end_with(CaptureEnd::kStalled, line);
      }
      continue;
    }
    if (status == WaitStatus::kDeviceLost)
      return end_with(CaptureEnd::kDeviceLost, why.empty() ? "camera disappeared" : why);
    if (status == WaitStatus::kError) return end_with(CaptureEnd::kError, why);
    last_frame_wall = now;

    // Sequence accounting (unsigned arithmetic handles the 32-bit wrap).
    uint32_t gap = 0;
    if (have_last) {
      const uint32_t d = raw.sequence - last_sequence;
      gap = (d >= 1 && d < 0x80000000u) ? d - 1 : 0;
    }
    have_last = true;
    last_sequence = raw.sequence;
    if (raw.corrupt) {
      camera_.Requeue(raw);
      if (started) {
        dropped_pending += gap + 1;
        std::lock_guard lock(progress_mutex_);
        ++summary_.corrupt_frames;
      }
      continue;
    }

    if (!started) {
      // Warm-up, then the lock, then a pipeline's worth of frames for it to take effect.
      if (warm_up_left > 0) {
        --warm_up_left;
        ++summary_.warm_up_frames;
        camera_.Requeue(raw);
        continue;
      }
      if (lock_pending) {
        lock_pending = false;
        camera_.Requeue(raw);
        ++summary_.warm_up_frames;
        info.lock = camera_.LockExposureAndWhiteBalance();
        for (const std::string& p : info.lock.problems) spdlog::warn("exposure lock: {}", p);
        settle_left = cfg.buffer_count + 1;
        continue;
      }
      if (settle_left > 0) {
        --settle_left;
        ++summary_.warm_up_frames;
        camera_.Requeue(raw);
        continue;
      }
    }

    auto frame = std::make_shared<LiveFrame>();
    frame->data.assign(raw.data, raw.data + raw.bytes);
    frame->fourcc = raw.fourcc;
    frame->size = raw.size;
    frame->bytes_per_line = raw.bytes_per_line;
    frame->sequence = raw.sequence;
    frame->timestamp_ns = raw.timestamp_ns;
    frame->driver_timestamp = raw.driver_timestamp;
    camera_.Requeue(raw);  // the driver has its buffer back before anyone looks at the copy

    if (!started) {
      started = true;
      first_ns = frame->timestamp_ns;
      info.start_unix_ns =
          ClockNs(CLOCK_REALTIME) - (ClockNs(CLOCK_MONOTONIC) - frame->timestamp_ns);
      info.exposure_controls = camera_.ExposureControlValues();
      for (auto& q : queues_) {
        {
          std::lock_guard lock(q->mutex_);
          q->info_ = info;
          q->started_ = true;
        }
        q->cv_.notify_all();
      }
      gap = 0;
    }
    if (limit_ns > 0 && frame->timestamp_ns - first_ns > limit_ns) {
      char line[96];
      std::snprintf(line, sizeof line, "%.3f s recorded", options_.max_seconds);
      return end_with(CaptureEnd::kDurationLimit, line);
    }
    frame->dropped_before = gap + dropped_pending;
    dropped_pending = 0;
    {
      std::lock_guard lock(progress_mutex_);
      frame->index = summary_.frames_delivered++;
      summary_.driver_dropped += frame->dropped_before;
      summary_.duration_s = (frame->timestamp_ns - first_ns) / 1e9;
      summary_.measured_fps =
          summary_.duration_s > 0 ? (summary_.frames_delivered - 1) / summary_.duration_s : 0;
      recent_ns_.push_back(frame->timestamp_ns);
      while (recent_ns_.size() > 2 && recent_ns_.back() - recent_ns_.front() > 1000000000)
        recent_ns_.pop_front();
    }
    Deliver(frame);
    if (options_.max_frames > 0 && frame->index + 1 >= options_.max_frames)
      return end_with(CaptureEnd::kFrameLimit, std::to_string(options_.max_frames) + " frames");
  }
}

}  // namespace mirrorcap
