// `mirrorcap track`: the automatic tracking pass over a take, into a session folder
// (docs/tracking.md):
//   mirrorcap track --input <folder|video> --layout layout.json [--rig rig.json]
//                   --session <dir> [--from F --to F] [--neutral F] [--marker-color C]
// Flag binding and printing over RunTrackJob (jobs/track_job.h).

#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/jobs/track_job.h"
#include "mirrorcap/tracking/tracker_settings.h"
#include "progress.h"

namespace mirrorcap::cli {

namespace {

void PrintTrackSummary(const TrackJobSummary& sum) {
  const TrackRunSummary& run = sum.run;
  int total = 0;
  for (const auto& [status, count] : run.counts) total += count;
  std::printf("session: %s\n", sum.session.string().c_str());
  std::printf("result: %s (%s)\n", TerminationName(run.termination), run.message.c_str());
  std::printf("neutral frame %d: %s\n", sum.config.neutral_frame, run.init.message.c_str());
  std::printf("markers: %d\n", run.markers);
  std::printf("frames: %d (%d..%d)\n", run.frames, run.first_frame, run.last_frame);
  std::printf("observations: %d", total);
  for (const auto& [status, count] : run.counts)
    std::printf(", %s %d", TrackStatusName(status), count);
  std::printf("\n");
  std::printf("flagged for review: %zu", run.flagged.size());
  if (!run.flagged.empty()) std::printf(" at frames %s", run.FlaggedFrameRanges().c_str());
  std::printf("\n");
  if (run.unassigned_detections > 0)
    std::printf("unassigned detections: %d (new dots or clutter)\n", run.unassigned_detections);
}

void AddTrackCommand(CLI::App& app, Runner& run) {
  auto o = std::make_shared<TrackJobOptions>();
  auto quiet = std::make_shared<bool>(false);
  auto settings = std::make_shared<std::vector<std::string>>();
  CLI::App* cmd = app.add_subcommand(
      "track", "Detect and track the markers of a take into a session folder");
  cmd->add_option("--input", o->input, "Image folder or video file")->required();
  cmd->add_option("--layout", o->layout, "layout.json (the views)")->required();
  cmd->add_option("--rig", o->rig, "rig.json (calibrated rig; without it views are "
                                   "tracked independently)");
  cmd->add_option("--session", o->session,
                  "Session folder to write (an existing session is replaced only on success "
                  "and kept under previous/)")
      ->required();
  cmd->add_option("--from", o->from_frame, "First frame to track (default 0)");
  cmd->add_option("--to", o->to_frame, "Last frame to track (default the last)");
  cmd->add_option("--neutral", o->neutral_frame, "Neutral frame to start from (default --from)");
  cmd->add_option("--marker-color", o->marker_color,
                  "Marker colour: red, orange, yellow, green, cyan, blue, purple, magenta, pink, "
                  "or hsv:H1-H2,S1-S2,V1-V2 (deg, %, %)");
  cmd->add_option("--set", *settings,
                  "A tracker setting, name=value (repeatable; `mirrorcap settings` lists them)");
  cmd->add_flag("--quiet", *quiet, "No progress bar");
  cmd->callback([o, quiet, settings, &run] {
    run = [o, quiet, settings] {
      for (const std::string& s : *settings) TrackerSettings().SetFromText(&o->tracker, s, "--set");
      JobContext ctx;
      AttachProgress(ctx, *quiet);
      const TrackJobSummary sum = RunTrackJob(*o, ctx);
      PrintTrackSummary(sum);
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(40, AddTrackCommand);

}  // namespace mirrorcap::cli
