#include "mirrorcap/jobs/record_job.h"

#include <chrono>
#include <cstdio>
#include <mutex>
#include <thread>

#include "mirrorcap/common/errors.h"

namespace mirrorcap {

bool RecordJobOptions::Check(std::string* why) const {
  if (device.empty()) return FailCheck(why, "--device: empty");
  if (max_frames < 0) return FailCheck(why, "--frames: negative");
  if (!(max_seconds >= 0)) return FailCheck(why, "--seconds: negative");
  if (max_frames > 0 && max_seconds > 0) return FailCheck(why, "--frames and --seconds: give one");
  std::string w;
  if (!request.Check(&w)) return FailCheck(why, w);
  if (!recorder.Check(&w)) return FailCheck(why, w);
  for (const RecordPreviewConsumer& p : preview_consumers) {
    if (!p.consumer) return FailCheck(why, "preview consumer " + p.queue.name + ": not set");
    if (!p.queue.may_drop)
      return FailCheck(why, "preview consumer " + p.queue.name +
                                ": its queue must drop (may_drop), or it could cost the take frames");
    if (p.queue.max_frames < 1)
      return FailCheck(why, "preview consumer " + p.queue.name + ": queue depth must be >= 1 frame");
    if (p.queue.name == "recording")
      return FailCheck(why, "preview consumer: the name \"recording\" is the recorder's");
  }
  return true;
}

namespace {

// Runs a preview consumer so that its failure stays its own: the pipeline ends the capture
// when a consumer throws, and a preview must never end a take.
class PreviewGuard : public FrameConsumer {
 public:
  PreviewGuard(std::shared_ptr<FrameConsumer> consumer, std::string name)
      : consumer_(std::move(consumer)), name_(std::move(name)) {}
  void Consume(ConsumerQueue& queue) override {
    try {
      consumer_->Consume(queue);
    } catch (const std::exception& e) {
      std::lock_guard lock(mutex_);
      error_ = e.what();
    }  // returning marks the queue ended: the pipeline skips it from then on
  }
  std::string Error() const {
    std::lock_guard lock(mutex_);
    return error_;
  }
  const std::string& name() const { return name_; }

 private:
  std::shared_ptr<FrameConsumer> consumer_;
  std::string name_;
  mutable std::mutex mutex_;
  std::string error_;
};

}  // namespace

RecordJobSummary RunRecordJob(const RecordJobOptions& o, JobContext& ctx,
                              const std::function<void(const CaptureProgress&)>& on_status) {
  std::string why;
  Require(o.Check(&why), "record", why);
  ctx.BeginStage("open", 1);
  Recorder recorder(o.recorder);  // checks the output before the camera is touched
  std::unique_ptr<LiveCamera> camera = OpenCamera(o.device);
  for (const auto& [name, value] : o.controls) camera->SetControl(name, value);
  RecordJobSummary sum;
  sum.stream = camera->Configure(o.request);
  char line[160];
  std::snprintf(line, sizeof(line), "recording %s %dx%d @ %.3g fps from %s",
                FourccToString(sum.stream.fourcc).c_str(), sum.stream.size.width,
                sum.stream.size.height, sum.stream.fps, o.device.c_str());
  ctx.Info(line);
  for (const std::string& a : sum.stream.adjustments) ctx.Info("the camera adjusted " + a);
  ctx.Advance(1);

  PipelineOptions popts;
  popts.max_frames = o.max_frames;
  popts.max_seconds = o.max_seconds;
  popts.lock_exposure = o.lock_exposure;
  popts.warm_up_frames = o.warm_up_frames >= 0 ? o.warm_up_frames : (o.lock_exposure ? 10 : 0);
  // Before the pipeline, so that they outlive its threads.
  std::vector<std::unique_ptr<PreviewGuard>> previews;
  for (const RecordPreviewConsumer& p : o.preview_consumers)
    previews.push_back(std::make_unique<PreviewGuard>(p.consumer, p.queue.name));
  CapturePipeline pipeline(*camera, popts);
  pipeline.AddConsumer(&recorder, recorder.QueueOptions());  // first: consumers[0]
  for (size_t i = 0; i < previews.size(); ++i)
    pipeline.AddConsumer(previews[i].get(), o.preview_consumers[i].queue);
  // Cancelling an open-ended take is how it ends normally; one with a limit is interrupted.
  const bool limited = o.max_frames > 0 || o.max_seconds > 0;
  const CaptureEnd cancel_end = limited ? CaptureEnd::kInterrupted : CaptureEnd::kStopRequested;
  if (ctx.cancelled()) pipeline.RequestStop(cancel_end);
  ctx.BeginStage("recording", static_cast<int>(o.max_frames));
  pipeline.Start();

  std::atomic<bool> done{false};
  std::thread watcher([&] {
    int ticks = 0;
    bool stop_sent = false;
    while (!done) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (ctx.cancelled() && !stop_sent) {
        pipeline.RequestStop(cancel_end);
        stop_sent = true;
      }
      if (++ticks % 10 == 0 && !done) {
        const CaptureProgress p = pipeline.GetProgress();
        ctx.Advance(static_cast<int>(p.frames_delivered));
        if (on_status) on_status(p);
      }
    }
  });
  sum.capture = pipeline.Wait();
  done = true;
  watcher.join();
  sum.take = recorder.Summary();
  for (size_t i = 0; i < previews.size(); ++i) {
    if (const std::string e = previews[i]->Error(); !e.empty())
      ctx.Warn("preview consumer " + previews[i]->name() + " failed (the take went on): " + e);
    if (i + 1 < sum.capture.consumers.size()) {
      const ConsumerStats& s = sum.capture.consumers[i + 1];
      ctx.Info(s.name + ": " + std::to_string(s.dropped) + " of " + std::to_string(s.delivered) +
               " frames skipped (display only; the recorder has its own queue)");
    }
  }
  const bool normal_end = sum.take.end_reason == "frame_limit" ||
                          sum.take.end_reason == "duration_limit" ||
                          sum.take.end_reason == "stop_requested";
  sum.termination = !normal_end          ? (sum.take.end_reason == "interrupted"
                                                ? JobTermination::kCancelled
                                                : JobTermination::kFailed)
                    : sum.take.complete ? JobTermination::kCompleted
                                        : JobTermination::kPartial;
  sum.message = sum.take.end_reason + ": " + sum.take.message;
  return sum;
}

}  // namespace mirrorcap
