#pragma once
// Recording a take from a live camera (`mirrorcap record`; docs/live_capture.md). Built only
// with the live module (MIRRORCAP_BUILD_LIVE).

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "mirrorcap/jobs/job.h"
#include "mirrorcap/live/capture_pipeline.h"
#include "mirrorcap/live/live_camera.h"
#include "mirrorcap/live/recorder.h"

namespace mirrorcap {

// A consumer that watches the take while it records: the GUI's live preview, live marker
// detection. It is added to the take's pipeline after the recorder, with a queue of its own
// that drops (keeps the newest frames): however slow it is, it never makes the recorder lose
// a frame, and what it skipped is counted apart, in its own ConsumerStats (`dropped`). An
// exception from it ends only that consumer (the job logs it), never the take; it must not
// call ConsumerQueue::EndCapture. The job holds it (shared) until the capture is joined.
struct RecordPreviewConsumer {
  std::shared_ptr<FrameConsumer> consumer;
  ConsumerOptions queue{.name = "preview", .may_drop = true, .max_frames = 2, .nice = 5};
};

struct RecordJobOptions {
  std::string device;             // V4L2 device path or libcamera camera id
  StreamRequest request;          // format, size, fps, buffers (0: the camera's)
  RecorderOptions recorder;       // output, codec, queue
  std::vector<std::pair<std::string, double>> controls;  // set before recording
  int64_t max_frames = 0;         // stop after N frames; 0: no limit
  double max_seconds = 0;         // stop after S seconds; 0: no limit
  bool lock_exposure = false;     // lock exposure, gain and white balance first
  int warm_up_frames = -1;        // frames discarded first; -1: 10 with lock_exposure, else 0
  // Watchers beside the recorder (the CLI has none). Each must be set and its queue must
  // drop (may_drop); names other than "recording".
  std::vector<RecordPreviewConsumer> preview_consumers;
  bool Check(std::string* why) const;
};

struct RecordJobSummary : JobResult {
  StreamConfig stream;            // what the camera was configured to
  CaptureSummary capture;
  TakeSummary take;
};

// Stages: "open", "recording" (done = frames delivered; total = max_frames or 0).
// JobContext::Cancel ends the take: a normal stop for an open-ended take, an interruption for
// one with a limit. Completed: the take ended as asked (limit or stop) and every frame is in
// the file; partial: it ended as asked but frames are missing; failed: the camera went away,
// the disk filled, ... (the file is still finalised). `on_status` (optional) is called about
// twice a second with the pipeline's counters. In CaptureProgress and CaptureSummary the
// recorder's queue is consumers[0] (queue_frames[0]); the preview consumers follow in order.
RecordJobSummary RunRecordJob(const RecordJobOptions& options, JobContext& context,
                              const std::function<void(const CaptureProgress&)>& on_status = {});

}  // namespace mirrorcap
