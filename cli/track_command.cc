// `mirrorcap track`: the automatic tracking pass over a take, into a session folder
// (docs/tracking.md):
//   mirrorcap track --input <folder|video> --layout layout.json [--rig rig.json]
//                   --session <dir> [--from F --to F] [--neutral F] [--marker-color C]
// Prints a progress bar on stderr and a summary on stdout: markers, frames, and how many
// observations are flagged for review and where.

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "commands.h"
#include "mirrorcap/calib/rig.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/marker_color.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/tracking/tracker.h"

namespace mirrorcap::cli {

namespace {

namespace fs = std::filesystem;

struct TrackCliOptions {
  std::string input, layout, rig, session;
  int from = -1, to = -1, neutral = -1;
  std::string marker_color = kDefaultMarkerColor;
  bool quiet = false;
};

// A one-line bar redrawn in place on a terminal; on a pipe, a line per 10 %.
class ProgressBar {
 public:
  explicit ProgressBar(bool quiet) : quiet_(quiet), tty_(isatty(fileno(stderr)) != 0) {}
  void Update(int done, int total) {
    if (quiet_ || total <= 0) return;
    const int pct = 100 * done / total;
    if (tty_) {
      const int width = 40, fill = width * done / total;
      std::fprintf(stderr, "\rtracking [%s%s] %3d%% %d/%d frames", std::string(fill, '#').c_str(),
                   std::string(width - fill, ' ').c_str(), pct, done, total);
      if (done == total) std::fputc('\n', stderr);
    } else if (pct / 10 != last_decile_ || done == total) {
      last_decile_ = pct / 10;
      std::fprintf(stderr, "tracking: %d/%d frames (%d%%)\n", done, total, pct);
    }
    std::fflush(stderr);
  }

 private:
  bool quiet_, tty_;
  int last_decile_ = -1;
};

void RunTrack(const TrackCliOptions& o) {
  auto source = OpenReplay(o.input);
  const int n = source->FrameCount();
  const ViewLayout layout = LoadLayout(o.layout);
  CheckLayoutMatchesFrame(layout, source->FrameSize(), o.layout);
  std::optional<Rig> rig;
  if (!o.rig.empty()) {
    rig = LoadRig(o.rig);
    for (const ViewRegion& v : layout.views)
      Require(rig->ViewIndex(v.name) >= 0, o.rig, "has no view '" + v.name + "' of the layout");
    Require(rig->image_size == source->FrameSize(), o.rig,
            "image size " + std::to_string(rig->image_size.width) + "x" +
                std::to_string(rig->image_size.height) + " differs from the frames of " +
                source->Describe());
  }
  SessionConfig config;
  config.input = fs::absolute(o.input).lexically_normal().string();
  config.from_frame = o.from < 0 ? 0 : o.from;
  config.to_frame = o.to < 0 ? n - 1 : o.to;
  config.neutral_frame = o.neutral < 0 ? config.from_frame : o.neutral;
  Require(config.from_frame < n, "--from", std::to_string(config.from_frame) +
                                               " is past the last frame (" +
                                               std::to_string(n - 1) + ") of " + source->Describe());
  Require(config.to_frame < n, "--to", std::to_string(config.to_frame) +
                                           " is past the last frame (" + std::to_string(n - 1) +
                                           ") of " + source->Describe());
  Require(config.from_frame <= config.to_frame, "--from/--to",
          std::to_string(config.from_frame) + " is after " + std::to_string(config.to_frame));
  Require(config.neutral_frame >= config.from_frame && config.neutral_frame <= config.to_frame,
          "--neutral", std::to_string(config.neutral_frame) + " is outside the tracked range " +
                           std::to_string(config.from_frame) + ".." +
                           std::to_string(config.to_frame));
  config.marker_color = o.marker_color;
  config.tracker.detector.color = ParseMarkerColor(o.marker_color, "--marker-color");

  auto session = Session::Create(o.session, config, layout, rig ? &*rig : nullptr);
  ProgressBar bar(o.quiet);
  Tracks2D tracks;
  const TrackRunSummary sum = RunAutomaticPass(
      *source, layout, rig ? &*rig : nullptr, session->config().tracker, config.neutral_frame,
      config.from_frame, config.to_frame, &tracks, [&](int done, int total) {
        bar.Update(done, total);
        return true;
      });
  session->SetAutomaticResult(tracks, sum.init.labels);
  Require(sum.markers > 0, o.input, sum.message);

  int total = 0;
  for (const auto& [status, count] : sum.counts) total += count;
  std::printf("session: %s\n", fs::absolute(o.session).lexically_normal().string().c_str());
  std::printf("result: %s (%s)\n", TerminationName(sum.termination), sum.message.c_str());
  std::printf("neutral frame %d: %s\n", config.neutral_frame, sum.init.message.c_str());
  std::printf("markers: %d\n", sum.markers);
  std::printf("frames: %d (%d..%d)\n", sum.frames, sum.first_frame, sum.last_frame);
  std::printf("observations: %d", total);
  for (const auto& [status, count] : sum.counts)
    std::printf(", %s %d", TrackStatusName(status), count);
  std::printf("\n");
  std::printf("flagged for review: %zu", sum.flagged.size());
  if (!sum.flagged.empty()) std::printf(" at frames %s", sum.FlaggedFrameRanges().c_str());
  std::printf("\n");
  if (sum.unassigned_detections > 0)
    std::printf("unassigned detections: %d (new dots or clutter)\n", sum.unassigned_detections);
}

void AddTrackCommand(CLI::App& app, Runner& run) {
  auto opts = std::make_shared<TrackCliOptions>();
  CLI::App* cmd = app.add_subcommand(
      "track", "Detect and track the markers of a take into a session folder");
  cmd->add_option("--input", opts->input, "Image folder or video file")->required();
  cmd->add_option("--layout", opts->layout, "layout.json (the views)")->required();
  cmd->add_option("--rig", opts->rig, "rig.json (calibrated rig; without it views are "
                                      "tracked independently)");
  cmd->add_option("--session", opts->session, "Session folder to write (created)")->required();
  cmd->add_option("--from", opts->from, "First frame to track (default 0)");
  cmd->add_option("--to", opts->to, "Last frame to track (default the last)");
  cmd->add_option("--neutral", opts->neutral, "Neutral frame to start from (default --from)");
  cmd->add_option("--marker-color", opts->marker_color,
                  "Marker colour: red, orange, yellow, green, cyan, blue, purple, magenta, pink, "
                  "or hsv:H1-H2,S1-S2,V1-V2 (deg, %, %)");
  cmd->add_flag("--quiet", opts->quiet, "No progress bar");
  cmd->callback([opts, &run] { run = [opts] { RunTrack(*opts); }; });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(40, AddTrackCommand);

}  // namespace mirrorcap::cli
