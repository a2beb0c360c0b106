// `mirrorcap transfer`: a session's expression details onto another face image (the paper's
// 2D synthesis; docs/details.md). Flag binding and printing over RunTransferSessionJob.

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

void AddTransferCommand(CLI::App& app, Runner& run) {
  auto o = std::make_shared<TransferSessionJobOptions>();
  auto settings = std::make_shared<std::vector<std::string>>();
  CLI::App* cmd = app.add_subcommand("transfer", "Apply a session's ratio images to another face image");
  cmd->add_option("--session", o->session, "Session folder (session.json from mirrorcap track, or tracks2d.csv + frames/)")->required();
  cmd->add_option("--target-image", o->target_image, "Face image B")->required();
  cmd->add_option("--target-points", o->target_points, "B's feature points (JSON, marker labels)")->required();
  cmd->add_option("--out", o->out, "Output folder, or a video file (.mp4, .avi, .mkv)")->required();
  cmd->add_option("--input", o->input, "Frames (folder or video) if not in the session");
  cmd->add_option("--ratio", o->job.ratio_dir, "Reuse ratio_%05d.exr from this folder");
  cmd->add_option("--every", o->job.ratio.every, "Keyframe spacing")->default_val(1);
  cmd->add_option("--k", o->job.ratio.details.rbf.k_px, "RBF kernel scale, px")->default_val(64.0);
  cmd->add_option("--neutral", o->neutral_frame, "Neutral frame index (default: the session's)");
  cmd->add_option("--fps", o->job.fps, "Video frame rate, Hz")->default_val(30.0);
  cmd->add_flag("--plain", o->plain, "The paper's plain RBF warp for the ratios");
  cmd->add_option("--set", *settings, "A detail setting, name=value (repeatable; `mirrorcap settings` lists them)");
  cmd->callback([o, settings, &run] {
    run = [o, settings] {
      for (const std::string& s : *settings) DetailSettings().SetFromText(&o->job.ratio, s, "--set");
      JobContext ctx;
      AttachProgress(ctx);
      const TransferSessionJobSummary sum = RunTransferSessionJob(*o, ctx);
      std::printf("transfer: %s, %d frames, %d target points matched\n",
                  sum.transfer.termination.c_str(), sum.transfer.frames_written,
                  sum.transfer.points_used);
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(70, AddTransferCommand);

}  // namespace mirrorcap::cli
