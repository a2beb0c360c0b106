#include "mirrorcap/jobs/calibrate_job.h"

#include <set>

#include <nlohmann/json.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/calib/target.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap {

namespace fs = std::filesystem;


bool CalibrateJobOptions::Check(std::string* why) const {
  if (input.empty()) return FailCheck(why, "--input: empty");
  if (out.empty()) return FailCheck(why, "--out: empty");
  if (fix_intrinsics && intrinsics.empty()) return FailCheck(why, "--fix-intrinsics: needs --intrinsics");
  for (int f : exclude_frames)
    if (f < 0) return FailCheck(why, "--exclude-frames: frame " + std::to_string(f) + " is negative");
  return true;
}

CalibrateJobSummary RunCalibrateJob(const CalibrateJobOptions& o, JobContext& ctx) {
  std::string why;
  Require(o.Check(&why), "calibrate", why);
  ctx.BeginStage("open", 1);
  CalibrationOptions options;
  options.target = ParseTargetSpec(o.target);
  // Board photos are a set, not a take: a gap in their numbering drops nothing.
  ReplayOptions replay;
  replay.allow_numbering_gaps = true;
  auto source = OpenReplay(o.input, replay);
  if (!o.intrinsics.empty()) {
    const IntrinsicsFile cam = LoadIntrinsicsFile(o.intrinsics);
    // A camera model from another image size does not describe these frames.
    const cv::Size size = source->FrameSize();
    if (cam.image_size)
      Require(*cam.image_size == size, o.intrinsics.string(),
              "image_size " + std::to_string(cam.image_size->width) + "x" +
                  std::to_string(cam.image_size->height) + " differs from the frames of " +
                  source->Describe() + " (" + std::to_string(size.width) + "x" +
                  std::to_string(size.height) + ")");
    options.known_intrinsics = cam.camera;
    options.known_intrinsics_image_size = cam.image_size;
  }
  options.fix_intrinsics = o.fix_intrinsics;
  options.fix_distortion = o.fix_distortion;
  options.fix_k3 = o.fix_k3;
  const ViewLayout layout =
      o.layout.empty() ? WholeImageLayout(source->FrameSize()) : LoadLayout(o.layout);
  CheckLayoutMatchesFrame(layout, source->FrameSize(),
                          o.layout.empty() ? o.input.string() : o.layout.string());
  ctx.Advance(1);

  std::string stage;
  const CalibrationProgress progress = [&](const std::string& s, int done, int total) {
    if (s != stage) {
      stage = s;
      ctx.BeginStage(s, total);
    }
    ctx.Advance(done, total);
  };
  CalibrateJobSummary sum;
  const int frame_count = source->FrameCount();
  for (int f : o.exclude_frames)
    Require(f < frame_count, "--exclude-frames",
            "frame " + std::to_string(f) + " is not in " + source->Describe() + ": its frames are 0.." +
                std::to_string(frame_count - 1));
  sum.detections = DetectTargets(*source, layout, options.target, options.num_threads, progress);
  sum.frames_read = static_cast<int>(sum.detections.size());
  if (ctx.cancelled()) {
    sum.termination = JobTermination::kCancelled;
    sum.message = "cancelled after the board detection; nothing written";
    return sum;
  }
  const std::set<int> excluded(o.exclude_frames.begin(), o.exclude_frames.end());
  std::vector<FrameDetections> kept;
  for (const FrameDetections& d : sum.detections)
    if (!excluded.count(d.frame)) kept.push_back(d);
  if (!excluded.empty())
    ctx.Info("frames excluded: " + std::to_string(excluded.size()) + " of " +
             std::to_string(frame_count));
  sum.result = CalibrateRig(kept, layout, options, progress);
  if (ctx.cancelled()) {
    sum.termination = JobTermination::kCancelled;
    sum.message = "cancelled; nothing written";
    return sum;
  }
  ctx.BeginStage("write", 1);
  // The plot first: if it fails, no rig.json claims a finished calibration.
  if (!o.plot.empty()) PlotResiduals(sum.result, o.plot.string());
  nlohmann::json rig = sum.result.ToJson();
  // The settings this rig was calibrated with (not read back: a record for people and tools).
  rig["settings"] = {{"target", o.target},
                     {"intrinsics", o.intrinsics.empty() ? nlohmann::json(nullptr)
                                                         : nlohmann::json(o.intrinsics.string())},
                     {"fix_intrinsics", o.fix_intrinsics},
                     {"fix_distortion", o.fix_distortion},
                     {"fix_k3", o.fix_k3},
                     {"exclude_frames", std::vector<int>(excluded.begin(), excluded.end())}};
  WriteJsonAtomic(o.out, rig);
  ctx.Advance(1);
  sum.message = sum.result.termination;
  return sum;
}

}  // namespace mirrorcap
