#include "mirrorcap/jobs/process_job.h"

#include <nlohmann/json.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/trajectories/export.h"

namespace mirrorcap {

namespace fs = std::filesystem;

bool ProcessJobOptions::Check(std::string* why) const {
  if (input.empty()) return FailCheck(why, "--input: empty");
  if (layout.empty()) return FailCheck(why, "--layout: empty");
  if (rig.empty()) return FailCheck(why, "--rig: empty (process needs a calibrated rig)");
  if (out.empty()) return FailCheck(why, "--out: empty");
  if (neutral_frame < 0) return FailCheck(why, "--neutral: negative");
  if (every < 1) return FailCheck(why, "--every: must be >= 1");
  return true;
}

ProcessJobSummary RunProcessJob(const ProcessJobOptions& o, JobContext& ctx) {
  std::string why;
  Require(o.Check(&why), "process", why);
  const fs::path out(o.out);
  ProcessJobSummary sum;

  // 1. Track (checks every input before anything is written).
  TrackJobOptions track;
  track.input = o.input;
  track.layout = o.layout;
  track.rig = o.rig;
  track.session = out / "session";
  track.neutral_frame = o.neutral_frame;
  track.from_frame = o.neutral_frame;
  track.marker_color = o.marker_color;
  Require(track.Check(&why), "process", why);
  RatioSessionJobOptions ratio;
  ratio.session = track.session;
  ratio.out = out;
  ratio.job.every = o.every;
  ratio.job.normals = o.normals;
  Require(ratio.Check(&why), "process", why);
  std::error_code ec;
  fs::create_directories(out, ec);
  Require(fs::is_directory(out), out.string(), "cannot create the output folder: " + ec.message());
  sum.track = RunTrackJob(track, ctx);
  if (sum.track.termination == JobTermination::kCancelled) {
    sum.termination = JobTermination::kCancelled;
    sum.message = "cancelled while tracking; nothing written";
    return sum;
  }

  // 2. Reconstruct.
  ReconstructJobOptions recon;
  recon.session = track.session;
  recon.out = out / "trajectories.csv";
  sum.reconstruct = RunReconstructJob(recon, ctx);
  Require(sum.reconstruct.IsUsable(), track.session.string(),
          sum.reconstruct.message + "; no trajectories written");
  WriteTrajectories(out / "trajectories.c3d", sum.reconstruct.result.trajectories);

  // 3. Ratio images and normal maps, from the frame tracking started at.
  if (o.ratio && !ctx.cancelled()) {
    sum.ratio = RunRatioSessionJob(ratio, ctx);
    sum.ratio_run = true;
  }

  int points = 0;
  for (const auto& q : sum.reconstruct.result.quality) points += q.frames_measured;
  const SessionConfig& c = sum.track.config;
  nlohmann::json ratio_json = nullptr;
  if (sum.ratio_run)
    ratio_json = {{"termination", JobTerminationName(sum.ratio.termination)},
                  {"message", sum.ratio.message},
                  {"frames_written", sum.ratio.ratio.frames_written},
                  {"keyframes", sum.ratio.ratio.keyframes},
                  {"failed_keyframes", sum.ratio.ratio.failed_keyframes},
                  {"neutral_frame", sum.ratio.neutral_frame},
                  {"every", o.every}};
  WriteJsonAtomic(out / "summary.json",
                  {{"input", c.input},
                   {"session", sum.track.session.string()},
                   {"settings",
                    {{"marker_color", c.marker_color},
                     {"marker_hsv", c.tracker.detector.color.ToString()},
                     {"neutral_frame", c.neutral_frame},
                     {"from_frame", c.from_frame},
                     {"to_frame", c.to_frame}}},
                   {"tracking",
                    {{"termination", JobTerminationName(sum.track.termination)},
                     {"markers", sum.track.run.markers},
                     {"frames", sum.track.run.frames},
                     {"flagged", sum.track.run.flagged.size()},
                     {"message", sum.track.run.message}}},
                   {"reconstruction",
                    {{"message", sum.reconstruct.result.message}, {"points", points}}},
                   {"ratio", ratio_json}});
  const bool partial = sum.track.termination == JobTermination::kPartial ||
                       (sum.ratio_run && sum.ratio.termination != JobTermination::kCompleted);
  sum.termination = ctx.cancelled() ? JobTermination::kCancelled
                    : partial       ? JobTermination::kPartial
                                    : JobTermination::kCompleted;
  sum.message = "tracked " + std::to_string(sum.track.run.markers) + " markers over " +
                std::to_string(sum.track.run.frames) + " frames";
  return sum;
}

}  // namespace mirrorcap
