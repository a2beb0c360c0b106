// `mirrorcap calibrate`: boards waved in front of the rig -> rig.json.

#include <unistd.h>

#include <cmath>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "mirrorcap/calib/calibration.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap::cli {
namespace {

// Reads intrinsics from a rig.json-like file: {"camera":{fx,fy,cx,cy,dist}} (a rig.json or a
// camera-only file from intrinsics-only mode).
CameraIntrinsics LoadIntrinsics(const std::string& path) {
  nlohmann::json j = ReadJsonFile(path);
  Require(j.contains("camera") && j["camera"].is_object(), path, "field 'camera' is missing");
  nlohmann::json probe = {{"image_size", j.value("image_size", nlohmann::json::array({1, 1}))},
                          {"camera", j["camera"]},
                          {"views", {{{"name", "front"}, {"mirror", false}}}}};
  return RigFromJson(probe, path).camera;
}

void PrintProgress(const std::string& stage, int done, int total) {
  if (!::isatty(STDERR_FILENO) && done != total) return;
  std::fprintf(stderr, "\r%-12s %d/%d", stage.c_str(), done, total);
  if (done == total) std::fprintf(stderr, "\n");
}

void AddCalibrateCommand(CLI::App& app, Runner& run) {
  struct Options {
    std::string input, layout, target = "chessboard:9x6:20", out, intrinsics, plot;
    bool fix_intrinsics = false, fix_distortion = false, fix_k3 = false;
    double sequence_fps = 30;
  };
  auto o = std::make_shared<Options>();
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
  cmd->callback([o, &run] {
    run = [o] {
      CalibrationOptions options;
      options.target = ParseTargetSpec(o->target);
      if (!o->intrinsics.empty()) options.known_intrinsics = LoadIntrinsics(o->intrinsics);
      Require(!o->fix_intrinsics || !o->intrinsics.empty(), "--fix-intrinsics", "needs --intrinsics");
      options.fix_intrinsics = o->fix_intrinsics;
      options.fix_distortion = o->fix_distortion;
      options.fix_k3 = o->fix_k3;
      auto source = OpenReplay(o->input);
      const ViewLayout layout =
          o->layout.empty() ? WholeImageLayout(source->FrameSize()) : LoadLayout(o->layout);
      CheckLayoutMatchesFrame(layout, source->FrameSize(), o->layout.empty() ? o->input : o->layout);
      auto detections = DetectTargets(*source, layout, options.target, options.num_threads, PrintProgress);
      CalibrationResult result = CalibrateRig(detections, layout, options, PrintProgress);
      WriteJsonAtomic(o->out, result.ToJson());
      if (!o->plot.empty()) PlotResiduals(result, o->plot);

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
      std::printf("%s; frames without a board %zu of %zu\n", dropped.empty() ? "" : ")",
                  result.frames_without_board.size(), detections.size());
      std::printf("wrote %s\n", o->out.c_str());
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(30, AddCalibrateCommand);

}  // namespace mirrorcap::cli
