// `mirrorcap process`: the whole take in one go -- track, reconstruct, ratio images -- over
// the same runners the single-step commands use (docs/trajectories.md, docs/details.md):
//   mirrorcap process --input <folder|video> --layout layout.json --rig rig.json --out <dir>
// writes <dir>/session/ (a tracking session, openable for corrections), <dir>/trajectories.csv,
// <dir>/trajectories.c3d, <dir>/ratio/, <dir>/normal/ and <dir>/summary.json.

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "mirrorcap/calib/rig.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/details/details_job.h"
#include "mirrorcap/details/session_input.h"
#include "mirrorcap/tracking/marker_color.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/tracking/tracker.h"
#include "mirrorcap/trajectories/export.h"
#include "mirrorcap/trajectories/reconstruct.h"
#include "mirrorcap/trajectories/session_input.h"

namespace mirrorcap::cli {
namespace {

namespace fs = std::filesystem;

// One progress line per stage on stderr, redrawn in place on a terminal.
void StageProgress(const char* stage, int done, int total) {
  static const bool tty = ::isatty(STDERR_FILENO) != 0;
  if (total <= 0 || (!tty && done != total)) return;
  const int width = 30, fill = width * done / total;
  std::fprintf(stderr, "\r%-12s [%s%s] %d/%d", stage, std::string(fill, '#').c_str(),
               std::string(width - fill, '.').c_str(), done, total);
  if (done == total) std::fputc('\n', stderr);
  std::fflush(stderr);
}

struct ProcessOptions {
  std::string input, layout, rig, out;
  std::string marker_color = kDefaultMarkerColor;
  int neutral = 0;
  bool no_ratio = false, normals = true;
  RatioJobOptions ratio;
};

void RunProcess(const ProcessOptions& o) {
  // Check everything before the first output is written.
  auto source = OpenReplay(o.input);
  const ViewLayout layout = LoadLayout(o.layout);
  CheckLayoutMatchesFrame(layout, source->FrameSize(), o.layout);
  const Rig rig = LoadRig(o.rig);
  Require(rig.image_size == source->FrameSize(), o.rig,
          "image size " + std::to_string(rig.image_size.width) + "x" +
              std::to_string(rig.image_size.height) + " differs from the frames of " +
              source->Describe());
  for (const ViewRegion& v : layout.views)
    Require(rig.ViewIndex(v.name) >= 0, o.rig, "has no view '" + v.name + "' of the layout");
  Require(o.neutral >= 0 && o.neutral < source->FrameCount(), "--neutral",
          std::to_string(o.neutral) + " is not a frame of " + source->Describe());
  std::string why;
  Require(o.ratio.Check(&why), "process", why);
  std::error_code ec;
  fs::create_directories(o.out, ec);
  Require(!ec, o.out, "cannot create the output folder: " + ec.message());
  const fs::path out(o.out);
  const fs::path session_dir = out / "session";

  // 1. Track.
  SessionConfig config;
  config.input = fs::absolute(o.input).lexically_normal().string();
  config.neutral_frame = o.neutral;
  config.from_frame = o.neutral;
  config.to_frame = source->FrameCount() - 1;
  config.marker_color = o.marker_color;
  config.tracker.detector.color = ParseMarkerColor(o.marker_color, "--marker-color");
  auto session = Session::Create(session_dir, config, layout, &rig);
  Tracks2D tracks;
  const TrackRunSummary tracked = RunAutomaticPass(
      *source, layout, &rig, session->config().tracker, config.neutral_frame, config.from_frame,
      config.to_frame, &tracks, [](int done, int total) {
        StageProgress("tracking", done, total);
        return true;
      });
  session->SetAutomaticResult(tracks, tracked.init.labels);
  Require(tracked.markers > 0, o.input, tracked.message);
  std::printf("tracking: %d markers over %d frames; %zu observations flagged for review%s%s\n",
              tracked.markers, tracked.frames, tracked.flagged.size(),
              tracked.flagged.empty() ? "" : " at frames ",
              tracked.flagged.empty() ? "" : tracked.FlaggedFrameRanges().c_str());

  // 2. Reconstruct.
  const ReconstructInput recon_input = LoadReconstructSession(session_dir);
  const ReconstructResult recon = Reconstruct(recon_input, ReconstructOptions{}, [](int d, int t) {
    StageProgress("reconstruct", d, t);
  });
  std::printf("%s", DescribeReconstruction(recon).c_str());
  Require(recon.IsUsable(), session_dir.string(), recon.message + "; no trajectories written");
  WriteTrajectories(out / "trajectories.csv", recon.trajectories);
  WriteTrajectories(out / "trajectories.c3d", recon.trajectories);

  // 3. Ratio images and normal maps.
  nlohmann::json ratio_summary = nullptr;
  if (!o.no_ratio) {
    DetailsSession details = LoadDetailsSession(session_dir);
    RatioJobOptions ratio = o.ratio;
    ratio.neutral_frame = config.neutral_frame;
    ratio.normals = o.normals;
    const RatioJobSummary sum = RunRatioJob(details.input, ratio, out, [](int d, int t) {
      StageProgress("ratio", d, t);
      return true;
    });
    std::printf("ratio: %s, %d frames (%d keyframes), mask %.1f %% of the image, %.1f %% of it "
                "dropped as unregistered\n",
                sum.termination.c_str(), sum.frames_written, sum.keyframes,
                100 * sum.mask_fraction, 100 * sum.mean_dropped_fraction);
    ratio_summary = {{"termination", sum.termination},
                     {"frames_written", sum.frames_written},
                     {"keyframes", sum.keyframes},
                     {"failed_keyframes", sum.failed_keyframes}};
  }

  int points = 0;
  for (const auto& q : recon.quality) points += q.frames_measured;
  WriteJsonAtomic(out / "summary.json",
                  {{"input", config.input},
                   {"session", session_dir.string()},
                   {"tracking", {{"markers", tracked.markers},
                                 {"frames", tracked.frames},
                                 {"flagged", tracked.flagged.size()},
                                 {"message", tracked.message}}},
                   {"reconstruction", {{"message", recon.message}, {"points", points}}},
                   {"ratio", ratio_summary}});
  std::printf("wrote %s/{session/,trajectories.csv,trajectories.c3d%s,summary.json}\n",
              o.out.c_str(), o.no_ratio ? "" : ",ratio/,normal/");
}

void AddProcessCommand(CLI::App& app, Runner& run) {
  auto o = std::make_shared<ProcessOptions>();
  o->ratio.every = 1;
  CLI::App* cmd = app.add_subcommand(
      "process", "Track, reconstruct and compute ratio images of a take in one go");
  cmd->add_option("--input", o->input, "Image folder or video file")->required();
  cmd->add_option("--layout", o->layout, "layout.json (the views)")->required();
  cmd->add_option("--rig", o->rig, "rig.json (from mirrorcap calibrate)")->required();
  cmd->add_option("--out", o->out, "Output folder (created)")->required();
  cmd->add_option("--marker-color", o->marker_color,
                  "Marker colour: a name (red, green, blue, yellow, ...) or hsv:H1-H2,S1-S2,V1-V2");
  cmd->add_option("--neutral", o->neutral, "Neutral frame (tracking starts there)")->default_val(0);
  cmd->add_option("--every", o->ratio.every, "Ratio keyframe spacing, frames")->default_val(1);
  cmd->add_flag("--no-ratio", o->no_ratio, "Skip the ratio images");
  cmd->callback([o, &run] { run = [o] { RunProcess(*o); }; });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(100, AddProcessCommand);

}  // namespace mirrorcap::cli
