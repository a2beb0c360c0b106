// `mirrorcap process`: the whole take in one go -- track, reconstruct, ratio images -- as a
// composition of the same jobs the single-step commands run (jobs/process_job.h):
//   mirrorcap process --input <folder|video> --layout layout.json --rig rig.json --out <dir>
// writes <dir>/session/ (a tracking session, openable for corrections), <dir>/trajectories.csv,
// <dir>/trajectories.c3d, <dir>/ratio/, <dir>/normal/ and <dir>/summary.json.

#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "mirrorcap/jobs/process_job.h"
#include "progress.h"

namespace mirrorcap::cli {
namespace {

void PrintProcessSummary(const ProcessJobOptions& o, const ProcessJobSummary& sum) {
  const TrackRunSummary& t = sum.track.run;
  std::printf("tracking: %d markers over %d frames; %zu observations flagged for review%s%s\n",
              t.markers, t.frames, t.flagged.size(), t.flagged.empty() ? "" : " at frames ",
              t.flagged.empty() ? "" : t.FlaggedFrameRanges().c_str());
  std::printf("%s", sum.reconstruct.report.c_str());
  if (sum.ratio_run) {
    const RatioJobSummary& r = sum.ratio.ratio;
    std::printf("ratio: %s, %d frames (%d keyframes) from neutral frame %d, mask %.1f %% of the "
                "image, %.1f %% of it dropped as unregistered\n",
                r.termination.c_str(), r.frames_written, r.keyframes, sum.ratio.neutral_frame,
                100 * r.mask_fraction, 100 * r.mean_dropped_fraction);
  }
  std::printf("wrote %s/{session/,trajectories.csv,trajectories.c3d%s,summary.json}\n",
              o.out.string().c_str(), sum.ratio_run ? ",ratio/,normal/" : "");
}

void AddProcessCommand(CLI::App& app, Runner& run) {
  auto o = std::make_shared<ProcessJobOptions>();
  auto no_ratio = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand(
      "process", "Track, reconstruct and compute ratio images of a take in one go");
  cmd->add_option("--input", o->input, "Image folder or video file")->required();
  cmd->add_option("--layout", o->layout, "layout.json (the views)")->required();
  cmd->add_option("--rig", o->rig, "rig.json (from mirrorcap calibrate)")->required();
  cmd->add_option("--out", o->out, "Output folder (created)")->required();
  cmd->add_option("--marker-color", o->marker_color,
                  "Marker colour: a name (red, green, blue, yellow, ...) or hsv:H1-H2,S1-S2,V1-V2");
  cmd->add_option("--neutral", o->neutral_frame,
                  "Neutral frame (tracking and the ratio images start there)")
      ->default_val(0);
  cmd->add_option("--every", o->every, "Ratio keyframe spacing, frames")->default_val(1);
  cmd->add_flag("--no-ratio", *no_ratio, "Skip the ratio images");
  cmd->callback([o, no_ratio, &run] {
    run = [o, no_ratio] {
      o->ratio = !*no_ratio;
      JobContext ctx;
      AttachProgress(ctx);
      const ProcessJobSummary sum = RunProcessJob(*o, ctx);
      PrintProcessSummary(*o, sum);
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(100, AddProcessCommand);

}  // namespace mirrorcap::cli
