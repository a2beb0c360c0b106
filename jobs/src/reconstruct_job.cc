#include "mirrorcap/jobs/reconstruct_job.h"

#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/trajectories/export.h"
#include "mirrorcap/trajectories/postprocess.h"
#include "mirrorcap/trajectories/session_input.h"

namespace mirrorcap {

namespace fs = std::filesystem;

bool ReconstructJobOptions::Check(std::string* why) const {
  if (session.empty()) return FailCheck(why, "--session: empty");
  if (out.empty()) return FailCheck(why, "--out: empty");
  if (!(smooth_hz >= 0)) return FailCheck(why, "--smooth: must be >= 0 Hz");
  if (fill_gaps_max_frames < 0) return FailCheck(why, "--fill-gaps: must be >= 0 frames");
  return true;
}

void RequireNotSessionInput(const fs::path& out, const fs::path& session_dir,
                            const std::string& option) {
  std::error_code ec;
  const fs::path o = fs::weakly_canonical(fs::absolute(out), ec);
  for (const std::string& name : SessionFileNames()) {
    const fs::path p = fs::weakly_canonical(fs::absolute(session_dir / name), ec);
    Require(o != p, option,
            out.string() + " is the session's own " + name + "; choose another output file");
  }
  Require(o != fs::weakly_canonical(fs::absolute(session_dir), ec), option,
          out.string() + " is the session folder itself");
}

namespace {

// Loads the session and reconstructs it with the job's options; failed if nothing measured.
ReconstructJobSummary ReconstructSession(const ReconstructJobOptions& o, JobContext& ctx) {
  std::string why;
  ReconstructOptions options;
  options.head_markers = ParseFrameSpec(o.frame, "--frame");
  options.smooth_hz = o.smooth_hz;
  options.fill_gaps_max_frames = o.fill_gaps_max_frames;
  Require(options.Check(&why), "reconstruct", why);

  ctx.BeginStage("load", 1);
  const ReconstructInput input = LoadReconstructSession(o.session, o.input);
  ctx.Advance(1);
  ctx.BeginStage("reconstruct", 0);
  ReconstructJobSummary sum;
  sum.result = Reconstruct(input, options, [&](int d, int t) { ctx.Advance(d, t); });
  sum.report = DescribeReconstruction(sum.result);
  if (!sum.result.IsUsable()) {
    sum.termination = JobTermination::kFailed;
    sum.message = sum.result.message + "; nothing written";
  } else {
    sum.message = sum.result.message;
  }
  return sum;
}

}  // namespace

ReconstructJobSummary RunReconstructJob(const ReconstructJobOptions& o, JobContext& ctx) {
  std::string why;
  Require(o.Check(&why), "reconstruct", why);
  ExportFormatFromPath(o.out);  // a bad extension fails before any work
  RequireNotSessionInput(o.out, o.session, "--out");
  ReconstructJobSummary sum = ReconstructSession(o, ctx);
  if (!sum.IsUsable()) return sum;
  ctx.BeginStage("export", 1);
  WriteTrajectories(o.out, sum.result.trajectories);
  ctx.Advance(1);
  return sum;
}

ReconstructJobSummary RunReconstructReviewJob(const ReconstructJobOptions& o, JobContext& ctx) {
  Require(!o.session.empty(), "reconstruct", "--session: empty");
  ReconstructJobSummary sum = ReconstructSession(o, ctx);
  if (!sum.IsUsable()) sum.message = sum.result.message;
  return sum;
}

}  // namespace mirrorcap
