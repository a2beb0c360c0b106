// `mirrorcap calibrate`: boards waved in front of the rig -> rig.json. Flag binding and
// printing over RunCalibrateJob (jobs/calibrate_job.h).

#include <cstdio>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "commands.h"
#include "mirrorcap/jobs/calibrate_job.h"
#include "progress.h"

namespace mirrorcap::cli {
namespace {

void PrintCalibration(const CalibrateJobOptions& o, const CalibrateJobSummary& sum) {
  const CalibrationResult& result = sum.result;
  const CameraIntrinsics& c = result.rig.camera;
  std::printf("camera: fx %.2f fy %.2f cx %.2f cy %.2f  dist [%.5f %.5f %.5f %.5f %.5f]\n", c.fx,
              c.fy, c.cx, c.cy, c.dist[0], c.dist[1], c.dist[2], c.dist[3], c.dist[4]);
  for (const RigView& v : result.rig.views) {
    const int seen = result.frames_seen.count(v.name) ? result.frames_seen.at(v.name) : 0;
    std::printf("view %-6s RMS %.3f px over %d frames", v.name.c_str(), result.rms_px.at(v.name), seen);
    if (v.plane)
      std::printf("  plane n (%.5f %.5f %.5f) d %.2f mm", v.plane->normal.x(), v.plane->normal.y(),
                  v.plane->normal.z(), v.plane->d_mm);
    std::printf("\n");
  }
  std::vector<int> dropped;
  for (const auto& f : result.frames)
    if (f.dropped) dropped.push_back(f.frame);
  std::printf("RMS all %.3f px; frames used %d, dropped %zu", result.rms_px.at("all"),
              result.frames_used, dropped.size());
  for (size_t i = 0; i < dropped.size(); ++i) std::printf("%s%d", i ? "," : " (", dropped[i]);
  std::printf("%s; frames without a board %zu of %d", dropped.empty() ? "" : ")",
              result.frames_without_board.size(), sum.frames_read);
  const std::set<int> excluded(o.exclude_frames.begin(), o.exclude_frames.end());
  if (!excluded.empty()) std::printf("; frames excluded %zu", excluded.size());
  std::printf("\n");
  std::printf("wrote %s\n", o.out.string().c_str());
}

void AddCalibrateCommand(CLI::App& app, Runner& run) {
  auto o = std::make_shared<CalibrateJobOptions>();
  CLI::App* cmd = app.add_subcommand("calibrate", "Calibrate the camera and mirror planes from board frames");
  cmd->add_option("--input", o->input, "Image folder or video of the board")->required();
  cmd->add_option("--layout", o->layout, "layout.json (omit for intrinsics-only: the whole image is one view)");
  cmd->add_option("--target", o->target,
                  "chessboard:<W>x<H>:<square_mm> (inner corners) or "
                  "charuco:<squares_x>x<squares_y>:<square_mm>:<marker_mm>:<dictionary>")
      ->default_val(o->target);
  cmd->add_option("--out", o->out, "rig.json to write")->required();
  cmd->add_option("--intrinsics", o->intrinsics, "Camera model (rig.json or camera json) to start from");
  cmd->add_flag("--fix-intrinsics", o->fix_intrinsics, "Keep --intrinsics fixed (adjust mirrors and poses only)");
  cmd->add_flag("--fix-distortion", o->fix_distortion, "Keep the distortion terms fixed (at --intrinsics or zero)");
  cmd->add_flag("--fix-k3", o->fix_k3, "Keep k3 fixed");
  cmd->add_option("--plot", o->plot, "Write a picture of the residuals per view and frame (PNG)");
  cmd->add_option("--exclude-frames", o->exclude_frames,
                  "Frames (0-based, comma-separated) to leave out of the calibration")
      ->delimiter(',');
  cmd->callback([o, &run] {
    run = [o] {
      JobContext ctx;
      AttachProgress(ctx);
      const CalibrateJobSummary sum = RunCalibrateJob(*o, ctx);
      PrintCalibration(*o, sum);
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(30, AddCalibrateCommand);

}  // namespace mirrorcap::cli
