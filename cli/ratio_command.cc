// `mirrorcap ratio`: expression ratio images (and normal maps) of a tracked session
// (docs/details.md). Flag binding and printing over RunRatioSessionJob.

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "mirrorcap/details/details_settings.h"
#include "mirrorcap/jobs/details_jobs.h"
#include "progress.h"

namespace mirrorcap::cli {

namespace {

void AddRatioCommand(CLI::App& app, Runner& run) {
  auto o = std::make_shared<RatioSessionJobOptions>();
  auto settings = std::make_shared<std::vector<std::string>>();
  CLI::App* cmd = app.add_subcommand("ratio", "Ratio images (and normal maps) of a tracked session");
  cmd->add_option("--session", o->session, "Session folder (session.json from mirrorcap track, or tracks2d.csv + frames/)")->required();
  cmd->add_option("--out", o->out, "Output folder (ratio/, normal/ are created)")->required();
  cmd->add_option("--input", o->input, "Frames (folder or video) if not in the session");
  cmd->add_option("--every", o->job.every, "Keyframe spacing; in-betweens cosine-interpolated")->default_val(1);
  cmd->add_option("--k", o->job.details.rbf.k_px, "RBF kernel scale k, px: exp(-r/k) with --plain (the paper), the Matern 3/2 kernel of the same scale otherwise")->capture_default_str();
  cmd->add_flag("--normals", o->job.normals, "Also write normal maps");
  cmd->add_option("--strength", o->job.normal.strength, "Normal-map relief per unit ln(ratio), px")->default_val(8.0);
  cmd->add_flag("--directx", o->job.normal.directx, "DirectX normal maps (+y down)");
  cmd->add_option("--neutral", o->neutral_frame, "Neutral frame index (default: the session's)");
  cmd->add_flag("--plain", o->plain, "The paper's plain RBF warp: no dense refinement, no confidence");
  cmd->add_option("--smooth", o->job.details.ratio.smooth_sigma_px, "Ratio smoothing sigma, px (0 = off)")->capture_default_str();
  cmd->add_option("--marker-radius", o->job.details.ratio.marker_radius_px, "Masked disc per marker, px (0 = estimate)")->default_val(0.0);
  cmd->add_flag("--previews", o->job.previews, "Write 16-bit PNG previews");
  cmd->add_flag("--confidence", o->job.confidence_maps, "Write per-frame confidence PNGs");
  cmd->add_flag("--use-interpolated", o->use_interpolated, "Also use interpolated marker positions");
  cmd->add_option("--set", *settings, "A detail setting, name=value (repeatable; `mirrorcap settings` lists them)");
  cmd->callback([o, settings, &run] {
    run = [o, settings] {
      for (const std::string& s : *settings) DetailSettings().SetFromText(&o->job, s, "--set");
      JobContext ctx;
      AttachProgress(ctx);
      const RatioSessionJobSummary sum = RunRatioSessionJob(*o, ctx);
      const RatioJobSummary& r = sum.ratio;
      std::printf("ratio: %s, %d frames (%d keyframes), marker radius %.1f px, mask %.1f %% of the image, "
                  "dropped %.1f %%, refine rms %.2f px\n",
                  r.termination.c_str(), r.frames_written, r.keyframes, r.marker_radius_px,
                  100 * r.mask_fraction, 100 * r.mean_dropped_fraction, r.mean_refine_rms_px);
      if (!r.failed_keyframes.empty())
        std::printf("warning: %zu keyframes could not be warped (bridged by the last good one)\n",
                    r.failed_keyframes.size());
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(60, AddRatioCommand);

}  // namespace mirrorcap::cli
