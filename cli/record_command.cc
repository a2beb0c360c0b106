// `mirrorcap record`: record a take from a live camera, with a live line of fps and drops.
// Flag binding and printing over RunRecordJob (jobs/record_job.h); Ctrl-C cancels the job.

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/jobs/record_job.h"
#include "progress.h"

namespace mirrorcap::cli {

namespace {

std::atomic<JobContext*> g_context{nullptr};

extern "C" void OnSignal(int) {
  // JobContext::Cancel is a lock-free atomic store: async-signal-safe.
  if (JobContext* c = g_context.load()) c->Cancel();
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
    std::string size, format;
    std::vector<std::string> set;
    bool quiet = false;
    RecordJobOptions job;
  };
  auto opts = std::make_shared<Options>();
  RecordJobOptions& j = opts->job;
  j.recorder.raw_codec = "ffvhuff";
  j.request.buffer_count = 8;
  CLI::App* cmd = app.add_subcommand("record", "Record a take from a live camera");
  cmd->add_option("--device", j.device, "V4L2 device path (/dev/video0) or libcamera camera id")->required();
  cmd->add_option("--out", j.recorder.out, "take.mkv, or a folder for an image sequence")->required();
  cmd->add_option("--size", opts->size, "Frame size WxH (default: the camera's)");
  cmd->add_option("--fps", j.request.fps, "Frame rate, Hz (default: the camera's)")->check(CLI::PositiveNumber);
  cmd->add_option("--format", opts->format, "yuyv, mjpeg, nv12, grey (default: the camera's)");
  cmd->add_flag("--lock-exposure", j.lock_exposure, "Lock exposure, gain and white balance at their current values");
  auto* frames = cmd->add_option("--frames", j.max_frames, "Stop after N frames")->check(CLI::PositiveNumber);
  auto* seconds = cmd->add_option("--seconds", j.max_seconds, "Stop after S seconds")->check(CLI::PositiveNumber);
  frames->excludes(seconds);
  cmd->add_option("--buffers", j.request.buffer_count, "Driver buffers (4..32, default 8)");
  cmd->add_option("--codec", j.recorder.raw_codec, "Raw formats into .mkv: ffvhuff or ffv1");
  cmd->add_option("--set", opts->set, "Set a control before recording: name=value (repeatable)");
  cmd->add_option("--warm-up", j.warm_up_frames, "Frames discarded before recording (default 10 with --lock-exposure, else 0)");
  cmd->add_option("--queue-mib", j.recorder.queue_mib, "Recording queue, MiB");
  cmd->add_flag("--quiet", opts->quiet, "No live status line");
  cmd->callback([opts, &run] {
    run = [opts] {
      RecordJobOptions job = opts->job;
      if (!opts->size.empty()) job.request.size = ParseSize(opts->size);
      if (!opts->format.empty()) job.request.fourcc = ParseFourcc(opts->format, "--format");
      for (const std::string& kv : opts->set) {
        const size_t eq = kv.find('=');
        Require(eq != std::string::npos && eq > 0, "--set", "expected name=value, got '" + kv + "'");
        double value = 0;
        try {
          value = std::stod(kv.substr(eq + 1));
        } catch (const std::exception&) {
          throw InputError("--set: value of '" + kv + "' is not a number");
        }
        job.controls.emplace_back(kv.substr(0, eq), value);
      }

      JobContext ctx;
      AttachProgress(ctx, /*quiet=*/true);  // the status line below replaces the bar
      struct sigaction sa {}, old_int {}, old_term {};
      sa.sa_handler = OnSignal;
      sigemptyset(&sa.sa_mask);
      g_context = &ctx;
      sigaction(SIGINT, &sa, &old_int);
      sigaction(SIGTERM, &sa, &old_term);
      const bool tty = ::isatty(STDERR_FILENO);
      RecordJobSummary sum;
      try {
        sum = RunRecordJob(job, ctx, [&](const CaptureProgress& p) {
          if (opts->quiet) return;
          const size_t queued = p.queue_frames.empty() ? 0 : p.queue_frames[0];
          const int64_t lost = p.consumers.empty() ? 0 : p.consumers[0].dropped;
          std::fprintf(stderr, "%sframes %lld  fps %.1f  dropped %lld (camera) %lld (recording)  queue %zu%s",
                       tty ? "\r" : "", static_cast<long long>(p.frames_delivered), p.fps,
                       static_cast<long long>(p.driver_dropped), static_cast<long long>(lost), queued,
                       tty ? "   " : "\n");
          std::fflush(stderr);
        });
      } catch (...) {
        g_context = nullptr;
        sigaction(SIGINT, &old_int, nullptr);
        sigaction(SIGTERM, &old_term, nullptr);
        throw;
      }
      g_context = nullptr;
      sigaction(SIGINT, &old_int, nullptr);
      sigaction(SIGTERM, &old_term, nullptr);
      if (!opts->quiet && tty) std::fprintf(stderr, "\n");

      const TakeSummary& take = sum.take;
      std::printf("take: %s\nmetadata: %s\nframes: %lld\ndropped: %lld (camera) %lld (queue) %lld (writing)\n"
                  "fps: %.3f\nend: %s (%s)\ncomplete: %s\n",
                  take.video.c_str(), take.metadata.c_str(), static_cast<long long>(take.frames_written),
                  static_cast<long long>(take.dropped_by_camera), static_cast<long long>(take.lost_in_queue),
                  static_cast<long long>(take.lost_writing), sum.capture.measured_fps, take.end_reason.c_str(),
                  take.message.c_str(), take.complete ? "yes" : "no");
      std::fflush(stdout);
      if (sum.termination == JobTermination::kFailed || sum.termination == JobTermination::kCancelled) {
        throw InputError(job.device + ": take incomplete (" + take.end_reason + ": " + take.message +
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
