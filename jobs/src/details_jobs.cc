#include "mirrorcap/jobs/details_jobs.h"

#include <opencv2/imgcodecs.hpp>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"
#include "mirrorcap/details/details_settings.h"
#include "mirrorcap/details/session_input.h"
#include "mirrorcap/details/transfer.h"

namespace mirrorcap {

namespace fs = std::filesystem;

namespace {

void UsePlainWarp(DetailOptions* details) {
  details->refine.mode = RefineMode::kNone;
  details->refine.confidence = false;
}

// The frames a session's ratio images cover: its neutral frame and tracked range unless the
// options name them (a session tracked from frame N has no markers before N).
void ResolveSessionFrames(const DetailsSession& s, int neutral_frame, RatioJobOptions* job) {
  job->neutral_frame = neutral_frame >= 0 ? neutral_frame : s.neutral_frame;
  if (job->first_frame == 0 && s.from_frame > 0) job->first_frame = s.from_frame;
  if (job->last_frame < 0 && s.to_frame >= 0) job->last_frame = s.to_frame;
}

}  // namespace

bool RatioSessionJobOptions::Check(std::string* why) const {
  if (session.empty() || out.empty()) {
    if (why) *why = session.empty() ? "--session: empty" : "--out: empty";
    return false;
  }
  RatioJobOptions j = job;
  j.neutral_frame = 0;  // resolved from the session when the job runs
  return j.Check(why);
}

RatioSessionJobSummary RunRatioSessionJob(const RatioSessionJobOptions& o, JobContext& ctx) {
  std::string why;
  Require(o.Check(&why), "ratio", why);
  ctx.BeginStage("load", 1);
  DetailsSession s = LoadDetailsSession(o.session, o.input, o.use_interpolated);
  RatioJobOptions job = o.job;
  if (o.plain) UsePlainWarp(&job.details);
  ResolveSessionFrames(s, o.neutral_frame, &job);
  ctx.Advance(1);
  ctx.BeginStage("ratio", 0);
  RatioSessionJobSummary sum;
  sum.neutral_frame = job.neutral_frame;
  sum.ratio = RunRatioJob(s.input, job, o.out, ctx.StageCallback());
  ctx.Info(std::string("RBF kernel ") + RbfKernelName(EffectiveKernel(job.details)) + ", k " +
           std::to_string(static_cast<int>(job.details.rbf.k_px)) + " px, refine " +
           (job.details.refine.mode == RefineMode::kFlow ? "flow" : "none") + ", neutral frame " +
           std::to_string(job.neutral_frame) + ", frames " + std::to_string(job.first_frame) +
           ".." + (job.last_frame < 0 ? std::string("end") : std::to_string(job.last_frame)));

  sum.message = sum.ratio.termination;
  if (!sum.ratio.IsUsable()) {
    sum.termination = ctx.cancelled() ? JobTermination::kCancelled : JobTermination::kFailed;
  } else if (!sum.ratio.failed_keyframes.empty()) {
    sum.termination = JobTermination::kPartial;
    std::string frames;
    for (size_t i = 0; i < sum.ratio.failed_keyframes.size() && i < 10; ++i)
      frames += (i ? "," : "") + std::to_string(sum.ratio.failed_keyframes[i]);
    if (sum.ratio.failed_keyframes.size() > 10) frames += ",...";
    sum.message = std::to_string(sum.ratio.failed_keyframes.size()) +
                  " keyframes could not be warped (frames " + frames +
                  "), bridged by the nearest good ones";
    ctx.Warn(sum.message);
  }
  return sum;
}

bool TransferSessionJobOptions::Check(std::string* why) const {
  if (session.empty()) return FailCheck(why, "--session: empty");
  if (target_image.empty()) return FailCheck(why, "--target-image: empty");
  if (target_points.empty()) return FailCheck(why, "--target-points: empty");
  if (out.empty()) return FailCheck(why, "--out: empty");
  TransferJobOptions j = job;
  j.ratio.neutral_frame = 0;
  return j.Check(why);
}

TransferSessionJobSummary RunTransferSessionJob(const TransferSessionJobOptions& o,
                                                JobContext& ctx) {
  std::string why;
  Require(o.Check(&why), "transfer", why);
  ctx.BeginStage("load", 1);
  // Checked first: OpenCV would print its own warning for a missing file.
  Require(fs::exists(o.target_image), o.target_image.string(), "target image not found");
  CheckImageHeaderSize(o.target_image, "target image");
  cv::Mat b;
  try {
    b = cv::imread(o.target_image.string(), cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    throw InputError(o.target_image.string() + ": cannot decode the target image (" +
                     QuoteInput(e.err, 120) + ")");
  }
  Require(!b.empty(), o.target_image.string(), "cannot read the target image");
  const MarkerSet points = LoadTargetPoints(o.target_points);
  DetailsSession s = LoadDetailsSession(o.session, o.input);
  TransferJobOptions job = o.job;
  if (o.plain) UsePlainWarp(&job.ratio.details);
  ResolveSessionFrames(s, o.neutral_frame, &job.ratio);
  ctx.Advance(1);
  ctx.BeginStage("transfer", 0);
  TransferSessionJobSummary sum;
  sum.transfer = RunTransferJob(s.input, b, points, job, o.out, ctx.StageCallback());
  sum.message = sum.transfer.termination;
  if (!sum.transfer.IsUsable())
    sum.termination = ctx.cancelled() ? JobTermination::kCancelled : JobTermination::kFailed;
  return sum;
}

}  // namespace mirrorcap
