#pragma once
// The capture pipeline shared by every camera backend and every front end.
//
// One capture thread waits on the camera (poll with a timeout of a few frame periods),
// copies each filled buffer into a LiveFrame, requeues the driver buffer at once (so a slow
// consumer never starves the driver) and pushes the frame to one bounded queue per consumer.
// It does nothing else: no decoding, no file I/O. Drops are counted from the gaps in the
// driver's sequence numbers, never guessed from arrival times.
//
// Consumers (preview, recording, live marker detection) plug in through FrameConsumer and run
// on their own threads. A consumer that may drop (preview) keeps only the newest frames and
// counts what it skipped; one that may not (recording) gets a deep queue, and if that overflows
// anyway every lost frame is counted and reported to it.
//
// Thread-safety: CapturePipeline: AddConsumer/Start/Wait from one controlling thread;
// RequestStop and GetProgress are thread-safe (RequestStop is also async-signal-safe).
// LiveFrame is immutable and thread-safe (Bgr() decodes once, whoever asks first).
// ConsumerQueue is used by its consumer's thread only.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "mirrorcap/live/live_camera.h"

namespace mirrorcap {

class LiveFrame {
 public:
  std::vector<uint8_t> data;  // the camera buffer exactly as received (JPEG for MJPEG)
  uint32_t fourcc = 0;
  cv::Size size;
  int bytes_per_line = 0;
  uint32_t sequence = 0;         // driver sequence number
  int64_t timestamp_ns = 0;      // driver timestamp, CLOCK_MONOTONIC ns
  bool driver_timestamp = true;  // false: arrival time (the driver gave none)
  int64_t index = 0;             // 0-based index among the frames delivered in this capture
  uint32_t dropped_before = 0;   // frames the camera lost just before this one

  // The frame as BGR (CV_8UC3), converted on first use; empty when the buffer is corrupt,
  // then BgrError() says why.
  const cv::Mat& Bgr() const;
  const std::string& BgrError() const;

 private:
  mutable std::once_flag once_;
  mutable cv::Mat bgr_;
  mutable std::string error_;
};
using LiveFramePtr = std::shared_ptr<const LiveFrame>;

enum class CaptureEnd {
  kRunning,         // not ended yet
  kStopRequested,   // RequestStop(): the operator ended the take
  kInterrupted,     // RequestStop(kInterrupted): the process is being stopped (a signal)
  kFrameLimit,      // PipelineOptions::max_frames reached
  kDurationLimit,   // PipelineOptions::max_seconds reached
  kDeviceLost,      // the camera disappeared (unplugged, ENODEV)
  kStalled,         // no frame for stall_timeout_s
  kConsumerEnded,   // a consumer ended the capture (recording failed, disk nearly full)
  kError,           // the camera reported an error
};
const char* CaptureEndName(CaptureEnd end);  // "stop_requested", "device_lost", ...

struct StreamInfo {
  CameraDescription camera;
  StreamConfig config;
  int64_t start_unix_ns = 0;  // wall-clock time of the first delivered frame's capture, ns
  bool lock_requested = false;
  LockReport lock;            // when lock_requested
  std::vector<std::pair<std::string, double>> exposure_controls;  // values at the start
};

struct ConsumerStats {
  std::string name;
  bool may_drop = true;
  int64_t delivered = 0;
  int64_t dropped = 0;          // frames this consumer did not get (queue full)
  size_t max_queue_frames = 0;  // deepest the queue got
};

struct CaptureSummary {
  CaptureEnd end = CaptureEnd::kRunning;
  std::string message;          // why it ended, one line
  int64_t frames_delivered = 0;
  int64_t driver_dropped = 0;   // sequence gaps plus corrupt buffers, during delivery
  int64_t corrupt_frames = 0;
  int64_t warm_up_frames = 0;   // captured before delivery began (not delivered)
  int stalls = 0;               // waits that timed out
  double duration_s = 0;        // first to last delivered frame, driver clock
  double measured_fps = 0;
  std::vector<ConsumerStats> consumers;
  // Ended the way it was asked to (limit or stop request), with no frame lost by the camera
  // or by a consumer that may not drop (dropped preview frames do not count).
  bool IsComplete() const;
};

struct ConsumerOptions {
  std::string name = "consumer";
  bool may_drop = true;     // true: keep the newest frames and count the skipped ones
  size_t max_frames = 2;    // queue depth, frames
  size_t max_bytes = 0;     // queue depth, bytes of frame data; 0: no byte limit
  int nice = 0;             // added niceness of the consumer's thread (0..19); preview: 5
};

// What a consumer's thread sees.
class ConsumerQueue {
 public:
  // Blocks until the stream has started (after warm-up and lock). False if the capture ended
  // before any frame was delivered; the summary then says why.
  bool WaitStart();
  const StreamInfo& Info() const { return info_; }
  // Blocks for the next frame. `lost_before`: frames this consumer lost to queue overflow
  // just before it. False once the capture has ended and the queue is drained.
  bool Pop(LiveFramePtr* frame, uint64_t* lost_before);
  // Valid after Pop() returned false.
  const CaptureSummary& Summary() const { return summary_; }
  // Ends the whole capture (thread-safe); the message becomes the summary's.
  void EndCapture(const std::string& why);

