// `mirrorcap record`: record a take from a live camera, with a live line of fps and drops.

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <thread>

#include "commands.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/live/capture_pipeline.h"
#include "mirrorcap/live/live_camera.h"
#include "mirrorcap/live/recorder.h"

namespace mirrorcap::cli {

namespace {

std::atomic<CapturePipeline*> g_pipeline{nullptr};
std::atomic<int> g_stop_kind{static_cast<int>(CaptureEnd::kStopRequested)};

extern "C" void OnSignal(int) {
  // Atomic loads and RequestStop's lock-free atomic store are async-signal-safe.
  if (CapturePipeline* p = g_pipeline.load())
    p->RequestStop(static_cast<CaptureEnd>(g_stop_kind.load()));
}

cv::Size ParseSize(const std::string& s) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  if (std::sscanf(s.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || (x != 'x' && x != 'X') || w <= 0 || h <= 0)
    throw InputError("--size: expected WxH (e.g. 1920x1080), got '" + s + "'");
  return {w, h};
}

void AddRecordCommand(CLI::App& app, Runner& run) {
  struct Options {
    std::string device, out, size, format, codec = "ffvhuff";
    std::vector<std::string> set;
    double fps = 0, seconds = 0;
    int64_t frames = 0;
    int buffers = 8, warm_up = -1;
    size_t queue_mib = 1024;
    bool lock = false, quiet = false;
  };
  auto opts = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand("record", "Record a take from a live camera");
  cmd->add_option("--device", opts->device, "V4L2 device path (/dev/video0) or libcamera camera id")->required();
  cmd->add_option("--out", opts->out, "take.mkv, or a folder for an image sequence")->required();
  cmd->add_option("--size", opts->size, "Frame size WxH (default: the camera's)");
  cmd->add_option("--fps", opts->fps, "Frame rate, Hz (default: the camera's)")->check(CLI::PositiveNumber);
  cmd->add_option("--format", opts->format, "yuyv, mjpeg, nv12, grey (default: the camera's)");
  cmd->add_flag("--lock-exposure", opts->lock, "Lock exposure, gain and white balance at their current values");
  auto* frames = cmd->add_option("--frames", opts->frames, "Stop after N frames")->check(CLI::PositiveNumber);
  auto* seconds = cmd->add_option("--seconds", opts->seconds, "Stop after S seconds")->check(CLI::PositiveNumber);
  frames->excludes(seconds);
  cmd->add_option("--buffers", opts->buffers, "Driver buffers (4..32, default 8)");
  cmd->add_option("--codec", opts->codec, "Raw formats into .mkv: ffvhuff or ffv1");
  cmd->add_option("--set", opts->set, "Set a control before recording: name=value (repeatable)");
  cmd->add_option("--warm-up", opts->warm_up, "Frames discarded before recording (default 10 with --lock-exposure, else 0)");
  cmd->add_option("--queue-mib", opts->queue_mib, "Recording queue, MiB");
  cmd->add_flag("--quiet", opts->quiet, "No live status line");
  cmd->callback([opts, &run] {
    run = [opts] {
      StreamRequest request;
      if (!opts->size.empty()) request.size = ParseSize(opts->size);
      if (!opts->format.empty()) request.fourcc = ParseFourcc(opts->format, "--format");
      request.fps = opts->fps;
      request.buffer_count = opts->buffers;
      std::string why;
      Require(request.Check(&why), "record", why);
      RecorderOptions ropts;
      ropts.out = opts->out;
      ropts.raw_codec = opts->codec;
      ropts.queue_mib = opts->queue_mib;
      Recorder recorder(ropts);  // checks the output before the camera is touched

      std::unique_ptr<LiveCamera> camera = OpenCamera(opts->device);
      for (const std::string& kv : opts->set) {
        const size_t eq = kv.find('=');
        Require(eq != std::string::npos && eq > 0, "--set", "expected name=value, got '" + kv + "'");
        double value = 0;
        try {
          value = std::stod(kv.substr(eq + 1));
        } catch (const std::exception&) {
          throw InputError("--set: value of '" + kv + "' is not a number");
        }
        camera->SetControl(kv.substr(0, eq), value);
      }
      const StreamConfig cfg = camera->Configure(request);
      std::fprintf(stderr, "recording %s %dx%d @ %.3g fps from %s\n", FourccToString(cfg.fourcc).c_str(),
                   cfg.size.width, cfg.size.height, cfg.fps, opts->device.c_str());
      for (const std::string& a : cfg.adjustments) std::fprintf(stderr, "note: the camera adjusted %s\n", a.c_str());

      PipelineOptions popts;
      popts.max_frames = opts->frames;
      popts.max_seconds = opts->seconds;
      popts.lock_exposure = opts->lock;
      popts.warm_up_frames = opts->warm_up >= 0 ? opts->warm_up : (opts->lock ? 10 : 0);
      CapturePipeline pipeline(*camera, popts);
      pipeline.AddConsumer(&recorder, recorder.QueueOptions());

      // Ctrl-C ends an open-ended take normally; it interrupts a take with a limit.
      const bool limited = opts->frames > 0 || opts->seconds > 0;
      g_stop_kind = static_cast<int>(limited ? CaptureEnd::kInterrupted : CaptureEnd::kStopRequested);
      struct sigaction sa {}, old_int {}, old_term {};
      sa.sa_handler = OnSignal;
      sigemptyset(&sa.sa_mask);
      g_pipeline = &pipeline;  // a signal before Start() still ends the capture at once
      sigaction(SIGINT, &sa, &old_int);
      sigaction(SIGTERM, &sa, &old_term);
      try {
        pipeline.Start();
      } catch (...) {
        g_pipeline = nullptr;
        sigaction(SIGINT, &old_int, nullptr);
        sigaction(SIGTERM, &old_term, nullptr);
        throw;
      }

      std::atomic<bool> done{false};
      std::thread status([&] {
        const bool tty = ::isatty(STDERR_FILENO);
        while (!done) {
          std::this_thread::sleep_for(std::chrono::milliseconds(500));
          if (opts->quiet || done) continue;
          const CaptureProgress p = pipeline.GetProgress();
          const size_t queued = p.queue_frames.empty() ? 0 : p.queue_frames[0];
          const int64_t lost = p.consumers.empty() ? 0 : p.consumers[0].dropped;
          std::fprintf(stderr, "%sframes %lld  fps %.1f  dropped %lld (camera) %lld (recording)  queue %zu%s",
                       tty ? "\r" : "", static_cast<long long>(p.frames_delivered), p.fps,
                       static_cast<long long>(p.driver_dropped), static_cast<long long>(lost), queued,
                       tty ? "   " : "\n");
          std::fflush(stderr);
        }
      });
      const CaptureSummary capture = pipeline.Wait();
      done = true;
      status.join();
      g_pipeline = nullptr;
      sigaction(SIGINT, &old_int, nullptr);
      sigaction(SIGTERM, &old_term, nullptr);
      if (!opts->quiet && ::isatty(STDERR_FILENO)) std::fprintf(stderr, "\n");

      const TakeSummary& take = recorder.Summary();
      std::printf("take: %s\nmetadata: %s\nframes: %lld\ndropped: %lld (camera) %lld (queue) %lld (writing)\n"
                  "fps: %.3f\nend: %s (%s)\ncomplete: %s\n",
                  take.video.c_str(), take.metadata.c_str(), static_cast<long long>(take.frames_written),
                  static_cast<long long>(take.dropped_by_camera), static_cast<long long>(take.lost_in_queue),
                  static_cast<long long>(take.lost_writing), capture.measured_fps, take.end_reason.c_str(),
                  take.message.c_str(), take.complete ? "yes" : "no");
      std::fflush(stdout);
      const bool normal_end = take.end_reason == "frame_limit" || take.end_reason == "duration_limit" ||
                              take.end_reason == "stop_requested";
      if (!normal_end) {
        throw InputError(opts->device + ": take incomplete (" + take.end_reason + ": " + take.message +
                         "); " + std::to_string(take.frames_written) + " frames saved in " + take.video.string());
      }
      if (!take.complete)
        std::fprintf(stderr, "warning: %lld frame(s) missing from the take (see %s)\n",
                     static_cast<long long>(take.dropped_by_camera + take.lost_in_queue + take.lost_writing),
                     take.metadata.c_str());
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(90, AddRecordCommand);

}  // namespace mirrorcap::cli
