// `mirrorcap reconstruct`: 3D marker trajectories of a tracked session, exported as CSV, C3D
// or TRC (docs/trajectories.md).

#include <cstdio>
#include <memory>

#include "commands.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/trajectories/export.h"
#include "mirrorcap/trajectories/reconstruct.h"
#include "mirrorcap/trajectories/session_input.h"

namespace mirrorcap::cli {

namespace {

void AddReconstructCommand(CLI::App& app, Runner& run) {
  struct Options {
    std::string session, out, input, frame = "camera";
    double smooth_hz = 0;
    int fill_gaps = 0;
  };
  auto o = std::make_shared<Options>();
  CLI::App* cmd =
      app.add_subcommand("reconstruct", "3D marker trajectories of a tracked session");
  cmd->add_option("--session", o->session, "Session folder (rig.json, tracks2d.csv, frames)")
      ->required();
  cmd->add_option("--out", o->out, "Output file: .csv, .c3d or .trc")->required();
  cmd->add_option("--frame", o->frame, "camera, or head:<m1,m2,m3> (3+ stable markers)");
  cmd->add_option("--smooth", o->smooth_hz, "Zero-phase low-pass cut-off, Hz (0: none)");
  cmd->add_option("--fill-gaps", o->fill_gaps,
                  "Fill gaps up to this many frames, flagged interpolated (0: none)");
  cmd->add_option("--input", o->input, "Frames (folder or video) if not in the session");
  cmd->callback([o, &run] {
    run = [o] {
      ExportFormatFromPath(o->out);  // a bad extension fails before any work
      ReconstructOptions options;
      options.head_markers = ParseFrameSpec(o->frame, "--frame");
      options.smooth_hz = o->smooth_hz;
      options.fill_gaps_max_frames = o->fill_gaps;
      std::string why;
      Require(options.Check(&why), "reconstruct", why);
      const ReconstructInput input = LoadReconstructSession(o->session, o->input);
      const ReconstructResult result = Reconstruct(input, options);
      std::printf("%s", DescribeReconstruction(result).c_str());
      Require(result.IsUsable(), o->session, result.message + "; nothing written");
      WriteTrajectories(o->out, result.trajectories);
      std::printf("wrote %s\n", o->out.c_str());
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(50, AddReconstructCommand);

}  // namespace mirrorcap::cli