 private:
  friend class CapturePipeline;
  struct Item {
    LiveFramePtr frame;
    uint64_t lost_before = 0;
  };
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Item> items_;
  size_t bytes_ = 0;
  uint64_t lost_pending_ = 0;
  bool started_ = false, ended_ = false;
  StreamInfo info_;
  CaptureSummary summary_;
  ConsumerOptions options_;
  ConsumerStats stats_;
  std::function<void(const std::string&)> end_capture_;
};

class FrameConsumer {
 public:
  virtual ~FrameConsumer() = default;
  // Runs on the consumer's own thread: WaitStart(), then Pop() until it returns false.
  virtual void Consume(ConsumerQueue& queue) = 0;
};

// Preview: keeps the newest frame as BGR for a viewer to pick up. Thread-safe.
class PreviewConsumer : public FrameConsumer {
 public:
  void Consume(ConsumerQueue& queue) override;
  // Copies the newest frame; false while there is none.
  bool Latest(cv::Mat* bgr, int64_t* index) const;
  int64_t Converted() const { return converted_; }
  int64_t ConvertFailures() const { return failures_; }

 private:
  mutable std::mutex mutex_;
  cv::Mat latest_;
  int64_t latest_index_ = -1;
  std::atomic<int64_t> converted_{0}, failures_{0};
};

// Calls a function for every frame (live marker detection, tests). Thread-bound to its
// consumer thread.
class CallbackConsumer : public FrameConsumer {
 public:
  using Callback = std::function<void(const LiveFramePtr& frame, uint64_t lost_before)>;
  explicit CallbackConsumer(Callback callback) : callback_(std::move(callback)) {}
  void Consume(ConsumerQueue& queue) override;

 private:
  Callback callback_;
};

struct PipelineOptions {
  int64_t max_frames = 0;        // frames to deliver; 0: no limit
  double max_seconds = 0;        // s of stream (driver clock) to deliver; 0: no limit
  int poll_periods = 4;          // wait timeout, frame periods (at least 50 ms)
  double stall_timeout_s = 3.0;  // s without any frame before the capture ends as stalled
  int warm_up_frames = 0;        // frames captured and discarded before delivery begins
  bool lock_exposure = false;    // lock exposure, gain and white balance after warm-up
  bool Check(std::string* why) const;
};

struct CaptureProgress {
  int64_t frames_delivered = 0;
  int64_t driver_dropped = 0;
  double fps = 0;                     // over the last second of driver timestamps
  std::vector<ConsumerStats> consumers;
  std::vector<size_t> queue_frames;   // current queue depth per consumer
};

class CapturePipeline {
 public:
  // `camera` must be configured and must outlive the pipeline.
  CapturePipeline(LiveCamera& camera, const PipelineOptions& options);
  ~CapturePipeline();  // stops and joins
  CapturePipeline(const CapturePipeline&) = delete;
  CapturePipeline& operator=(const CapturePipeline&) = delete;

  // Before Start(). `consumer` must outlive the pipeline.
  void AddConsumer(FrameConsumer* consumer, const ConsumerOptions& options);
  // Starts the camera and the threads. Throws InputError when the camera cannot start.
  void Start();
  // Ends the capture after the current frame. `why` is kStopRequested (an ordinary end) or
  // kInterrupted (the process is stopping: the take is marked incomplete).
  void RequestStop(CaptureEnd why = CaptureEnd::kStopRequested);
  // Joins every thread (consumers drain their queues first) and returns the summary.
  CaptureSummary Wait();
  CaptureSummary Run() {
    Start();
    return Wait();
  }
  CaptureProgress GetProgress() const;

 private:
  void CaptureLoop();
  void Deliver(const LiveFramePtr& frame);
  void Finish(CaptureEnd end, const std::string& message);
  void EndFromConsumer(const std::string& why);

  LiveCamera& camera_;
  PipelineOptions options_;
  std::vector<FrameConsumer*> consumers_;
  std::vector<std::unique_ptr<ConsumerQueue>> queues_;
  std::vector<std::thread> threads_;
  std::thread capture_thread_;
  bool started_ = false, joined_ = false;
  std::atomic<int> stop_{0};  // a CaptureEnd, 0 while running (lock-free: signal-safe)
  std::mutex end_mutex_;  // guards consumer_end_message_
  std::string consumer_end_message_;
  std::atomic<bool> consumer_ended_{false};

  mutable std::mutex progress_mutex_;  // guards summary_ and the fps window
  CaptureSummary summary_;
  std::deque<int64_t> recent_ns_;
};

}  // namespace mirrorcap
