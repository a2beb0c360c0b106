#include "mirrorcap/jobs/record_job.h"

#include <chrono>
#include <cstdio>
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
  return true;
}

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
  CapturePipeline pipeline(*camera, popts);
  pipeline.AddConsumer(&recorder, recorder.QueueOptions());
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
