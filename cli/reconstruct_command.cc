// `mirrorcap reconstruct`: 3D marker trajectories of a tracked session, exported as CSV, C3D
// or TRC (docs/trajectories.md). Flag binding and printing over RunReconstructJob.

#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/jobs/reconstruct_job.h"
#include "progress.h"

namespace mirrorcap::cli {

namespace {

void AddReconstructCommand(CLI::App& app, Runner& run) {
  auto o = std::make_shared<ReconstructJobOptions>();
  CLI::App* cmd =
      app.add_subcommand("reconstruct", "3D marker trajectories of a tracked session");
  cmd->add_option("--session", o->session, "Session folder (rig.json, tracks2d.csv, frames)")
      ->required();
  cmd->add_option("--out", o->out, "Output file: .csv, .c3d or .trc")->required();
  cmd->add_option("--frame", o->frame, "camera, or head:<m1,m2,m3> (3+ stable markers)");
  cmd->add_option("--smooth", o->smooth_hz, "Zero-phase low-pass cut-off, Hz (0: none)");
  cmd->add_option("--fill-gaps", o->fill_gaps_max_frames,
                  "Fill gaps up to this many frames, flagged interpolated (0: none)");
  cmd->add_option("--input", o->input, "Frames (folder or video) if not in the session");
  cmd->callback([o, &run] {
    run = [o] {
      JobContext ctx;
      AttachProgress(ctx, /*quiet=*/true);  // the report says it all
      const ReconstructJobSummary sum = RunReconstructJob(*o, ctx);
      std::printf("%s", sum.report.c_str());
      Require(sum.IsUsable(), o->session.string(), sum.message);
      std::printf("wrote %s\n", o->out.string().c_str());
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(50, AddReconstructCommand);

}  // namespace mirrorcap::cli
