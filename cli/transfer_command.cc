// `mirrorcap transfer`: a session's expression details onto another face image (the paper's
// 2D synthesis; docs/details.md).

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "commands.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/details/details_job.h"
#include "mirrorcap/details/session_input.h"
#include "mirrorcap/details/transfer.h"

namespace mirrorcap::cli {

namespace {

void AddTransferCommand(CLI::App& app, Runner& run) {
  struct Options {
    std::string session, target_image, target_points, out, input, ratio_dir;
    TransferJobOptions job;
    bool plain = false;
  };
  auto o = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand("transfer", "Apply a session's ratio images to another face image");
  cmd->add_option("--session", o->session, "Session folder (session.json from mirrorcap track, or tracks2d.csv + frames/)")->required();
  cmd->add_option("--target-image", o->target_image, "Face image B")->required();
  cmd->add_option("--target-points", o->target_points, "B's feature points (JSON, marker labels)")->required();
  cmd->add_option("--out", o->out, "Output folder, or a video file (.mp4, .avi, .mkv)")->required();
  cmd->add_option("--input", o->input, "Frames (folder or video) if not in the session");
  cmd->add_option("--ratio", o->ratio_dir, "Reuse ratio_%05d.exr from this folder");
  cmd->add_option("--every", o->job.ratio.every, "Keyframe spacing")->default_val(1);
  cmd->add_option("--k", o->job.ratio.details.rbf.k_px, "RBF kernel scale, px")->default_val(64.0);
  CLI::Option* neutral = cmd->add_option("--neutral", o->job.ratio.neutral_frame, "Neutral frame index (default: the session's)");
  cmd->add_option("--fps", o->job.fps, "Video frame rate, Hz")->default_val(30.0);
  cmd->add_flag("--plain", o->plain, "The paper's plain RBF warp for the ratios");
  cmd->callback([o, neutral, &run] {
    const bool neutral_given = neutral->count() > 0;
    run = [o, neutral_given] {
      if (o->plain) {
        o->job.ratio.details.refine.mode = RefineMode::kNone;
        o->job.ratio.details.refine.confidence = false;
      }
      o->job.ratio_dir = o->ratio_dir;
      std::string why;
      Require(o->job.Check(&why), "transfer", why);
      // Checked first: OpenCV would print its own warning for a missing file.
      Require(std::filesystem::exists(o->target_image), o->target_image, "target image not found");
      const cv::Mat b = cv::imread(o->target_image, cv::IMREAD_COLOR);
      Require(!b.empty(), o->target_image, "cannot read the target image");
      const MarkerSet points = LoadTargetPoints(o->target_points);
      DetailsSession s = LoadDetailsSession(o->session, o->input);
      if (!neutral_given) o->job.ratio.neutral_frame = s.neutral_frame;
      const TransferJobSummary sum = RunTransferJob(s.input, b, points, o->job, o->out, [](int d, int t) {
        const int w = 30, f = t > 0 ? d * w / t : w;
        std::fprintf(stderr, "\rtransfer [%s%s] %d/%d%s", std::string(f, '#').c_str(),
                     std::string(w - f, '.').c_str(), d, t, d >= t ? "\n" : "");
        return true;
      });
      std::printf("transfer: %s, %d frames, %d target points matched\n", sum.termination.c_str(),
                  sum.frames_written, sum.points_used);
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(70, AddTransferCommand);

}  // namespace mirrorcap::cli
